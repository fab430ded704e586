"""glTF mesh primitives as triangle arrays: positions, triangles, normals and texture coordinates.

======================  =========================================================
primitive               becomes
======================  =========================================================
TRIANGLES (4)           its triangles, indexed or not
TRIANGLE_STRIP (5)      triangle k = (k, k+1, k+2), (k, k+2, k+1) for odd k (the
                        spec's winding), degenerate ones dropped
TRIANGLE_FAN (6)        triangle k = (k+1, k+2, 0)
POINTS, LINES, ...      skipped, with a warning
======================  =========================================================

Attributes: ``POSITION`` (required, float VEC3), ``NORMAL`` (float VEC3; absent:
flat shading, face normals, as the spec says), ``TEXCOORD_n`` (float or
normalised unsigned VEC2; the set the material's base-colour texture names).
Values stay float32 (the file's), so a mesh written to a PLY file and read
back is the same mesh. Skins and morph targets are not applied (the bind
pose is drawn), with a warning.
"""

from __future__ import annotations

import numpy as np

from ...errors import SceneIssue
from ...geometry import TriangleMesh
from .accessors import read_accessor
from .container import GltfFile
from .schema import pointer

__all__ = ["MODES", "primitive_counts", "read_primitive"]

#: glTF primitive modes by number.
MODES = {0: "POINTS", 1: "LINES", 2: "LINE_LOOP", 3: "LINE_STRIP", 4: "TRIANGLES", 5: "TRIANGLE_STRIP",
         6: "TRIANGLE_FAN"}


def _attribute(g: GltfFile, ptr: str, index: int, types: tuple[str, ...], floats_only: bool) -> np.ndarray:
    acc = g.doc["accessors"][index]
    kind = acc["type"]
    normalised = acc.get("normalized", False) and acc["componentType"] in (5121, 5123)
    if kind not in types or not (acc["componentType"] == 5126 or (normalised and not floats_only)):
        want = " or ".join(types) + (" of floats" if floats_only else " of floats or normalised unsigned integers")
        raise g.error(ptr, f"accessor {index} is a {kind} of component type {acc['componentType']}; expected {want}")
    return read_accessor(g, index).astype(np.float32, copy=False)


def _triangles(mode: int, indices: np.ndarray) -> np.ndarray:
    """(F, 3) triangles of a TRIANGLES, TRIANGLE_STRIP or TRIANGLE_FAN list of vertex indices."""
    n = indices.shape[0]
    if mode == 4:
        return indices[: n - n % 3].reshape(-1, 3)
    if n < 3:
        return np.zeros((0, 3), dtype=indices.dtype)
    k = np.arange(n - 2)
    if mode == 5:
        odd = (k % 2).astype(bool)
        tris = np.stack([indices[k], np.where(odd, indices[k + 2], indices[k + 1]),
                         np.where(odd, indices[k + 1], indices[k + 2])], -1)
    else:
        tris = np.stack([indices[k + 1], indices[k + 2], np.full(n - 2, indices[0])], -1)
    keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    return tris[keep]


def primitive_counts(g: GltfFile, mesh: int, prim: int) -> tuple[int, int]:
    """(vertices, triangles) a triangle primitive will have, from its accessors' counts (nothing decoded)."""
    p = g.doc["meshes"][mesh]["primitives"][prim]
    vertices = g.doc["accessors"][p["attributes"]["POSITION"]]["count"] if "POSITION" in p["attributes"] else 0
    n = g.doc["accessors"][p["indices"]]["count"] if "indices" in p else vertices
    mode = p.get("mode", 4)
    return vertices, (n // 3 if mode == 4 else max(n - 2, 0) if mode in (5, 6) else 0)


def read_primitive(g: GltfFile, mesh: int, prim: int, texcoord: int | None,
                   warnings: list[SceneIssue]) -> TriangleMesh | None:
    """Primitive ``prim`` of mesh ``mesh`` as unchecked float32 arrays; None (and a warning) for a non-triangle one.

    ``texcoord`` is the ``TEXCOORD_n`` set to keep (None: none).

    Raises
    ------
    SceneError
        At the attribute or the indices: a wrong accessor type, counts that
        differ, a vertex index out of range.
    """
    p = g.doc["meshes"][mesh]["primitives"][prim]
    ptr = pointer("meshes", mesh, "primitives", prim)
    mode = p.get("mode", 4)
    if mode not in (4, 5, 6):
        warnings.append(SceneIssue(g.file, ptr + "/mode", f"{MODES[mode]} primitives are skipped: both renderers "
                                                          "draw triangles only"))
        return None
    attrs = p["attributes"]
    if "POSITION" not in attrs:
        raise g.error(ptr + "/attributes", "a triangle primitive needs a POSITION attribute")
    positions = _attribute(g, ptr + "/attributes/POSITION", attrs["POSITION"], ("VEC3",), True)
    count = positions.shape[0]
    normals = uvs = None
    if "NORMAL" in attrs:
        normals = _attribute(g, ptr + "/attributes/NORMAL", attrs["NORMAL"], ("VEC3",), True)
    if texcoord is not None:
        key = f"TEXCOORD_{texcoord}"
        if key not in attrs:
            raise g.error(ptr + "/attributes", f"its material's texture reads {key}, which the primitive lacks")
        uvs = _attribute(g, ptr + "/attributes/" + key, attrs[key], ("VEC2",), False)
    for name, values in (("NORMAL", normals), (f"TEXCOORD_{texcoord}", uvs)):
        if values is not None and values.shape[0] != count:
            raise g.error(ptr + "/attributes/" + name, f"{values.shape[0]} elements, but POSITION has {count}")
    if "indices" in p:
        acc = g.doc["accessors"][p["indices"]]
        if acc["type"] != "SCALAR" or acc["componentType"] not in (5121, 5123, 5125) or acc.get("normalized"):
            raise g.error(ptr + "/indices", f"accessor {p['indices']} is not a SCALAR of unsigned integers")
        indices = read_accessor(g, p["indices"])[:, 0].astype(np.int64)
        if indices.size and int(indices.max()) >= count:
            raise g.error(ptr + "/indices", f"index {int(indices.max())} out of range for {count} vertices")
    else:
        indices = np.arange(count, dtype=np.int64)
    faces = _triangles(mode, indices)
    if faces.shape[0] == 0:
        warnings.append(SceneIssue(g.file, ptr, "the primitive has no triangles: skipped"))
        return None
    if p.get("targets"):
        warnings.append(SceneIssue(g.file, ptr + "/targets", "morph targets are not applied (the base shape "
                                                             "is drawn)"))
    return TriangleMesh(positions, faces, normals, uvs)
