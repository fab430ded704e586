"""Patches: the scene's own world-space triangles, each cut into n² similar sub-triangles, and their sides.

A triangle v₀v₁v₂ whose longest edge is ℓ is cut, for a patch size h, into
n² congruent sub-triangles with n = ⌈ℓ / h⌉ (n = 1 without a patch size): the
barycentric grid of step 1/n, so every patch is a piece of a triangle that
Mitsuba and the other renderers see, and no new geometry exists anywhere.
A point of the triangle with barycentrics (u, v) (``prim_uv``: the point
(1 − u − v)·v₀ + u·v₁ + v·v₂) lies in grid cell (i, j) = (⌊n·u⌋, ⌊n·v⌋),
in its lower sub-triangle when the fractional parts sum below 1; patch
number ``i·(2n − i) + 2j`` (lower) or ``… + 1`` (upper) of the triangle
(:func:`locate`). A ray's hit therefore names its patch without a second
acceleration structure.

An *element* is a side of a patch that reflects light: the front (the side
the face normal (v₂ − v₁) × (v₃ − v₁) points to) of every patch, and the back
too where the material is two-sided. Light reaching the back of a one-sided
patch is absorbed there, as Mitsuba's one-sided BSDFs absorb it.

For display (Gouraud), every corner of the grid is a vertex, shared by the
patches around it on the same surface: the same object, and for a faceted
mesh (no vertex normals) only the faces of the same normal, so that a cube's
edges stay creases while a tessellated sphere is smooth across its
triangles. Vertices are identified exactly (original vertex, or edge and
reduced fraction along it, or face and grid point), so neighbouring
triangles with the same subdivision share the points of their common edge;
where their n differ the edge has T-junctions, shaded from each side's own
values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .. import limits
from ..geometry import frozen_array
from ..scene import AreaLight, Scene
from .options import RadiosityError, check_patch_size

__all__ = ["MAX_PATCHES", "Patches", "locate", "patch_count", "patch_size_for", "subdivisions"]

#: Most patches a scene may be cut into (each holds its rays' form factors, a few kilobytes).
MAX_PATCHES = 4 << 20
#: Bytes per patch held at once while its form factors are estimated, per ray of it (the ray's target, the
#: sorted copy, the sparse entries of the two triangles of the symmetrised matrix and their products).
BYTES_PER_PATCH_RAY = 48


def _world_triangles(scene: Scene) -> tuple[list[np.ndarray], list[np.ndarray], list[bool]]:
    """Every object's world-space vertex positions and faces (as :mod:`compare.local.raycast` uploads them)."""
    positions, faces, smooth = [], [], []
    for obj in scene.objects:
        world = obj.world_mesh()
        positions.append(world.positions)
        faces.append(world.faces)
        smooth.append(world.normals is not None)
    return positions, faces, smooth


def subdivisions(longest_edge: np.ndarray, patch_size: float | None) -> np.ndarray:
    """n = ⌈ℓ / h⌉ ≥ 1 per triangle (1 everywhere without a patch size), int64."""
    edge = np.asarray(longest_edge, dtype=np.float64)
    if patch_size is None:
        return np.ones(edge.shape, dtype=np.int64)
    # the ratio is rounded down by a relative 1e-12 first: an edge of exactly k·h gives k, not k + 1
    return np.maximum(1, np.ceil(edge / patch_size * (1.0 - 1e-12))).astype(np.int64)


def _longest_edges(tri: np.ndarray) -> np.ndarray:
    e = np.stack([tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 1], tri[:, 0] - tri[:, 2]], 1)
    return np.linalg.norm(e, axis=-1).max(axis=1)


def patch_count(scene: Scene, patch_size: float | None) -> int:
    """How many patches ``scene`` is cut into at ``patch_size`` (without building them)."""
    patch_size = check_patch_size(patch_size)
    total = 0
    for p, f in zip(*_world_triangles(scene)[:2], strict=True):
        total += int((subdivisions(_longest_edges(p[f]), patch_size) ** 2).sum())
    return total


