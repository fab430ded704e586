"""Objects: their shapes tessellated or read from mesh files, the memory that will take, and where they stand."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .. import geometry, limits
from ..errors import InputFileError, MeshError, SceneError
from .bounds import COORDINATE_LIMIT
from .messages import describe, join_path, quote
from .model import IDENT_RE, SHAPES, Object
from .reading import Checker, Table
from .transforms import read_transform

#: What a shape table gives: (mesh, the mesh file, its SHA-256), or (None, None, "") when it is invalid.
_Shape = tuple[geometry.TriangleMesh | None, Path | None, str]

#: shape → tessellation parameter → (default, lo, hi), inclusive bounds.
_TESSELLATION: dict[str, dict[str, tuple[int, int, int]]] = {
    "sphere": {"segments": (32, 3, 4096), "rings": (16, 2, 4096)},
    "rectangle": {"subdivisions": (1, 1, 1024)},
    "cube": {"subdivisions": (1, 1, 1024)},
    "disk": {"segments": (64, 3, 65536)},
    "mesh": {},
}


#: Stands in for the objects of a scene whose geometry was refused (too much memory): the rest of the
#: file is still checked, and the scene is never built from it.
_PLACEHOLDER = geometry.TriangleMesh(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
                                     np.array([[0, 1, 2]]))


def _mesh_path(base_dir: Path, fname: str) -> Path | None:
    """Where a mesh file named in a scene lies (symbolic links resolved), or None for an impossible path."""
    try:
        return Path(os.path.realpath(os.path.join(base_dir, fname)))
    except (OSError, ValueError):  # a NUL, an unencodable name
        return None


#: Mesh file formats, by suffix.
MESH_SUFFIXES = (".obj", ".ply", ".gltf", ".glb")


def _gltf_keys(c: Checker, t: Table, path: str, gltf: bool) -> tuple[str | None, int | None, bool]:
    """A glTF mesh file's ``primitive`` (required) and ``texcoord`` keys: (primitive, texcoord, ok)."""
    if not gltf:
        for k in ("primitive", "texcoord"):
            if t.has(k):
                t.raw(k)
                c.error(join_path(path, k), f"only a glTF mesh file (.gltf, .glb) takes {k!r}")
        return None, None, not (t.has("primitive") or t.has("texcoord"))
    primitive = t.string("primitive", required=True)
    texcoord = t.integer("texcoord", default=None, lo=0, hi=63) if t.has("texcoord") else None
    ok = primitive is not None and (texcoord is not None or not t.has("texcoord"))
    return primitive, texcoord, ok


def _read_gltf_mesh(c: Checker, key: str, fname: str, file: Path, primitive: str, texcoord: int | None,
                    smooth: bool) -> _Shape:
    """One primitive of a glTF file (held in the scene's resources, or read from the file)."""
    from .gltf.sources import mesh_key, read_gltf_primitive

    held = None if c.resources is None else c.resources.meshes.get(mesh_key(fname, primitive, texcoord))
    if held is not None:
        arrays, digest = held, c.resources.digest
    else:
        try:
            arrays, digest = read_gltf_primitive(file, primitive, texcoord, c.gltf_files)
        except SceneError as e:
            first = e.issues[0]
            c.error(key, f"{quote(fname)}: {first.path + ': ' if first.path else ''}{first.message}")
            return None, None, ""
    try:
        mesh = geometry.mesh_from_arrays(arrays.positions, arrays.faces, arrays.normals, arrays.uvs, smooth)
    except MeshError as e:
        c.error(key, f"{quote(fname)} {primitive}: {e}")
        return None, None, ""
    return mesh, file, digest


def _read_mesh_file(c: Checker, t: Table, path: str, smooth: bool, base_dir: Path) -> _Shape:
    """The mesh of a ``shape = "mesh"`` object: (mesh, file, sha256) or (None, None, "")."""
    fname = t.string("file", required=True)
    key = join_path(path, "file")
    if fname is None:
        return None, None, ""
    file = None if "\0" in fname else _mesh_path(base_dir, fname)
    if file is None:
        c.error(key, f"{describe(fname)}: the path contains a NUL character or cannot be encoded")
        return None, None, ""
    named = Path(base_dir) / fname  # the format is the name's, even through a symbolic link
    suffix = named.suffix.lower()
    primitive, texcoord, keys_ok = _gltf_keys(c, t, path, suffix in (".gltf", ".glb"))
    if suffix not in MESH_SUFFIXES:
        c.error(key, f"{quote(fname)}: unsupported mesh format; expected a .obj, .ply, .gltf or .glb file")
        return None, None, ""
    if not keys_ok:
        return None, None, ""
    if c.geometry_refused:
        return _PLACEHOLDER, file, ""
    if primitive is not None:
        return _read_gltf_mesh(c, key, fname, file, primitive, texcoord, smooth)
    try:
        data = limits.read_regular_file(file, limits.mesh_file_max_bytes(), what="a mesh file")
    except InputFileError as e:
        where = f" (looked for {file})" if e.reason == "file not found" else ""
        c.error(key, f"mesh file {quote(fname)}: {e.reason}{where}")
        return None, None, ""
    try:
        mesh = geometry.load_mesh(named, smooth, data=data, coordinate_limit=COORDINATE_LIMIT)
    except MeshError as e:
        c.error(key, f"{quote(fname)}: {e}")
        return None, None, ""
    return mesh, file, hashlib.sha256(data).hexdigest()


