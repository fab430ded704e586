"""Mesh files into arrays: Wavefront OBJ (UTF-8 or UTF-16 text) and PLY (ASCII or binary).

:func:`read_obj` and :func:`read_ply` return what a file holds: positions,
triangles (an array, when the file holds nothing else) or polygons (lists of
corner indices), normals and texture coordinates.
:func:`compare.geometry.load_mesh` triangulates the polygons
(:mod:`compare.polygons`) and checks the mesh.
"""

from __future__ import annotations

import io
import math
from collections.abc import Iterable

import numpy as np

from .errors import MeshError

__all__ = ["PLY_UV_NAMES", "MeshArrays", "read_obj", "read_ply"]


def _beyond(xyz: Iterable[float], limit: float | None) -> float | None:
    """The first coordinate of ``xyz`` beyond ±``limit`` (infinite ones included), or None."""
    if limit is None:
        return None
    return next((x for x in xyz if abs(x) > limit), None)


#: (positions, triangles (an array) or polygons (lists of corner indices), normals, texture coordinates).
MeshArrays = tuple[np.ndarray, np.ndarray | list[list[int]], np.ndarray | None, np.ndarray | None]


def _obj_text(data: bytes, name: str) -> str:
    """An OBJ file's text: UTF-8 (a byte-order mark dropped), or UTF-16 with its byte-order mark."""
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError as e:
            raise MeshError(f"{name} starts with a UTF-16 byte-order mark but is not UTF-16 text: {e}") from None
    if b"\0" in data[:4096]:
        raise MeshError(f"{name} holds NUL bytes: not a text OBJ file (UTF-16 without a byte-order mark, or a "
                        "binary file?); save it as UTF-8 or ASCII text")
    return data.decode("utf-8-sig", errors="replace")


# long: one loop over the file's records
def read_obj(data: bytes, name: str, coordinate_limit: float | None = None) -> MeshArrays:
    """Wavefront OBJ: ``v``, ``vt``, ``vn`` and ``f`` records; other records are ignored.

    Vertices that are referenced with different normals or texture
    coordinates are split, so the result has one of each per vertex;
    ``vt``'s v is flipped (v → 1 − v: OBJ counts it upward).
    """
    positions: list[list[float]] = []
    normals: list[list[float]] = []
    texcoords: list[list[float]] = []
    corners: list[tuple[int, int, int]] = []  # (position index, normal index or -1, texcoord index or -1)
    polygons: list[list[int]] = []
    key_of: dict[tuple[int, int, int], int] = {}
    with io.StringIO(_obj_text(data, name)) as f:
        for lineno, line in enumerate(f, 1):
            parts = line.split()
            if not parts or parts[0].startswith("#"):
                continue
            tag = parts[0]
            try:
                if tag == "v":
                    positions.append([float(x) for x in parts[1:4]])
                    if len(positions[-1]) != 3:
                        raise ValueError("a vertex needs 3 coordinates")
                    x = _beyond(positions[-1], coordinate_limit)
                    if x is not None:
                        raise ValueError(f"vertex {len(positions)} has coordinate {x:g}, beyond "
                                         f"±{coordinate_limit:g} (the renderers work in 32-bit floats)")
                elif tag == "vn":
                    normals.append([float(x) for x in parts[1:4]])
                    if len(normals[-1]) != 3:
                        raise ValueError("a normal needs 3 components")
                elif tag == "vt":
                    texcoords.append([float(x) for x in parts[1:3]])
                    if len(texcoords[-1]) == 1:
                        texcoords[-1].append(0.0)
                    if not texcoords[-1] or not all(math.isfinite(x) for x in texcoords[-1]):
                        raise ValueError("a texture coordinate needs 1 or 2 finite numbers")
                elif tag == "f":
                    if len(parts) < 4:
                        raise ValueError("a face needs at least 3 vertices")
                    poly = []
                    for ref in parts[1:]:
                        fields = ref.split("/")
                        vi = int(fields[0])
                        vi = vi - 1 if vi > 0 else len(positions) + vi
                        ni = ti = -1
                        if len(fields) >= 3 and fields[2]:
                            ni = int(fields[2])
                            ni = ni - 1 if ni > 0 else len(normals) + ni
                            if not 0 <= ni < len(normals):
                                raise ValueError(f"normal index {fields[2]} out of range")
                        if len(fields) >= 2 and fields[1]:
                            ti = int(fields[1])
                            ti = ti - 1 if ti > 0 else len(texcoords) + ti
                            if not 0 <= ti < len(texcoords):
                                raise ValueError(f"texture coordinate index {fields[1]} out of range")
                        if not 0 <= vi < len(positions):
                            raise ValueError(f"vertex index {fields[0]} out of range (have {len(positions)})")
                        key = (vi, ni, ti)
                        if key not in key_of:
                            key_of[key] = len(corners)
                            corners.append(key)
                        poly.append(key_of[key])
                    polygons.append(poly)
            except ValueError as e:
                raise MeshError(f"{name} line {lineno}: {e}") from None
    if not polygons:
        raise MeshError(f"{name} has no faces")
    pos = np.array(positions, dtype=np.float64)[[c[0] for c in corners]]
    nrm = uv = None
    if normals and all(c[1] >= 0 for c in corners):
        nrm = np.array(normals, dtype=np.float64)[[c[1] for c in corners]]
    if texcoords and all(c[2] >= 0 for c in corners):
        uv = np.array(texcoords, dtype=np.float64)[[c[2] for c in corners]]
        uv[:, 1] = 1.0 - uv[:, 1]  # OBJ's v counts upward, lightgap's (glTF's) downward
    return pos, polygons, nrm, uv


