"""Triangle meshes: the built-in shapes, mesh files and object transforms.

Every object of a scene ends up here as a :class:`TriangleMesh` in object space
plus a ``world_from_object`` matrix, so that the local renderer and Mitsuba see
exactly the same triangles.

Conventions follow Mitsuba's built-in shapes: ``sphere`` radius 1 at the
origin, ``rectangle`` [-1, 1]² in the z = 0 plane facing +z, ``disk`` radius 1
in z = 0 facing +z, ``cube`` [-1, 1]³. Triangles are wound counter-clockwise
seen from the side their normal points to: the face normal is
(v₂ − v₁) × (v₃ − v₁), as in the lecture and in Mitsuba.

Texture coordinates follow glTF (and Mitsuba's ``bitmap``): (u, v) = (0, 0) is
the top-left corner of the image, v grows downward. The built-in flat shapes
map [-1, 1]² to the whole image seen upright from their front (u = (x + 1)/2,
v = (1 − y)/2); Wavefront ``vt`` records count v upward and are flipped on
reading (v → 1 − v, as Mitsuba's OBJ loader does); PLY ``u``/``v`` (or
``s``/``t``, ``texture_u``/``texture_v``) are taken as they are.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from . import limits
from .errors import InputFileError, MeshError


def frozen_array(a: np.ndarray) -> np.ndarray:
    """A contiguous, read-only array (a view when ``a`` already is contiguous)."""
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """An indexed triangle mesh.

    Attributes
    ----------
    positions : ndarray, (V, 3) float64
        Vertex positions (object space unless said otherwise).
    faces : ndarray, (F, 3) int64
        Vertex indices of each triangle, counter-clockwise around the outward
        face normal.
    normals : ndarray, (V, 3) float64, or None
        Unit vertex normals for smooth shading; ``None`` for a faceted mesh
        (every renderer then uses the face normal).
    uvs : ndarray, (V, 2) float64, or None
        Texture coordinates per vertex (module notes: (0, 0) is the image's
        top-left corner); ``None`` for a mesh without them.
    warnings : tuple of str
        What reading its file noticed (non-planar polygons), for the scene's
        warnings.
    """

    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray | None = None
    uvs: np.ndarray | None = None
    warnings: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", frozen_array(np.asarray(self.positions, dtype=np.float64)))
        object.__setattr__(self, "faces", frozen_array(np.asarray(self.faces, dtype=np.int64)))
        if self.normals is not None:
            object.__setattr__(self, "normals", frozen_array(np.asarray(self.normals, dtype=np.float64)))
        if self.uvs is not None:
            object.__setattr__(self, "uvs", frozen_array(np.asarray(self.uvs, dtype=np.float64)))

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def face_count(self) -> int:
        return int(self.faces.shape[0])

    def face_normals(self) -> np.ndarray:
        """Unit face normals (v₂ − v₁) × (v₃ − v₁) / ‖…‖, shape (F, 3)."""
        v = self.positions[self.faces]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        length = np.linalg.norm(n, axis=1, keepdims=True)
        return n / np.where(length > 0, length, 1.0)

    def face_areas(self) -> np.ndarray:
        v = self.positions[self.faces]
        return 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)

    def transformed(self, world_from_object: np.ndarray) -> TriangleMesh:
        """The mesh in the frame ``world_from_object`` maps to.

        Positions are carried by the matrix, normals by the normal matrix
        (M⁻¹)ᵀ of its upper 3×3 block, then renormalised; texture
        coordinates stay as they are.
        """
        m = np.asarray(world_from_object, dtype=np.float64)
        p = self.positions @ m[:3, :3].T + m[:3, 3]
        n = None
        if self.normals is not None:
            n = self.normals @ normal_matrix(m).T
            n /= np.linalg.norm(n, axis=1, keepdims=True)
        return TriangleMesh(p, self.faces, n, self.uvs)

    def with_flipped_winding(self) -> TriangleMesh:
        return TriangleMesh(self.positions, self.faces[:, ::-1], self.normals, self.uvs, self.warnings)

    def check(self) -> None:
        """Raise :class:`MeshError` if the mesh is unusable."""
        if self.positions.ndim != 2 or self.positions.shape[1] != 3:
            raise MeshError(f"vertex positions have shape {self.positions.shape}, expected (V, 3)")
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise MeshError(f"faces have shape {self.faces.shape}, expected (F, 3)")
        if self.face_count == 0:
            raise MeshError("the mesh has no faces")
        if not np.isfinite(self.positions).all():  # (the fast test first; the message needs the slow one)
            bad = ~np.isfinite(self.positions).all(axis=1)
            raise MeshError(f"{int(bad.sum())} vertices are NaN or infinite (first: vertex {int(np.argmax(bad))})")
        if int(self.faces.min()) < 0 or int(self.faces.max()) >= self.vertex_count:
            out = (self.faces < 0) | (self.faces >= self.vertex_count)
            f = int(np.argmax(out.any(axis=1)))
            raise MeshError(
                f"face {f} has vertex index {int(self.faces[f][out[f]][0])} outside [0, {self.vertex_count - 1}]"
            )
        if self.normals is not None:
            if self.normals.shape != self.positions.shape:
                raise MeshError(f"normals have shape {self.normals.shape}, expected {self.positions.shape}")
            if not np.isfinite(self.normals).all():
                raise MeshError("vertex normals contain NaN or infinite values")
        if self.uvs is not None:
            if self.uvs.shape != (self.vertex_count, 2):
                raise MeshError(f"texture coordinates have shape {self.uvs.shape}, expected ({self.vertex_count}, 2)")
            if not np.isfinite(self.uvs).all():
                raise MeshError("texture coordinates contain NaN or infinite values")
        if not self._some_face_has_area():
            raise MeshError("every face of the mesh is degenerate (zero area)")

    def _some_face_has_area(self) -> bool:
        """Whether some face has a non-zero area (the first thousand faces looked at first: usually enough)."""
        head = TriangleMesh(self.positions, self.faces[:1024])
        return bool((head.face_areas() > 0).any()) or bool((self.face_areas() > 0).any())


def normal_matrix(world_from_object: np.ndarray) -> np.ndarray:
    """The normal matrix (M⁻¹)ᵀ of the upper 3×3 block of a 4×4 transform."""
    return np.linalg.inv(np.asarray(world_from_object, dtype=np.float64)[:3, :3]).T


def vertex_normals_from_faces(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted average of the face normals around each vertex (unit length)."""
    v = positions[faces]
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])  # length = 2 × area: area weighting
    n = np.zeros_like(positions)
    for k in range(3):
        np.add.at(n, faces[:, k], fn)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    fallback = np.array([0.0, 0.0, 1.0])
    return np.where(length > 0, n / np.where(length > 0, length, 1.0), fallback)