def patch_size_for(scene: Scene, count: int) -> float:
    """The largest patch size that cuts ``scene`` into at least ``count`` patches (bisection on h).

    The count grows in steps as h falls (each triangle's n is an integer),
    so the result gives the first step at or above ``count``.
    """
    if not isinstance(count, int) or isinstance(count, bool) or count < 1:
        raise RadiosityError(f"a patch count must be a positive integer, got {count!r}")
    tri = [p[f] for p, f in zip(*_world_triangles(scene)[:2], strict=True)]
    if not tri:
        raise RadiosityError("the scene has no triangles to cut into patches")
    edges = np.concatenate([_longest_edges(t) for t in tri])
    if edges.shape[0] >= count:
        return float(edges.max()) * 1.000001
    hi = float(edges.max())  # 1 patch per triangle
    lo = hi / math.sqrt(count)  # every triangle cut at least √count times: ≥ count patches
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if int((subdivisions(edges, mid) ** 2).sum()) >= count:
            lo = mid
        else:
            hi = mid
    return lo


@lru_cache(maxsize=64)
def _template(n: int) -> np.ndarray:
    """The n² sub-triangles of the barycentric grid, in patch order: (n², 3, 2) grid corners (a, b)."""
    out = np.zeros((n * n, 3, 2), dtype=np.int64)
    for i in range(n):
        j = np.arange(n - i)
        first = i * (2 * n - i)
        lower = first + 2 * j
        out[lower, 0] = np.stack([np.full_like(j, i), j], -1)
        out[lower, 1] = np.stack([np.full_like(j, i + 1), j], -1)
        out[lower, 2] = np.stack([np.full_like(j, i), j + 1], -1)
        j = j[:-1]
        upper = first + 2 * j + 1
        out[upper, 0] = np.stack([np.full_like(j, i + 1), j], -1)
        out[upper, 1] = np.stack([np.full_like(j, i + 1), j + 1], -1)
        out[upper, 2] = np.stack([np.full_like(j, i), j + 1], -1)
    out.setflags(write=False)
    return out


