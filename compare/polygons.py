"""Polygons of mesh files into triangles: fans where that is right, ear clipping where it is not.

A fan (0, k, k + 1) triangulates a convex polygon exactly, but a concave one
into overlapping triangles of both orientations (a 66-corner ring of area
0.244 becomes triangles of total area 3.22). :func:`triangulate` keeps the
fan for triangles and for polygons that are convex in their own plane, and
clips ears (``mapbox_earcut``, the library ``trimesh`` uses) for the others,
in 2-D coordinates of the polygon's best-fit plane (Newell's normal, which
follows the corners' order, so every triangle keeps the polygon's winding).
Polygons whose corners leave that plane by more than
:data:`PLANAR_TOLERANCE` of their size are counted: the caller warns.
Vectorised per corner count; only concave polygons reach the ear clipper,
one by one; the triangles keep the polygons' order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["PLANAR_TOLERANCE", "Triangulation", "triangulate"]

#: Largest distance of a corner from its polygon's best-fit plane, relative to the polygon's extent,
#: for the polygon to count as planar.
PLANAR_TOLERANCE = 1e-3


@dataclass(frozen=True)
class Triangulation:
    """Triangles of a set of polygons, and what was noticed on the way.

    Attributes
    ----------
    triangles : ndarray, (T, 3) int64
        Corner indices, each triangle wound as its polygon.
    clipped : int
        Concave polygons triangulated by ear clipping.
    non_planar : int
        Polygons that are not planar (:data:`PLANAR_TOLERANCE`).
    worst : float
        The largest distance from the plane found, relative to its polygon's extent.
    """

    triangles: np.ndarray
    clipped: int = 0
    non_planar: int = 0
    worst: float = 0.0

    def warning(self, name: str) -> str | None:
        """The message for a mesh file ``name``, if any polygon was not planar."""
        if not self.non_planar:
            return None
        return (f"{name}: {self.non_planar} polygon{'s' if self.non_planar != 1 else ''} not planar (corners up to "
                f"{self.worst:.2g} of the polygon's size from its best-fit plane): triangulated in that plane, "
                "the surface between the corners is a guess")


def _plane_frames(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Newell normal n (B, 3), and two in-plane axes u, v with u × v = n, of polygons p (B, K, 3)."""
    q = np.roll(p, -1, axis=1)
    n = np.stack([((p[..., 1] - q[..., 1]) * (p[..., 2] + q[..., 2])).sum(1),
                  ((p[..., 2] - q[..., 2]) * (p[..., 0] + q[..., 0])).sum(1),
                  ((p[..., 0] - q[..., 0]) * (p[..., 1] + q[..., 1])).sum(1)], axis=-1)
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])
    helper = np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    u = np.cross(helper, n)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return n, u, np.cross(n, u)


def _fan(polygons: np.ndarray) -> np.ndarray:
    k = polygons.shape[1]
    return np.stack([np.repeat(polygons[:, :1], k - 2, axis=1), polygons[:, 1:-1], polygons[:, 2:]],
                    axis=-1).reshape(-1, 3)


def _clip(xy: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Ear-clipped triangles of one polygon (its 2-D corners, counter-clockwise), as corner indices."""
    import mapbox_earcut

    local = np.asarray(mapbox_earcut.triangulate_float64(xy, np.array([len(xy)], dtype=np.uint32)),
                       dtype=np.int64).reshape(-1, 3)
    a, b, c = xy[local[:, 0]], xy[local[:, 1]], xy[local[:, 2]]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    local = np.where((area < 0)[:, None], local[:, [0, 2, 1]], local)  # the polygon's own winding
    if len(local) < len(xy) - 2:  # a degenerate (self-intersecting) outline: the fan keeps every corner
        return _fan(corners[None])
    return corners[local]


def triangulate(positions: np.ndarray, polygons: Sequence[Sequence[int]]) -> Triangulation:
    """Triangles of polygons (lists of corner indices into ``positions``, each of at least 3 corners).

    Triangles are kept as they are; a polygon convex in its best-fit plane
    becomes its fan; a concave one is ear-clipped (module notes). Polygon j's
    k − 2 triangles come in the polygons' order.
    """
    positions = np.asarray(positions, dtype=np.float64)
    sizes = np.fromiter((len(poly) for poly in polygons), dtype=np.int64, count=len(polygons))
    offsets = np.concatenate([[0], np.cumsum(sizes - 2)])
    triangles = np.empty((int(offsets[-1]), 3), dtype=np.int64)
    clipped = non_planar = 0
    worst = 0.0
    for k in np.unique(sizes):
        which = np.flatnonzero(sizes == k)
        idx = np.asarray([polygons[int(j)] for j in which], dtype=np.int64).reshape(len(which), int(k))
        rows = (offsets[which][:, None] + np.arange(k - 2)).reshape(-1)  # where their triangles go
        if k == 3:
            triangles[rows] = idx
            continue
        p = positions[idx]
        n, u, v = _plane_frames(p)
        centre = p.mean(axis=1, keepdims=True)
        extent = np.maximum(np.ptp(p, axis=1).max(axis=1), np.finfo(float).tiny)
        off = np.abs(((p - centre) * n[:, None]).sum(-1)).max(axis=1) / extent
        non_planar += int((off > PLANAR_TOLERANCE).sum())
        worst = max(worst, float(off.max(initial=0.0)))
        xy = np.stack([((p - centre) * u[:, None]).sum(-1), ((p - centre) * v[:, None]).sum(-1)], axis=-1)
        # convex (counter-clockwise in its plane): every turn between consecutive edges is a left turn
        e = np.roll(xy, -1, axis=1) - xy
        nxt = np.roll(e, -1, axis=1)
        turn = e[..., 0] * nxt[..., 1] - e[..., 1] * nxt[..., 0]
        convex = (turn >= -1e-12 * extent[:, None] ** 2).all(axis=1)
        tris = _fan(idx).reshape(len(which), int(k) - 2, 3)
        for b in np.flatnonzero(~convex):
            tris[b] = _clip(xy[b], idx[b])
            clipped += 1
        triangles[rows] = tris.reshape(-1, 3)
    return Triangulation(triangles, clipped, non_planar, worst)