# --------------------------------------------------------------------------- transforms


def translation(t: ArrayLike) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def scaling(s: ArrayLike) -> np.ndarray:
    return np.diag([*np.broadcast_to(np.asarray(s, dtype=np.float64), (3,)), 1.0])


def rotation(axis: ArrayLike, angle_deg: float) -> np.ndarray:
    """Right-handed rotation by ``angle_deg`` degrees about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    t = math.radians(angle_deg)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    m = np.eye(4)
    m[:3, :3] = np.eye(3) + math.sin(t) * k + (1 - math.cos(t)) * (k @ k)
    return m


def world_from_object(translate: ArrayLike = (0, 0, 0), rotations: Iterable[tuple[ArrayLike, float]] = (),
                      scale: ArrayLike = 1.0) -> np.ndarray:
    """T·R·S: scale first, then the rotations in the order listed, then translate."""
    r = np.eye(4)
    for axis, angle in rotations:
        r = rotation(axis, angle) @ r
    return translation(translate) @ r @ scaling(scale)


def look_at(origin: ArrayLike, target: ArrayLike, up: ArrayLike) -> np.ndarray:
    """Mitsuba's ``look_at``: world_from_camera with +z forward, +x to the left.

    fwd = normalize(target − origin), left = normalize(up × fwd),
    up' = fwd × left; the columns of the 3×3 block are (left, up', fwd).
    """
    o = np.asarray(origin, dtype=np.float64)
    fwd = np.asarray(target, dtype=np.float64) - o
    fwd /= np.linalg.norm(fwd)
    left = np.cross(np.asarray(up, dtype=np.float64), fwd)
    left /= np.linalg.norm(left)
    new_up = np.cross(fwd, left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, new_up, fwd, o
    return m


def any_perpendicular(d: ArrayLike) -> np.ndarray:
    """A unit vector perpendicular to ``d`` (for an up vector that is never parallel)."""
    u = np.asarray(d, dtype=np.float64)
    u = u / np.linalg.norm(u)
    helper = np.array([0.0, 1.0, 0.0]) if abs(u[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    p = np.cross(u, helper)
    return p / np.linalg.norm(p)


# --------------------------------------------------------------------------- built-in shapes


def shape_counts(shape: str, *, segments: int = 0, rings: int = 0, subdivisions: int = 0) -> tuple[int, int]:
    """(vertices, triangles) of a built-in shape, without tessellating it.

    ========= ====================================== ====================
    shape     vertices                               triangles
    ========= ====================================== ====================
    sphere    segments·(rings − 1) + 2               2·segments·(rings − 1)
    rectangle (subdivisions + 1)²                    2·subdivisions²
    cube      6·(subdivisions + 1)²                  12·subdivisions²
    disk      segments + 1                           segments
    ========= ====================================== ====================

    Raises
    ------
    ValueError
        ``shape`` is not a built-in shape (mesh files have no fixed count).
    """
    if shape == "sphere":
        return segments * (rings - 1) + 2, 2 * segments * (rings - 1)
    if shape == "rectangle":
        return (subdivisions + 1) ** 2, 2 * subdivisions**2
    if shape == "cube":
        return 6 * (subdivisions + 1) ** 2, 12 * subdivisions**2
    if shape == "disk":
        return segments + 1, segments
    raise ValueError(f"{shape!r} is not a built-in shape; expected sphere, rectangle, cube or disk")



def sphere(segments: int = 64, rings: int = 32, smooth: bool = True) -> TriangleMesh:
    """UV sphere of radius 1: ``segments`` around the z axis, ``rings`` from pole to pole.

    Triangle count: 2·segments·(rings − 1). The normals of a smooth sphere are
    the analytic ones (the positions themselves).
    """
    if segments < 3 or rings < 2:
        raise MeshError(f"a sphere needs segments >= 3 and rings >= 2, got {segments} and {rings}")
    theta = np.linspace(0.0, np.pi, rings + 1)[1:-1]  # interior rings, from +z down
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    ring_pts = np.stack([st * np.cos(phi), st * np.sin(phi), np.broadcast_to(ct, (rings - 1, segments))], -1)
    positions = np.concatenate([[[0.0, 0.0, 1.0]], ring_pts.reshape(-1, 3), [[0.0, 0.0, -1.0]]])
    top, bottom = 0, positions.shape[0] - 1

    def idx(r: int, s: np.ndarray) -> np.ndarray:
        return 1 + r * segments + (s % segments)

    strips: list[np.ndarray] = []
    s = np.arange(segments)
    strips.append(np.stack([np.full(segments, top), idx(0, s), idx(0, s + 1)], -1))
    for r in range(rings - 2):
        a, b, c, d = idx(r, s), idx(r + 1, s), idx(r + 1, s + 1), idx(r, s + 1)
        strips.append(np.stack([a, b, c], -1))
        strips.append(np.stack([a, c, d], -1))
    last = rings - 2
    strips.append(np.stack([idx(last, s), np.full(segments, bottom), idx(last, s + 1)], -1))
    faces = np.concatenate(strips)
    return TriangleMesh(positions, faces, positions.copy() if smooth else None)


def rectangle(subdivisions: int = 1) -> TriangleMesh:
    """[-1, 1]² in z = 0 facing +z, as a grid of ``subdivisions``² quads."""
    if subdivisions < 1:
        raise MeshError(f"subdivisions must be >= 1, got {subdivisions}")
    n = subdivisions
    u = np.linspace(-1.0, 1.0, n + 1)
    x, y = np.meshgrid(u, u, indexing="xy")
    positions = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], -1)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="xy")
    v00 = (j * (n + 1) + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + n + 1, v00 + n + 2
    faces = np.concatenate([np.stack([v00, v10, v11], -1), np.stack([v00, v11, v01], -1)])
    return TriangleMesh(positions, faces, None, planar_uvs(positions))


def planar_uvs(positions: np.ndarray) -> np.ndarray:
    """The flat shapes' texture coordinates: [-1, 1]² onto the whole image, upright seen from +z.

    u = (x + 1)/2, v = (1 − y)/2 (v grows downward, the image's first row at y = 1).
    """
    p = np.asarray(positions, dtype=np.float64)
    return np.stack([(p[:, 0] + 1.0) * 0.5, (1.0 - p[:, 1]) * 0.5], -1)


def disk(segments: int = 64) -> TriangleMesh:
    """Radius 1 in z = 0 facing +z: a fan of ``segments`` triangles around the centre."""
    if segments < 3:
        raise MeshError(f"a disk needs segments >= 3, got {segments}")
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    positions = np.concatenate([[[0.0, 0.0, 0.0]], np.stack([np.cos(phi), np.sin(phi), np.zeros(segments)], -1)])
    s = np.arange(segments)
    faces = np.stack([np.zeros(segments, dtype=np.int64), 1 + s, 1 + (s + 1) % segments], -1)
    return TriangleMesh(positions, faces, None, planar_uvs(positions))


def cube(subdivisions: int = 1) -> TriangleMesh:
    """[-1, 1]³ with outward faces; each face a ``subdivisions``² grid with its own vertices."""
    face = rectangle(subdivisions)
    parts = []
    # the rectangle faces +z; rotate it onto the six faces, then push it out to distance 1
    for axis, angle in [((1, 0, 0), 0), ((1, 0, 0), 180), ((1, 0, 0), -90), ((1, 0, 0), 90),
                        ((0, 1, 0), 90), ((0, 1, 0), -90)]:
        m = translation((0, 0, 0)) @ rotation(axis, angle) @ translation((0, 0, 1))
        parts.append(face.transformed(m))
    positions = np.concatenate([p.positions for p in parts])
    offsets = np.cumsum([0] + [p.vertex_count for p in parts[:-1]])
    faces = np.concatenate([p.faces + o for p, o in zip(parts, offsets, strict=True)])
    uvs = np.concatenate([face.uvs for _ in parts])  # each face shows the whole image, as the rectangle does
    return TriangleMesh(np.round(positions, 15), faces, None, uvs)


# --------------------------------------------------------------------------- mesh files


def load_mesh(path: Path, smooth: bool, *, data: bytes | None = None,
              coordinate_limit: float | None = None) -> TriangleMesh:
    """Read a Wavefront .obj or a .ply file (ASCII or binary) into a triangle mesh.

    Polygons are triangulated in their own plane (:mod:`compare.polygons`:
    fans where convex, ear clipping where concave, a warning for non-planar
    ones). ``smooth`` keeps the file's vertex
    normals (or computes area-weighted ones if it has none); ``smooth=False``
    drops them so every renderer uses face normals.

    Parameters
    ----------
    path : Path
        The file; its suffix chooses the format, its name is used in messages.
    smooth : bool
    data : bytes, optional
        The file's content, already read (:func:`compare.limits.read_regular_file`);
        without it the file is read here, as a regular file of at most
        :func:`compare.limits.mesh_file_max_bytes`.
    coordinate_limit : float, optional
        Largest magnitude of a vertex coordinate; a vertex beyond it is an
        error naming it (both renderers work in 32-bit floats).

    Raises
    ------
    MeshError
        The file cannot be read, is malformed, or holds unusable geometry.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".obj", ".ply"):
        raise MeshError(f"unsupported mesh format {path.suffix!r}: expected .obj or .ply")
    if data is None:
        try:
            data = limits.read_regular_file(path, limits.mesh_file_max_bytes(), what="a mesh file")
        except InputFileError as e:
            raise MeshError(f"cannot read {path}: {e.reason}") from None
    from .mesh_files import read_obj, read_ply

    if suffix == ".obj":
        positions, polygons, normals, uvs = read_obj(data, path.name, coordinate_limit)
    else:
        positions, polygons, normals, uvs = read_ply(data, path.name, coordinate_limit)
    if isinstance(polygons, np.ndarray):  # triangles already
        return mesh_from_arrays(positions, polygons, normals, uvs, smooth)
    from .polygons import triangulate

    tri = triangulate(positions, polygons)
    warning = tri.warning(path.name)
    return mesh_from_arrays(positions, tri.triangles, normals, uvs, smooth,
                            warnings=(warning,) if warning else ())