def _build_shape(c: Checker, t: Table, path: str, shape: str, smooth: bool, base_dir: Path) -> _Shape:
    """Tessellate a built-in shape or read a mesh file; returns (mesh, file, sha256) or (None, None, "")."""
    params: dict[str, int] = {}
    for key, (default, lo, hi) in _TESSELLATION[shape].items():
        v = t.integer(key, default=default, lo=lo, hi=hi)
        if v is not None:
            params[key] = v
    if len(params) != len(_TESSELLATION[shape]):
        return None, None, ""
    if shape == "mesh":
        return _read_mesh_file(c, t, path, smooth, base_dir)
    if t.has("file"):
        t.raw("file")
        c.error(join_path(path, "file"), f"only shape = \"mesh\" takes a file (shape is {shape!r})")
    if c.geometry_refused:
        return _PLACEHOLDER, None, ""
    if shape == "sphere":
        return geometry.sphere(params["segments"], params["rings"], smooth), None, ""
    if shape == "rectangle":
        return geometry.rectangle(params["subdivisions"]), None, ""
    if shape == "cube":
        return geometry.cube(params["subdivisions"]), None, ""
    return geometry.disk(params["segments"]), None, ""


def _check_world_extent(c: Checker, path: str, t: Table, mesh: geometry.TriangleMesh, world: np.ndarray) -> bool:
    """False (and an issue) if a vertex lands beyond ±COORDINATE_LIMIT in world space."""
    columns = mesh.positions.T  # column by column: NumPy's min(axis=0) of an (N, 3) array is ~40× slower
    lo, hi = np.array([c.min() for c in columns]), np.array([c.max() for c in columns])
    corners = np.array([[(lo, hi)[(k >> i) & 1][i] for i in range(3)] for k in range(8)])
    if np.abs(corners @ world[:3, :3].T + world[:3, 3]).max() <= COORDINATE_LIMIT:
        return True  # the box around the mesh stays inside: so does every vertex
    placed = mesh.positions @ world[:3, :3].T + world[:3, 3]
    bad = np.abs(placed).max(axis=1) > COORDINATE_LIMIT
    if not bad.any():
        return True
    i = int(np.argmax(bad))
    here = ", ".join(f"{x:g}" for x in mesh.positions[i])
    there = ", ".join(f"{x:g}" for x in placed[i])
    if t.has("file"):
        key, what = join_path(path, "file"), f"{quote(t.data['file'])}: the vertex at ({here})"
    else:
        key, what = join_path(path, "transform"), f"the {t.data.get('shape')}'s vertex at ({here})"
    c.error(key, f"{what} lands at ({there}) in world space after the transform, beyond ±{COORDINATE_LIMIT:g} "
                 "(the renderers work in 32-bit floats); scale or move the object less")
    return False


def _shape_tables(data: dict) -> list[tuple[str, dict]]:
    """(key path, table) of every table that will be tessellated: the objects, and area lights with a shape."""
    out: list[tuple[str, dict]] = []
    objects, lights = data.get("objects"), data.get("lights")
    for i, o in enumerate(objects if isinstance(objects, list) else []):
        if isinstance(o, dict):
            out.append((f"objects[{i}]", o))
    for i, light in enumerate(lights if isinstance(lights, list) else []):
        if isinstance(light, dict) and light.get("type") == "area" and "object" not in light:
            out.append((f"lights[{i}]", light))
    return out


