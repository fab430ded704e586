"""Textures: image files decoded into linear texels, with how they are sampled (docs/design.md §8).

A :class:`Texture` is what a material's ``color_diffuse`` or
``color_specular`` may be instead of a constant colour: an image decoded into
linear float32 RGB (``image``), how texture coordinates outside [0, 1] wrap
(per axis), how texels are filtered, and an affine map of its values
(``offset + factor·image``: the glTF base-colour factor, the Fresnel mix of a
metal). Both renderers sample the same float32 texels
(:meth:`Texture.texels`) with the same formula (:mod:`compare.filtering`).

==============  ======================================================  ==========================
file            decoded as                                              colour space (default)
==============  ======================================================  ==========================
PNG, JPEG       Pillow; 8-bit (and 16-bit grey) values / max,           ``srgb``: the IEC 61966-2-1
                grey replicated to RGB, alpha ignored, palettes         curve decoded; ``linear``:
                expanded                                                the values as they are
OpenEXR         OpenEXR; R, G, B (or Y) channels, half or float         ``linear`` (EXR is linear)
==============  ======================================================  ==========================

Texture coordinates follow glTF: (0, 0) is the image's top-left corner, v
grows downward (:mod:`compare.geometry`).
"""

from __future__ import annotations

import hashlib
import io
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt

from .errors import InputFileError

__all__ = ["COLOUR_SPACES", "FILTERS", "IMAGE_SUFFIXES", "TEXTURE_MAX_PIXELS", "WRAPS", "Texture",
           "decode_image", "srgb_to_linear"]

#: How texture coordinates outside [0, 1] wrap (glTF's REPEAT, MIRRORED_REPEAT, CLAMP_TO_EDGE).
WRAPS = ("repeat", "mirror", "clamp")
#: How texels are filtered: bilinear between the four nearest texel centres, or the nearest texel.
FILTERS = ("bilinear", "nearest")
#: How an image file's values become linear values.
COLOUR_SPACES = ("srgb", "linear")
#: Image files a texture may be, by suffix (lowercase).
IMAGE_SUFFIXES = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg", ".exr": "exr"}
#: Largest image (width × height) a texture may be: 8192² texels, 768 MiB of float32 RGB per renderer.
TEXTURE_MAX_PIXELS = 8192 * 8192