#: Names of a PLY vertex's texture coordinates, in the order they are looked for.
PLY_UV_NAMES = (("u", "v"), ("s", "t"), ("texture_u", "texture_v"), ("texture_s", "texture_t"))


def read_ply(data: bytes, name: str, coordinate_limit: float | None = None) -> MeshArrays:
    """A PLY file's positions, triangles (or polygons), normals and texture coordinates, if any."""
    from plyfile import PlyData

    fast = _read_binary_triangles(data)
    polygons: np.ndarray | list[list[int]]
    if fast is not None:
        v, polygons = fast
    else:
        try:
            ply = PlyData.read(io.BytesIO(data))
        except Exception as e:  # plyfile raises several types on malformed files
            raise MeshError(f"{name} is not a valid PLY file: {e}") from None
        names = [el.name for el in ply.elements]
        if "vertex" not in names:
            raise MeshError(f"{name} has no 'vertex' element")
        if "face" not in names:
            raise MeshError(f"{name} has no faces")
        v = ply["vertex"].data
        polygons = _ply_polygons(ply["face"].data, name, len(v))
    try:
        pos = np.stack([v["x"], v["y"], v["z"]], -1).astype(np.float64)
    except (ValueError, KeyError):
        raise MeshError(f"{name}: vertices need x, y and z properties") from None
    if coordinate_limit is not None:
        bad = np.abs(pos).max(axis=1, initial=0.0) > coordinate_limit  # NaN compares False: check() reports it
        if bad.any():
            i = int(np.argmax(bad))
            x = _beyond(pos[i], coordinate_limit)
            raise MeshError(f"{name}: vertex {i} (counting from 0) has coordinate {x:g}, beyond "
                            f"±{coordinate_limit:g} (the renderers work in 32-bit floats)")
    fields = v.dtype.names or ()
    nrm = uv = None
    if all(k in fields for k in ("nx", "ny", "nz")):
        nrm = np.stack([v["nx"], v["ny"], v["nz"]], -1).astype(np.float64)
    uv_names = next((pair for pair in PLY_UV_NAMES if all(k in fields for k in pair)), None)
    if uv_names is not None:
        uv = np.stack([v[uv_names[0]], v[uv_names[1]]], -1).astype(np.float64)
    return pos, polygons, nrm, uv


def _ply_polygons(fdata: np.ndarray, name: str, vertices: int) -> list[list[int]]:
    """The polygons of a PLY face element read by plyfile (each a list of vertex indices in range)."""
    key = next((k for k in ("vertex_indices", "vertex_index") if k in (fdata.dtype.names or ())), None)
    if key is None:
        raise MeshError(f"{name}: faces need a 'vertex_indices' list property")
    polygons: list[list[int]] = []
    for face in fdata[key]:
        poly = [int(i) for i in face]
        if len(poly) < 3:
            raise MeshError(f"{name}: a face has {len(poly)} vertices, expected at least 3")
        if min(poly) < 0 or max(poly) >= vertices:
            bad = next(i for i in poly if not 0 <= i < vertices)
            raise MeshError(f"{name}: face {len(polygons)} has vertex index {bad} outside [0, {vertices - 1}]")
        polygons.append(poly)
    if not polygons:
        raise MeshError(f"{name} has no faces")
    return polygons


def _read_binary_triangles(data: bytes) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertex records, triangles) of a binary PLY of triangles only, read at once with NumPy; None otherwise.

    The common layout (``vertex`` then ``face`` with one list property, every
    list of length 3, nothing after them) is read without a Python loop over
    faces; any other file (ASCII, polygons, more elements, a malformed one)
    gives None and is read by plyfile, which reports what is wrong.
    """
    from plyfile import PlyData, PlyListProperty

    try:
        stream = io.BytesIO(data)
        header = PlyData._parse_header(stream)  # plyfile's own header parser (its reader loops over faces)
    except Exception:
        return None
    elements = list(header.elements)
    if header.text or [e.name for e in elements] != ["vertex", "face"]:
        return None
    order = header.byte_order
    vertex, face = elements
    if any(isinstance(p, PlyListProperty) for p in vertex.properties):
        return None
    lists = [p for p in face.properties if isinstance(p, PlyListProperty)]
    if len(face.properties) != 1 or len(lists) != 1 or lists[0].name not in ("vertex_indices", "vertex_index"):
        return None
    v_dtype = np.dtype([(p.name, p.dtype(order)) for p in vertex.properties])
    f_dtype = np.dtype([("n", order + lists[0].len_dtype), ("i", order + lists[0].val_dtype, (3,))])
    start = stream.tell()
    v_end = start + vertex.count * v_dtype.itemsize
    if v_end + face.count * f_dtype.itemsize != len(data) or face.count == 0:
        return None
    records = np.frombuffer(data, dtype=v_dtype, count=vertex.count, offset=start)
    f = np.frombuffer(data, dtype=f_dtype, count=face.count, offset=v_end)
    if not (f["n"] == 3).all():
        return None
    return records, f["i"].astype(np.int64)