def _estimate_shape(table: dict, base_dir: Path, resources: Any = None) -> tuple[str, int, str] | None:
    """(key to blame, bytes, what it is) for one shape table, from its raw values; None if unknown.

    Invalid values count as their defaults: validation reports them anyway.
    """
    shape = table.get("shape")
    if shape not in SHAPES:
        return None
    smooth = table.get("smooth", shape in ("sphere", "mesh"))
    smooth = smooth if isinstance(smooth, bool) else True
    params: dict[str, int] = {}
    for key, (default, lo, hi) in _TESSELLATION[shape].items():
        v = table.get(key, default)
        params[key] = v if isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi else default
    if shape != "mesh":
        vertices, faces = geometry.shape_counts(shape, **params)
        settings = ", ".join(f"{k} = {v}" for k, v in params.items())
        what = f"a {shape} of {faces:,} triangles ({settings})"
        return next(iter(params)), limits.mesh_memory(vertices, faces, smooth), what
    fname = table.get("file")
    if not isinstance(fname, str) or "\0" in fname:
        return None  # reading it reports why
    primitive, texcoord = table.get("primitive"), table.get("texcoord")
    if resources is not None and isinstance(primitive, str):
        from .gltf.sources import mesh_key

        held = resources.meshes.get(mesh_key(fname, primitive, texcoord if isinstance(texcoord, int) else None))
        if held is not None:
            return "file", limits.mesh_memory(held.vertex_count, held.face_count, smooth), \
                f"mesh {quote(fname)} {primitive} ({held.face_count:,} faces)"
    file = _mesh_path(base_dir, fname)
    size = None if file is None else limits.regular_file_size(file)
    if file is None or size is None:
        return None  # reading it reports why
    counts = None
    if fname.lower().endswith(".ply"):
        try:
            counts = limits.ply_header_counts(limits.read_head(file, 1 << 16))
        except InputFileError:
            return None
    what = f"mesh file {quote(fname)} ({limits.format_size(size)}" + (f", {counts[1]:,} faces)" if counts else ")")
    return "file", limits.mesh_file_memory(size, smooth, counts), what


def check_geometry_memory(c: Checker, data: dict, base_dir: Path) -> None:
    """Refuse (one issue, and ``c.geometry_refused``) objects whose estimated memory exceeds the limit.

    Runs before anything is tessellated or read: a sphere of 4096 × 4096
    segments is 33 million triangles, 2.4 GB to validate and ~16 GB to render.
    """
    estimates = [(path, e) for path, table in _shape_tables(data)
                 if (e := _estimate_shape(table, base_dir, c.resources))]
    total = sum(e[1] for _, e in estimates)
    over = limits.over_limit_text(total, "to tessellate and render") if estimates else None
    if over is None:
        return
    path, (key, size, what) = max(estimates, key=lambda pe: pe[1][1])
    if len(estimates) > 1:
        what = (f"{what}, the largest ({limits.format_size(size)}) of the scene's {len(estimates)} objects: "
                "together they")
    c.error(join_path(path, key),
            f"{what} would need {over}; use fewer triangles, or raise {limits.MEMORY_LIMIT_ENV}")
    c.geometry_refused = True


def read_object(c: Checker, path: str, data: Any, base_dir: Path, materials: Mapping[str, object], *,
                for_light: bool = False) -> Object | None:
    """Read an object table (or an area light's own shape). Returns an Object or None.

    ``materials`` holds the names an object may use (an object naming one that
    failed validation is not reported again).
    """
    t = Table(c, data, path)
    name = t.string("name", required=not for_light, pattern=IDENT_RE, what="object name")
    shape = t.string("shape", required=True, choices=SHAPES)
    material = None
    if not for_light:
        material = t.string("material", required=True)
        if material is not None and material not in materials:
            c.error(join_path(path, "material"),
                    f"unknown material {quote(material)}; defined: {', '.join(sorted(materials)) or 'none'}")
            material = None
    smooth = t.boolean("smooth", default=(shape == "sphere" or shape == "mesh"))
    world = read_transform(c, t.raw("transform", {}), join_path(path, "transform"))
    mesh: geometry.TriangleMesh | None = None
    file: Path | None = None
    digest = ""
    if shape is not None and smooth is not None:
        mesh, file, digest = _build_shape(c, t, path, shape, smooth, base_dir)
    t.finish(("radiance", "type") if for_light else None)
    if (shape is None or smooth is None or world is None or mesh is None
            or (not for_light and (name is None or material is None))):
        return None
    if not _check_world_extent(c, path, t, mesh, world):
        return None
    if np.linalg.det(world[:3, :3]) < 0:
        mesh = mesh.with_flipped_winding()  # a mirroring transform would turn face normals inward
    return Object(name or "", shape, material or "", smooth, mesh, world, file, digest)