def srgb_to_linear(c: npt.ArrayLike) -> np.ndarray:
    """The sRGB decoding curve (IEC 61966-2-1) in float64: c/12.92 up to 0.04045, else ((c + 0.055)/1.055)^2.4."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


@dataclass(frozen=True, eq=False)
class Texture:
    """An image and how it is sampled.

    Attributes
    ----------
    image : ndarray, (H, W, 3) float32
        Linear values of the decoded image (read-only); row 0 is the top.
    wrap : (str, str)
        Wrap mode along u and along v, each one of :data:`WRAPS`.
    filter : str
        One of :data:`FILTERS`.
    factor, offset : (float, float, float)
        The value a lookup gives is ``offset + factor·image`` (per channel).
    file : str
        The file as the scene names it ("" for an image made in memory).
    sha256 : str
        SHA-256 of the file's bytes as read (the scene's digest covers it).
    colour_space : str
        How the file was decoded (:data:`COLOUR_SPACES`).
    """

    image: np.ndarray
    wrap: tuple[str, str] = ("repeat", "repeat")
    filter: str = "bilinear"
    factor: tuple[float, float, float] = (1.0, 1.0, 1.0)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    file: str = ""
    sha256: str = field(default="", repr=False)
    colour_space: str = "linear"

    def __post_init__(self) -> None:
        image = np.ascontiguousarray(np.asarray(self.image, dtype=np.float32))
        if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
            raise ValueError(f"a texture image has shape (H, W, 3), not {image.shape}")
        image.setflags(write=False)
        object.__setattr__(self, "image", image)
        if any(w not in WRAPS for w in self.wrap) or len(self.wrap) != 2:
            raise ValueError(f"wrap {self.wrap!r}: expected two of {', '.join(WRAPS)}")
        if self.filter not in FILTERS:
            raise ValueError(f"filter {self.filter!r}: expected one of {', '.join(FILTERS)}")

    @property
    def width(self) -> int:
        return int(self.image.shape[1])

    @property
    def height(self) -> int:
        return int(self.image.shape[0])

    def values(self) -> np.ndarray:
        """``offset + factor·image`` per texel, (H, W, 3) float64."""
        return np.asarray(self.offset) + np.asarray(self.factor) * self.image.astype(np.float64)

    @property
    def maximum(self) -> np.ndarray:
        """The largest value per channel, (3,) float64: bilinear filtering never exceeds it."""
        return np.asarray(self.offset) + np.asarray(self.factor) * self.image.reshape(-1, 3).max(axis=0)

    @property
    def mean(self) -> np.ndarray:
        """The mean value over texels per channel, (3,) float64."""
        return np.asarray(self.offset) + np.asarray(self.factor) * self.image.reshape(-1, 3).mean(axis=0,
                                                                                                   dtype=np.float64)

    def texels(self, scale: float = 1.0) -> np.ndarray:
        """The texels both renderers filter: float32 of ``scale·(offset + factor·image)``, (H, W, 3), read-only.

        Computed in float64 and rounded once, so every caller gets the same
        float32 values (a material's ``k_diffuse`` or ``k_specular`` is the
        ``scale``).
        """
        out = np.ascontiguousarray((float(scale) * self.values()).astype(np.float32))
        out.setflags(write=False)
        return out


def decode_image(data: bytes, kind: str, colour_space: str, *, name: str = "the image") -> np.ndarray:
    """An image file's bytes as linear float32 RGB, (H, W, 3).

    Parameters
    ----------
    data : bytes
        The file's content.
    kind : {"png", "jpeg", "exr"}
    colour_space : {"srgb", "linear"}
        ``srgb`` applies :func:`srgb_to_linear` to the values (of [0, 1]).
    name : str
        What messages call the image.

    Raises
    ------
    InputFileError
        The bytes are not an image of that kind, or it is larger than
        :data:`TEXTURE_MAX_PIXELS`.
    """
    if colour_space not in COLOUR_SPACES:
        raise ValueError(f"colour space {colour_space!r}: expected one of {', '.join(COLOUR_SPACES)}")
    rgb = _decode_exr(data, name) if kind == "exr" else _decode_pillow(data, name)
    if not np.isfinite(rgb).all():
        raise InputFileError(name, "the image holds NaN or infinite values")
    if colour_space == "srgb":
        return srgb_to_linear(rgb).astype(np.float32)
    return rgb.astype(np.float32)


def _check_size(name: str, width: int, height: int) -> None:
    if width * height > TEXTURE_MAX_PIXELS:
        raise InputFileError(name, f"the image is {width}x{height} texels, more than the "
                                   f"{TEXTURE_MAX_PIXELS:,} a texture may have; scale it down")


def _decode_pillow(data: bytes, name: str) -> np.ndarray:
    """PNG or JPEG through Pillow: values in [0, 1], (H, W, 3) float64."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as im:
            _check_size(name, *im.size)
            mode = im.mode
            if mode in ("I;16", "I;16B", "I;16L", "I"):
                grey = np.asarray(im, dtype=np.float64) / 65535.0
                return np.repeat(grey[..., None], 3, axis=-1)
            if mode in ("L", "LA", "1"):
                grey = np.asarray(im.convert("L"), dtype=np.float64) / 255.0
                return np.repeat(grey[..., None], 3, axis=-1)
            return np.asarray(im.convert("RGB"), dtype=np.float64) / 255.0
    except (UnidentifiedImageError, OSError, ValueError, Image.DecompressionBombError) as e:
        if isinstance(e, InputFileError):
            raise
        raise InputFileError(name, f"not a readable PNG or JPEG image ({' '.join(str(e).split()) or type(e).__name__})"
                             ) from None


def _decode_exr(data: bytes, name: str) -> np.ndarray:
    """OpenEXR through OpenEXR (from a private temporary copy of the bytes): (H, W, 3) float64."""
    from .exr import ExrError, read_exr

    fd, tmp = tempfile.mkstemp(suffix=".exr")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            layers, _ = read_exr(tmp)
        except ExrError as e:
            raise InputFileError(name, f"not a readable OpenEXR image ({str(e).rpartition(': ')[2]})") from None
    finally:
        os.unlink(tmp)
    if "" not in layers:
        raise InputFileError(name, f"the EXR has no R, G, B (or Y) channels at its top level; "
                                   f"layers: {', '.join(sorted(layers)) or 'none'}")
    img = np.asarray(layers[""], dtype=np.float64)
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
    elif img.shape[2] == 4:
        img = img[..., :3]  # R, G, B, A: alpha ignored
    elif img.shape[2] != 3:
        raise InputFileError(name, f"the EXR has {img.shape[2]} channels at its top level; expected R, G, B or Y")
    _check_size(name, img.shape[1], img.shape[0])
    return img


def sha256_of(data: bytes) -> str:
    """The hex SHA-256 of ``data`` (what enters a scene's digest for a texture file)."""
    return hashlib.sha256(data).hexdigest()


def image_kind(path: str | os.PathLike[str]) -> str | None:
    """``png``, ``jpeg`` or ``exr`` from a file name's suffix; None for another one."""
    return IMAGE_SUFFIXES.get(Path(os.fsdecode(path)).suffix.lower())
