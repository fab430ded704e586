"""Cube maps: the texels of a reflection probe and their look-up by direction (docs/design.md §6).

A probe's cube map is six square faces of ``size``² texels, one per world axis
and sign, in the order +x, −x, +y, −y, +z, −z.  On face f = 2a + s (major axis a,
s = 1 for the negative side) a direction d has the face coordinates

    u = d_b / |d_a|,  v = d_c / |d_a|  ∈ [−1, 1],   b = (a + 1) mod 3, c = (a + 2) mod 3,

and texel (i, j) of the face (column i, row j) is centred on u = (2i + 1)/size − 1,
v = (2j + 1)/size − 1: its direction is ±e_a + u·e_b + v·e_c.  Texels are stored
flat, probe by probe, face by face, row by row (:func:`texel_index`).

The look-up (:func:`lookup`) is bilinear within a face, as a GPU's linear
texture filter: the four texels around the point, weighted by its fractional
position, as two linear interpolations a + t·(b − a) in u and one in v (four
equal texels give that value exactly).  Seams are handled by re-projection:
a neighbour that falls beyond the face's edge (within half a texel of it) is
the texel of the adjacent face that its centre's direction, on the extended
face plane, points into — seamless cube-map filtering, continuous across the
edges (at a cube corner, where three faces meet, the fourth neighbour is one
of the three).  Everything is Dr.Jit arrays of the current Mitsuba variant.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

__all__ = ["FACES", "face_coordinates", "lookup", "texel_directions", "texel_index"]

#: The faces, in storage order: (major axis, sign).
FACES: tuple[tuple[int, float], ...] = ((0, 1.0), (0, -1.0), (1, 1.0), (1, -1.0), (2, 1.0), (2, -1.0))


def _axis(mi: ModuleType, d: Any) -> tuple[Any, Any, Any]:
    """Per direction: (is x major, is y major, is z major), ties going to the earlier axis."""
    import drjit as dr

    ax, ay, az = dr.abs(d[0]), dr.abs(d[1]), dr.abs(d[2])
    is_x = (ax >= ay) & (ax >= az)
    is_y = ~is_x & (ay >= az)
    return is_x, is_y, ~is_x & ~is_y


def face_coordinates(mi: ModuleType, d: Any) -> tuple[Any, Any, Any]:
    """(face, u, v) of world-space directions ``d`` (any length but 0): the face they point into and their
    coordinates on it, u, v ∈ [−1, 1]."""
    import drjit as dr

    is_x, is_y, _ = _axis(mi, d)
    major = dr.select(is_x, d[0], dr.select(is_y, d[1], d[2]))
    b = dr.select(is_x, d[1], dr.select(is_y, d[2], d[0]))
    c = dr.select(is_x, d[2], dr.select(is_y, d[0], d[1]))
    face = dr.select(is_x, mi.UInt32(0), dr.select(is_y, mi.UInt32(2), mi.UInt32(4))) \
        + dr.select(major < 0, mi.UInt32(1), mi.UInt32(0))
    inv = dr.rcp(dr.abs(major))
    return face, b * inv, c * inv


def _face_direction(mi: ModuleType, face: Any, u: Any, v: Any) -> Any:
    """The direction ±e_a + u·e_b + v·e_c of face coordinates (u, v) on ``face`` (not normalised)."""
    import drjit as dr

    a = face // 2
    sign = dr.select((face & 1) == 1, -1.0, 1.0)
    x = dr.select(a == 0, sign, dr.select(a == 1, v, u))
    y = dr.select(a == 0, u, dr.select(a == 1, sign, v))
    z = dr.select(a == 0, v, dr.select(a == 1, u, sign))
    return mi.Vector3f(x, y, z)


def texel_directions(mi: ModuleType, size: int) -> Any:
    """The directions (unit, world space) of the centres of a cube map's 6·size² texels, in storage order."""
    import drjit as dr

    n = int(size)
    index = dr.arange(mi.UInt32, 6 * n * n)
    face, rest = index // (n * n), index % (n * n)
    i, j = rest % n, rest // n
    u = (2.0 * mi.Float(i) + 1.0) * (1.0 / n) - 1.0
    v = (2.0 * mi.Float(j) + 1.0) * (1.0 / n) - 1.0
    return dr.normalize(_face_direction(mi, face, u, v))


def texel_index(mi: ModuleType, probe: Any, face: Any, i: Any, j: Any, size: int) -> Any:
    """Flat index of texel (i, j) of ``face`` of ``probe``'s cube map."""
    n = int(size)
    return (probe * 6 + face) * (n * n) + j * n + i


def _texel(mi: ModuleType, face: Any, ci: Any, cj: Any, size: int) -> tuple[Any, Any, Any]:
    """(face, i, j) of the texel whose centre is at integer position (ci, cj) of ``face``'s plane, which may lie
    one texel beyond its edges: re-projected through its direction onto the face it points into."""
    import drjit as dr

    n = int(size)
    u = (2.0 * mi.Float(ci) + 1.0) * (1.0 / n) - 1.0
    v = (2.0 * mi.Float(cj) + 1.0) * (1.0 / n) - 1.0
    f, u2, v2 = face_coordinates(mi, _face_direction(mi, face, u, v))

    def cell(x: Any) -> Any:  # the texel a face coordinate falls in, kept on the face
        return mi.UInt32(dr.clip(mi.Int32(dr.floor((x + 1.0) * (0.5 * n))), 0, n - 1))

    return f, cell(u2), cell(v2)


def lookup(mi: ModuleType, texels: Any, probe: Any, d: Any, size: int, active: Any = True) -> Any:
    """Bilinear value (a colour) of ``probe``'s cube map in world-space directions ``d`` (module notes).

    Parameters
    ----------
    texels : mitsuba.Color3f
        Every probe's texels, flat (:func:`texel_index`).
    probe : mitsuba.UInt32
        The probe each direction looks into.
    d : mitsuba.Vector3f
        Directions (any length but 0).
    size : int
        Texels per face edge.
    active : mitsuba.Bool
        Where to look (0 elsewhere).
    """
    import drjit as dr

    n = int(size)
    face, u, v = face_coordinates(mi, d)
    x = (u + 1.0) * (0.5 * n) - 0.5  # texel centres at whole numbers
    y = (v + 1.0) * (0.5 * n) - 0.5
    x0, y0 = dr.floor(x), dr.floor(y)
    fx, fy = x - x0, y - y0
    i0, j0 = mi.Int32(x0), mi.Int32(y0)

    def at(di: int, dj: int) -> Any:
        f, i, j = _texel(mi, face, i0 + di, j0 + dj, n)
        return dr.gather(mi.Color3f, texels, texel_index(mi, probe, f, i, j, n), active)

    c00, c10, c01, c11 = at(0, 0), at(1, 0), at(0, 1), at(1, 1)
    top = c00 + fx * (c10 - c00)
    bottom = c01 + fx * (c11 - c01)
    return top + fy * (bottom - top)