def mesh_from_arrays(positions: ArrayLike, faces: ArrayLike, normals: ArrayLike | None, uvs: ArrayLike | None,
                     smooth: bool, warnings: tuple[str, ...] = ()) -> TriangleMesh:
    """A checked mesh from the arrays a mesh file holds (every mesh reader ends here).

    ``smooth`` keeps the vertex normals given, normalised (or computes
    area-weighted ones where none are given, or some are unusable);
    ``smooth=False`` drops them. Texture coordinates are kept either way.

    Raises
    ------
    MeshError
        The mesh is unusable (:meth:`TriangleMesh.check`).
    """
    mesh = TriangleMesh(np.asarray(positions), np.asarray(faces), None, None if uvs is None else np.asarray(uvs),
                        tuple(warnings))
    mesh.check()
    if not smooth:
        return mesh
    if normals is not None:
        n = np.asarray(normals, dtype=np.float64)
        if n.shape == mesh.positions.shape and np.isfinite(n).all():
            length = np.linalg.norm(n, axis=1, keepdims=True)
            if (length > 0).all():
                return TriangleMesh(mesh.positions, mesh.faces, n / length, mesh.uvs, mesh.warnings)
    return TriangleMesh(mesh.positions, mesh.faces, vertex_normals_from_faces(mesh.positions, mesh.faces), mesh.uvs,
                        mesh.warnings)