def locate(n: np.ndarray, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The patch of a triangle (number within it) holding barycentrics (u, v), and the point's weights there.

    Parameters
    ----------
    n : array_like of int
        The triangle's subdivision.
    u, v : array_like
        Barycentrics of the point: (1 − u − v)·v₀ + u·v₁ + v·v₂.

    Returns
    -------
    index : ndarray of int64
        Patch number within the triangle (module notes).
    weights : ndarray, (..., 3)
        Barycentrics of the point in that patch, for its corners in
        :func:`_template` order.
    """
    n = np.asarray(n, dtype=np.int64)
    fu, fv = np.asarray(u, np.float64) * n, np.asarray(v, np.float64) * n
    i = np.clip(np.floor(fu).astype(np.int64), 0, n - 1)
    j = np.clip(np.floor(fv).astype(np.int64), 0, n - 1 - i)
    ru, rv = fu - i, fv - j
    upper = (ru + rv > 1.0) & (i + j < n - 1)
    index = i * (2 * n - i) + 2 * j + upper
    w_lower = np.stack([1.0 - ru - rv, ru, rv], -1)
    w_upper = np.stack([1.0 - rv, ru + rv - 1.0, 1.0 - ru], -1)
    return index, np.where(upper[..., None], w_upper, w_lower)


@dataclass(frozen=True, eq=False)
class Patches:
    """The patches and elements of a scene, world space.

    Attributes
    ----------
    patch_size : float or None
        Longest edge a patch may have [m]; None: the scene's triangles as they are.
    triangles : ndarray, (F, 3, 3) float64
        Every object's world-space triangles, face order of the scene's objects
        (the global face index of :mod:`compare.local.raycast`).
    face_normal : ndarray, (F, 3)
        Unit (v₂ − v₁) × (v₃ − v₁).
    face_object : ndarray, (F,) int32
    face_subdivision : ndarray, (F,) int64
        n of each triangle.
    first_patch : ndarray, (F + 1,) int64
        Patches of triangle t are ``first_patch[t]:first_patch[t + 1]``.
    corners : ndarray, (P, 3, 3) float64
        World-space corners of each patch (counter-clockwise like its triangle).
    area : ndarray, (P,)
        Patch areas [m²].
    patch_face : ndarray, (P,) int64
    element_of : ndarray, (P, 2) int64
        Element of each patch's front (column 0) and back (column 1); −1 where
        that side absorbs (the back of a one-sided material).
    element_patch : ndarray, (E,) int64
    element_side : ndarray, (E,) int8
        0 front, 1 back.
    rho : ndarray, (E, 3)
        Diffuse albedo ρ_d of each element's material (its specular albedo
        carries no light between patches: module notes of :mod:`compare.radiosity`).
    emission : ndarray, (E, 3)
        Radiance L_e [W·m⁻²·sr⁻¹] each element emits (the front of an area light's object).
    corner_vertex : ndarray, (P, 3) int64
        Display vertex of each patch corner (module notes), in [0, V).
    vertex_count : int
        V.
    object_closed : ndarray, (O,) bool
        Whether each object's mesh is closed (every edge shared by exactly two
        faces, in opposite directions): the surface of a solid, whose inside
        no light reaches.
    """

    patch_size: float | None
    triangles: np.ndarray
    face_normal: np.ndarray
    face_object: np.ndarray
    face_subdivision: np.ndarray
    first_patch: np.ndarray
    corners: np.ndarray
    area: np.ndarray
    patch_face: np.ndarray
    element_of: np.ndarray
    element_patch: np.ndarray
    element_side: np.ndarray
    rho: np.ndarray
    emission: np.ndarray
    corner_vertex: np.ndarray
    vertex_count: int
    object_closed: np.ndarray

    @property
    def patch_count(self) -> int:
        return int(self.area.shape[0])

    @property
    def element_count(self) -> int:
        return int(self.element_patch.shape[0])

    @property
    def element_area(self) -> np.ndarray:
        return self.area[self.element_patch]

    @property
    def element_normal(self) -> np.ndarray:
        """Unit normal of each element's side (the face normal, negated on backs), (E, 3)."""
        n = self.face_normal[self.patch_face[self.element_patch]]
        return np.where(self.element_side[:, None] == 1, -n, n)

    @property
    def element_object(self) -> np.ndarray:
        return self.face_object[self.patch_face[self.element_patch]]

    @classmethod
    def from_scene(cls, scene: Scene, patch_size: float | None = None, *, rays: int = 1) -> Patches:
        """Cut every triangle of ``scene`` to ``patch_size`` (see the module notes).

        ``rays`` (per element, for the memory estimate) lets a scene that
        would not fit be refused before anything is allocated.

        Raises
        ------
        RadiosityError
            ``patch_size`` is not a positive finite number, or the patches
            would be more than :data:`MAX_PATCHES` or not fit in memory.
        """
        patch_size = check_patch_size(patch_size)
        positions, faces, smooth = _world_triangles(scene)
        if not faces:
            raise RadiosityError("the scene has no objects: there is nothing to cut into patches")
        tri = np.concatenate([p[f] for p, f in zip(positions, faces, strict=True)])
        n_sub = subdivisions(_longest_edges(tri), patch_size)
        total = int((n_sub**2).sum())
        _check_size(total, patch_size, rays)
        first = np.concatenate([[0], np.cumsum(n_sub**2)])
        corners = np.empty((total, 3, 3))
        patch_face = np.empty(total, dtype=np.int64)
        for n in np.unique(n_sub):
            t = np.flatnonzero(n_sub == n)
            grid = _template(int(n)) / float(n)  # (n², 3, 2) barycentrics (u, v) of the corners
            w = np.concatenate([1.0 - grid.sum(-1, keepdims=True), grid], -1)  # (n², 3, 3) weights of v₀, v₁, v₂
            idx = first[t][:, None] + np.arange(n * n)
            corners[idx] = np.einsum("kcw,twx->tkcx", w, tri[t])
            patch_face[idx] = t[:, None]
        cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        length = np.linalg.norm(cross, axis=1, keepdims=True)
        face_normal = cross / np.where(length > 0, length, 1.0)
        face_object = np.concatenate([np.full(f.shape[0], i, np.int32) for i, f in enumerate(faces)])
        # every sub-triangle of a triangle has 1/n² of its area
        area = (0.5 * length[:, 0] / n_sub.astype(np.float64) ** 2)[patch_face]
        elements = _elements(scene, face_object[patch_face])
        welded = _welded(positions)
        vertex, v_count = _display_vertices(welded, faces, smooth, n_sub, first, face_normal)
        closed = np.array([_is_closed(w[f]) for w, f in zip(welded, faces, strict=True)], dtype=bool)
        return cls(patch_size=patch_size, triangles=frozen_array(tri), face_normal=frozen_array(face_normal),
                   face_object=frozen_array(face_object), face_subdivision=frozen_array(n_sub),
                   first_patch=frozen_array(first), corners=frozen_array(corners), area=frozen_array(area),
                   patch_face=frozen_array(patch_face), **elements, corner_vertex=frozen_array(vertex),
                   vertex_count=v_count, object_closed=frozen_array(closed))


