"""A glTF file as a source of meshes and images for a TOML scene (and for a glTF file read directly).

A scene's object may take its triangles from one primitive of a glTF file,
and a texture its image from a glTF file's images::

    [[objects]]
    shape = "mesh"
    file = "room.glb"
    primitive = "/meshes/0/primitives/1"    # JSON pointer of the primitive
    texcoord = 0                            # the TEXCOORD_n set to read (optional)

    color_diffuse = { texture = "room.glb", image = 2 }

A glTF file read directly becomes exactly such a scene (its table names its
own file), so every re-validation of it (sweep points, quality presets)
reads the same file again; the first reading's arrays are kept in the scene's
:class:`~compare.scene.textures.Resources` under :func:`mesh_key` and
:func:`image_key`, and used instead where they are.
"""

from __future__ import annotations

import re
from pathlib import Path

from ...errors import SceneError
from ...geometry import TriangleMesh
from .container import GltfFile, read_gltf_file
from .meshes import read_primitive

__all__ = ["PRIMITIVE_RE", "image_key", "mesh_key", "read_gltf_image", "read_gltf_primitive"]

#: A primitive's JSON pointer, ``/meshes/M/primitives/P``.
PRIMITIVE_RE = re.compile(r"^/meshes/(\d+)/primitives/(\d+)$")


def mesh_key(file: str, primitive: str, texcoord: int | None) -> str:
    """The name a glTF primitive's arrays are held under in a scene's resources."""
    return f"{file}#{primitive}" + ("" if texcoord is None else f"?texcoord={texcoord}")


def image_key(file: str, image: int) -> str:
    """The name a glTF image's bytes are held under in a scene's resources."""
    return f"{file}#/images/{image}"


def _primitive_index(g: GltfFile, primitive: str) -> tuple[int, int]:
    m = PRIMITIVE_RE.match(primitive)
    if m is None:
        raise g.error("", f"{primitive!r} is not a primitive's JSON pointer (/meshes/M/primitives/P)")
    mesh, prim = int(m.group(1)), int(m.group(2))
    meshes = g.doc.get("meshes", [])
    if mesh >= len(meshes) or prim >= len(meshes[mesh]["primitives"]):
        raise g.error(primitive, "no such primitive in the file")
    return mesh, prim


def _file(path: Path, cache: dict[Path, GltfFile] | None) -> GltfFile:
    """The glTF file, read once per ``cache`` (one validation of a scene reads each file once)."""
    if cache is None:
        return read_gltf_file(path)
    if path not in cache:
        cache[path] = read_gltf_file(path)
    return cache[path]


def read_gltf_primitive(path: Path, primitive: str, texcoord: int | None,
                        cache: dict[Path, GltfFile] | None = None) -> tuple[TriangleMesh, str]:
    """(unchecked float32 arrays, SHA-256 of the file and its buffers) of a glTF file's primitive.

    Raises
    ------
    SceneError
        At the glTF file and a pointer (a non-triangle primitive included).
    """
    g = _file(path, cache)
    mesh, prim = _primitive_index(g, primitive)
    arrays = read_primitive(g, mesh, prim, texcoord, [])
    if arrays is None:
        raise g.error(primitive, "the primitive holds no triangles")
    return arrays, g.geometry_sha256()


def read_gltf_image(path: Path, image: int, cache: dict[Path, GltfFile] | None = None) -> tuple[bytes, str]:
    """(bytes, suffix) of a glTF file's image ``image`` (embedded or external).

    Raises
    ------
    SceneError
        At the glTF file and a pointer.
    """
    g = _file(path, cache)
    if image >= len(g.doc.get("images", [])):
        raise SceneError.single(g.file, f"/images/{image}", "no such image in the file")
    data, suffix, _ = g.image(image)
    return data, suffix
