"""Interpolation: the perspective-correct barycentrics of fragments, and every varying interpolated with them.

Perspective-correct barycentrics: for a sample direction d through the eye
(camera space, eye at the origin) and a triangle p₀p₁p₂, the edge functions of
homogeneous rasterisation are e₀ = d·(p₁×p₂), e₁ = d·(p₂×p₀), e₂ = d·(p₀×p₁),
and λᵢ = eᵢ / (e₀ + e₁ + e₂). They are the barycentrics of the point where
the ray meets the triangle's plane (each eᵢ is proportional to the volume of
the tetrahedron from the eye to the opposite sub-triangle), which is what
screen-space barycentrics divided by w and renormalised give in hardware.

The interpolation runs on the vertex stage's buffers as arrays of the
variant's namespace ``xp`` (:mod:`~compare.local.arrays`):
:class:`GeometryArrays` holds them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .raycast import NO_FACE
from .shading import interpolate
from .vertices import VertexBuffer

__all__ = ["GeometryArrays"]


class GeometryArrays:
    """The vertex stage's camera-space buffers and each face's and vertex's material, as arrays of ``xp``.

    Parameters
    ----------
    xp : namespace
        The array operations of the variant (:func:`compare.local.arrays.for_variant`).
    vertices : VertexBuffer
    object_material : ndarray, (O,)
        Material index of each object (:class:`~compare.local.shading.MaterialTable`).

    Attributes
    ----------
    positions, normals : vectors
        Per vertex, camera space.
    faces : unsigned vectors
        The three vertex indices of each face.
    face_normals, centroids : vectors
        Per face, camera space (the flat shading's normal and point).
    face_material, vertex_material, face_object : unsigned integers
    u, v : scalars, or None
        Texture coordinates per vertex, when the vertex stage carries them.
    """

    def __init__(self, xp: Any, vertices: VertexBuffer, object_material: np.ndarray) -> None:
        vb = vertices
        self.xp = xp
        self.positions = xp.vectors(vb.positions)
        self.normals = xp.vectors(vb.normals)
        self.faces = xp.uvectors(vb.faces)
        self.face_normals = xp.vectors(vb.face_normals)
        self.centroids = xp.vectors(vb.face_centroids)
        om = object_material
        self.face_material = xp.uints(om[vb.face_object])
        self.vertex_material = xp.uints(om[vb.vertex_object])
        self.face_object = xp.uints(vb.face_object)
        self.u = self.v = None
        if vb.uvs is not None:
            self.u, self.v = xp.floats(vb.uvs[:, 0]), xp.floats(vb.uvs[:, 1])

    def fragments(self, face: Any, d_cam: Any = None, lam: list | None = None) -> dict[str, Any]:
        """Interpolation stage: perspective-correct barycentrics and the varyings of fragments.

        Parameters
        ----------
        face : unsigned integers of ``xp``
            Global face index of each fragment (:data:`NO_FACE`: none).
        d_cam : vectors of ``xp``, optional
            Camera-space direction of each fragment's ray; its barycentrics
            come from the edge functions (module notes).
        lam : list of 3 scalars of ``xp``, optional
            Barycentrics given directly instead of ``d_cam``.
        """
        xp = self.xp
        valid = face != NO_FACE
        fi = xp.select(valid, face, 0)
        vidx = xp.gather(self.faces, fi, valid)
        corners = [vidx[0], vidx[1], vidx[2]]
        p = [xp.gather(self.positions, c, valid) for c in corners]  # camera space
        if lam is None:
            e = [xp.dot(d_cam, xp.cross(p[1], p[2])), xp.dot(d_cam, xp.cross(p[2], p[0])),
                 xp.dot(d_cam, xp.cross(p[0], p[1]))]  # homogeneous edge functions
            total = e[0] + e[1] + e[2]
            # perspective-correct barycentrics; Mitsuba found the hit inside the triangle, so only
            # rounding can make one negative (or the sum vanish, for a ray in the triangle's plane)
            e = [xp.mulsign(xp.maximum(xp.mulsign(x, total), 0.0), total) for x in e]
            inv = xp.rcp(e[0] + e[1] + e[2])
            ok = xp.isfinite(inv)
            lam = [xp.select(ok, x * inv, 1.0 / 3.0) for x in e]
        n = xp.normalize(interpolate([xp.gather(self.normals, c, valid) for c in corners], lam))
        out = {
            "valid": valid, "face": fi, "corners": corners, "lam": lam,
            "p": interpolate(p, lam),  # camera space [m]
            "n": n,  # interpolated shading normal, camera space
            "material": xp.gather(self.face_material, fi, valid),
        }
        if self.u is not None:  # texture coordinates, perspective-correct as every varying
            out["u"] = interpolate([xp.gather(self.u, c, valid) for c in corners], lam)
            out["v"] = interpolate([xp.gather(self.v, c, valid) for c in corners], lam)
        return out