def _check_size(total: int, patch_size: float | None, rays: int) -> None:
    what = "the scene's triangles" if patch_size is None else f"patch_size {patch_size:g} m"
    if total > MAX_PATCHES:
        raise RadiosityError(f"{what} cuts the scene into {total} patches, more than the {MAX_PATCHES} "
                             f"radiosity can hold; choose a larger patch_size")
    need = total * max(1, rays) * BYTES_PER_PATCH_RAY * 2  # up to two elements (sides) per patch
    text = limits.over_limit_text(need, f"for the form factors of {total} patches × {rays} rays")
    if text is not None:
        raise RadiosityError(f"{what}: {text}; choose a larger patch_size or fewer rays")


def _elements(scene: Scene, patch_object: np.ndarray) -> dict[str, np.ndarray]:
    """Which sides of which patches reflect, their albedo and emission."""
    n_obj = len(scene.objects)
    two_sided = np.array([scene.material_of(o).two_sided for o in scene.objects], dtype=bool)
    rho_obj = np.array([scene.material_of(o).rho_d for o in scene.objects], dtype=np.float64).reshape(n_obj, 3)
    emission_obj = np.zeros((n_obj, 3))
    for light in scene.lights:  # Mitsuba's area emitters: the front of the light's object (compare.mitsuba.bridge)
        if isinstance(light, AreaLight):
            emission_obj[scene.object_index(light.object)] += np.asarray(light.radiance, dtype=np.float64)
    p = patch_object.shape[0]
    back = two_sided[patch_object]
    element_of = np.full((p, 2), -1, dtype=np.int64)
    element_of[:, 0] = np.arange(p)
    element_of[back, 1] = p + np.arange(int(back.sum()))
    element_patch = np.concatenate([np.arange(p), np.flatnonzero(back)])
    side = np.concatenate([np.zeros(p, np.int8), np.ones(int(back.sum()), np.int8)])
    obj = patch_object[element_patch]
    emission = np.where(side[:, None] == 0, emission_obj[obj], 0.0)
    return {"element_of": frozen_array(element_of), "element_patch": frozen_array(element_patch),
            "element_side": frozen_array(side), "rho": frozen_array(rho_obj[obj]),
            "emission": frozen_array(emission)}