def ply_bytes(mesh: TriangleMesh) -> bytes:
    """A binary little-endian PLY of the mesh: float32 positions, normals and ``u``/``v`` if any, int32 triangles.

    Reading it back (:func:`load_mesh`) gives the same mesh wherever its
    values are float32 numbers (as a glTF file's are).
    """
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    if mesh.normals is not None:
        fields += [("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4")]
    if mesh.uvs is not None:
        fields += [("u", "<f4"), ("v", "<f4")]
    vertex = np.empty(mesh.vertex_count, dtype=fields)
    vertex["x"], vertex["y"], vertex["z"] = mesh.positions.T
    if mesh.normals is not None:
        vertex["nx"], vertex["ny"], vertex["nz"] = mesh.normals.T
    if mesh.uvs is not None:
        vertex["u"], vertex["v"] = mesh.uvs.T
    face = np.empty(mesh.face_count, dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"], face["i"] = 3, mesh.faces
    props = "".join(f"property float {n}\n" for n, _ in fields)
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {mesh.vertex_count}\n{props}"
              f"element face {mesh.face_count}\nproperty list uchar int vertex_indices\nend_header\n")
    return header.encode("ascii") + vertex.tobytes() + face.tobytes()


def write_ply(path: Path, mesh: TriangleMesh) -> None:
    """Write a binary little-endian PLY (:func:`ply_bytes`) to ``path``."""
    Path(path).write_bytes(ply_bytes(mesh))
