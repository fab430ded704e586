"""A material colour that is a texture: ``color_diffuse = { texture = "wood.png", ... }``, read and checked.

=============== ==================================================  ==============================
key             meaning                                             default
=============== ==================================================  ==============================
``texture``     the image file, relative to the scene file (PNG,    required
                JPEG, OpenEXR)
``color_space`` ``"srgb"`` (decode the sRGB curve) or ``"linear"``  ``srgb`` for PNG and JPEG,
                                                                    ``linear`` for EXR
``wrap``        ``"repeat"``, ``"mirror"``, ``"clamp"``, or one     ``repeat``
                per axis ``[u, v]``
``filter``      ``"bilinear"`` or ``"nearest"``                     ``bilinear``
``factor``      the value is ``offset + factor·texel`` (RGB or a    1
                number)
``offset``                                                          0
``image``       the image's index when ``texture`` is a glTF file   —
=============== ==================================================  ==============================

Image files are read as regular files with a size cap
(:data:`TEXTURE_FILE_MAX_BYTES`); a glTF file's image (``texture = "x.glb",
image = 2``) from the file, or from the scene's in-memory :class:`Resources`
where the glTF file read directly left it. Their bytes' SHA-256 enters the scene's digest, so a changed image
renders again only the scenes that use it.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from .. import limits, textures
from ..errors import InputFileError, SceneError
from ..geometry import TriangleMesh
from .messages import describe, join_path, quote
from .reading import Checker, Table

#: Largest texture file (bytes); decoding is capped separately by :data:`compare.textures.TEXTURE_MAX_PIXELS`.
TEXTURE_FILE_MAX_BYTES = 512 << 20


@dataclass(frozen=True)
class Resources:
    """Files a scene names that are held in memory instead of on disk, under the names the scene uses.

    A glTF file read directly becomes a scene that names its own primitives
    and images (:mod:`compare.scene.gltf.sources`); what the first reading
    decoded is kept here, under :func:`~compare.scene.gltf.sources.mesh_key`
    and :func:`~compare.scene.gltf.sources.image_key`, for every re-validation.

    Attributes
    ----------
    meshes : mapping of str to TriangleMesh
        Unchecked arrays as the file holds them (float32 values; the reader
        checks them and normalises the normals, as for any mesh file).
    images : mapping of str to (bytes, suffix)
        Images' bytes and suffix (``.png``, ``.jpg``).
    digest : str
        SHA-256 of the files they came from (it enters the scene's digest).
    """

    meshes: Mapping[str, TriangleMesh] = field(default_factory=dict)
    images: Mapping[str, tuple[bytes, str]] = field(default_factory=dict)
    digest: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "meshes", MappingProxyType(dict(self.meshes)))
        object.__setattr__(self, "images", MappingProxyType(dict(self.images)))


def _wrap_modes(c: Checker, t: Table, path: str) -> tuple[str, str] | None:
    raw = t.raw("wrap", "repeat")
    key = join_path(path, "wrap")
    items = [raw, raw] if isinstance(raw, str) else raw if isinstance(raw, list) and len(raw) == 2 else None
    if items is None or not all(isinstance(w, str) for w in items):
        c.error(key, f"expected one of {', '.join(textures.WRAPS)} or an array [u, v] of them, found {describe(raw)}")
        return None
    bad = [w for w in items if w not in textures.WRAPS]
    if bad:
        c.error(key, f"{quote(bad[0])} is not one of: {', '.join(textures.WRAPS)}")
        return None
    return items[0], items[1]


def _gltf_image(c: Checker, key: str, fname: str, base_dir: Path, image: int,
                resources: Resources | None) -> tuple[bytes, str] | None:
    """(bytes, kind) of image ``image`` of a glTF file (held in the resources, or read), or None and an issue."""
    from .gltf.sources import image_key, read_gltf_image

    held = None if resources is None else resources.images.get(image_key(fname, image))
    if held is not None:
        data, suffix = held
    else:
        try:
            data, suffix = read_gltf_image(Path(os.path.realpath(os.path.join(base_dir, fname))), image, c.gltf_files)
        except SceneError as e:
            first = e.issues[0]
            c.error(key, f"texture {quote(fname)}: {first.path + ': ' if first.path else ''}{first.message}")
            return None
    kind = textures.image_kind("x" + suffix)
    assert kind is not None  # a glTF image is a PNG or a JPEG (checked where it is read)
    return data, kind


def _image_bytes(c: Checker, key: str, fname: str, base_dir: Path) -> bytes | None:
    """The image file's bytes, or None and an issue."""
    try:
        file = os.path.realpath(os.path.join(base_dir, fname))
        return limits.read_regular_file(file, TEXTURE_FILE_MAX_BYTES, what="a texture")
    except (OSError, ValueError) as e:  # a NUL, an unencodable name
        c.error(key, f"texture {quote(fname)}: {describe(fname)} is not a usable path ({e})")
    except InputFileError as e:
        where = f" (looked for {os.path.join(base_dir, fname)})" if e.reason == "file not found" else ""
        c.error(key, f"texture {quote(fname)}: {e.reason}{where}")
    return None


def read_texture(c: Checker, path: str, data: Any, base_dir: Path,
                 resources: Resources | None = None) -> textures.Texture | None:
    """A colour's texture table (module notes); None if it is invalid (recorded in ``c``)."""
    t = Table(c, data, path)
    fname = t.string("texture", required=True)
    key = join_path(path, "texture")
    gltf = fname is not None and Path(fname).suffix.lower() in (".gltf", ".glb")
    kind = None if fname is None else "gltf" if gltf else textures.image_kind(fname)
    if fname is not None and kind is None:
        c.error(key, f"{quote(fname)}: unsupported image format; expected "
                     f"{', '.join(sorted(textures.IMAGE_SUFFIXES))}, or a glTF file's image")
    image = t.integer("image", required=gltf, lo=0) if gltf or t.has("image") else None
    if t.has("image") and not gltf:
        c.error(join_path(path, "image"), "only a glTF file (.gltf, .glb) as the texture takes an image index")
        kind = None
    space = t.string("color_space", default="linear" if kind == "exr" else "srgb", choices=textures.COLOUR_SPACES)
    wrap = _wrap_modes(c, t, path)
    filt = t.string("filter", default="bilinear", choices=textures.FILTERS)
    factor = t.color("factor", default=1.0, what="factor")
    offset = t.color("offset", default=0.0, what="offset")
    t.finish()
    if fname is None or kind is None or space is None or wrap is None or filt is None or factor is None \
            or offset is None:
        return None
    if "\0" in fname:
        c.error(key, f"{describe(fname)}: the path contains a NUL character")
        return None
    if kind == "gltf":
        if image is None:
            return None
        found = _gltf_image(c, key, fname, base_dir, image, resources)
        if found is None:
            return None
        data_bytes, kind = found
    else:
        read = _image_bytes(c, key, fname, base_dir)
        if read is None:
            return None
        data_bytes = read
    try:
        texels = textures.decode_image(data_bytes, kind, space, name=fname)
    except InputFileError as e:
        c.error(key, f"texture {quote(fname)}: {e.reason}")
        return None
    return textures.Texture(texels, wrap, filt, factor, offset, fname, textures.sha256_of(data_bytes), space)


def read_colour_or_texture(c: Checker, t: Table, key: str, default: Any, base_dir: Path,
                           resources: Resources | None) -> tuple[tuple[float, float, float] | None,
                                                                 textures.Texture | None, bool]:
    """A material's colour (``color_diffuse``, ``color_specular``): (RGB, texture, ok).

    A constant colour gives (RGB, None, True); a texture (mean RGB, texture,
    True) after checking that no texel exceeds 1 (a reflectance); an invalid
    value (None, None, False).
    """
    raw = t.raw(key, default)
    path = join_path(t.path, key)
    if not isinstance(raw, dict):
        rgb = t.color(key, default=default, hi=1.0, what="reflectance")
        return rgb, None, rgb is not None
    tex = read_texture(c, path, raw, base_dir, resources)
    if tex is None:
        return None, None, False
    top = tex.maximum
    if (top > 1.0 + 1e-6).any() or (top < 0).any():
        worst = int(top.argmax())
        c.error(join_path(path, "texture"), f"texture {quote(tex.file)}: values up to {top[worst]:.6g} in channel "
                                            f"{'RGB'[worst]} (offset + factor·texel) exceed 1, a reflectance's bound")
        return None, None, False
    mean = tex.mean
    return (float(mean[0]), float(mean[1]), float(mean[2])), tex, True