def _welded(positions: list[np.ndarray]) -> list[np.ndarray]:
    """Per object, an id for each vertex position (vertices at the same place share it: a sphere's seam)."""
    out, base = [], 0
    for p in positions:
        extent = float(np.abs(p).max()) if p.size else 1.0
        q = np.round(p / (1e-9 * max(extent, 1e-30))).astype(np.int64)
        _, inverse = np.unique(q, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        out.append(inverse + base)
        base += int(inverse.max()) + 1 if inverse.size else 0
    return out


def _is_closed(faces: np.ndarray) -> bool:
    """Whether every directed edge of ``faces`` (welded vertex ids) has its reverse, and once only."""
    if faces.shape[0] == 0:
        return False
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    directed, counts = np.unique(edges, axis=0, return_counts=True)
    if (counts != 1).any() or (directed[:, 0] == directed[:, 1]).any():
        return False
    reverse = np.unique(edges[:, ::-1], axis=0)
    return bool(np.array_equal(directed, reverse))


def _display_vertices(welded: list[np.ndarray], faces: list[np.ndarray], smooth: list[bool], n_sub: np.ndarray,
                      first: np.ndarray, face_normal: np.ndarray) -> tuple[np.ndarray, int]:
    """The display vertex of every patch corner (module notes): (P, 3) ids and their number."""
    fv = np.concatenate([w[f] for w, f in zip(welded, faces, strict=True)])  # welded vertex ids per face corner
    obj = np.concatenate([np.full(f.shape[0], i, np.int64) for i, f in enumerate(faces)])
    is_smooth = np.asarray(smooth, dtype=bool)[obj]
    # surfaces: a smooth object is one; a faceted one is split by face normal (its edges stay creases)
    qn = np.round(face_normal * 1e6).astype(np.int64)
    _, plane = np.unique(np.concatenate([obj[:, None], qn], 1), axis=0, return_inverse=True)
    group = np.where(is_smooth, -1 - obj, plane.reshape(-1))
    keys = np.empty((int(first[-1]), 3, 6), dtype=np.int64)
    for n in np.unique(n_sub):
        t = np.flatnonzero(n_sub == n)
        grid = _template(int(n))  # (n², 3, 2) grid corners (a, b)
        c = np.concatenate([int(n) - grid.sum(-1, keepdims=True), grid], -1)  # integer weights of v₀, v₁, v₂
        idx = first[t][:, None] + np.arange(n * n)
        keys[idx] = _corner_keys(c, int(n), fv[t], t, group[t])
    _, inverse = np.unique(keys.reshape(-1, 6), axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    return inverse.reshape(-1, 3), int(inverse.max()) + 1 if inverse.size else 0


def _corner_keys(c: np.ndarray, n: int, fv: np.ndarray, t: np.ndarray, group: np.ndarray) -> np.ndarray:
    """Exact identities of grid points: (kind, surface, …) rows, (T, n², 3, 6).

    A corner of the triangle is its welded vertex; a point on an edge is the
    edge's two welded vertices and the reduced fraction of the way from the
    smaller id to the larger; an inner point is the face and its grid point.
    """
    shape = (t.shape[0],) + c.shape[:2]
    w = np.broadcast_to(c, shape + (3,))  # integer weights of the triangle's corners
    ids = np.broadcast_to(fv[:, None, None, :], shape + (3,))
    nonzero = (w > 0).sum(-1)
    out = np.zeros(shape + (6,), dtype=np.int64)
    out[..., 1] = group[:, None, None]
    # a corner of the triangle
    at = nonzero == 1
    k = np.argmax(w, -1)
    out[..., 2] = np.where(at, np.take_along_axis(ids, k[..., None], -1)[..., 0], 0)
    # a point on an edge: the two corners with weight, ordered by id, the weight of the larger id over n, reduced
    on = nonzero == 2
    zero = np.argmin(w, -1)
    a_idx, b_idx = (zero + 1) % 3, (zero + 2) % 3
    ia = np.take_along_axis(ids, a_idx[..., None], -1)[..., 0]
    ib = np.take_along_axis(ids, b_idx[..., None], -1)[..., 0]
    wb = np.take_along_axis(w, b_idx[..., None], -1)[..., 0]
    wa = np.take_along_axis(w, a_idx[..., None], -1)[..., 0]
    lo, hi = np.minimum(ia, ib), np.maximum(ia, ib)
    w_hi = np.where(ib >= ia, wb, wa)
    g = np.gcd(w_hi, n)
    inner = nonzero == 3
    out[..., 0] = np.where(at, 0, np.where(on, 1, 2))
    out[..., 2] = np.where(on, lo, out[..., 2])
    out[..., 3] = np.where(on, hi, 0)
    out[..., 4] = np.where(on, w_hi // g, 0)
    out[..., 5] = np.where(on, n // g, 0)
    # an inner point: its face and grid point
    out[..., 2] = np.where(inner, t[:, None, None], out[..., 2])
    out[..., 3] = np.where(inner, w[..., 1], out[..., 3])
    out[..., 4] = np.where(inner, w[..., 2], out[..., 4])
    out[..., 5] = np.where(inner, n, out[..., 5])
    return out
