"""The patches on Dr.Jit: Mitsuba's BVH of the scene's own triangles, patch lookup, ray spawning, emitter sampling.

One :class:`DeviceScene` holds what every radiosity kernel needs, as arrays of
a JIT variant: the visibility scene of :class:`compare.local.raycast.Raycaster`
(every object's world-space float32 triangles in one Mitsuba mesh, the primitive
index of a hit being the global face index), each triangle's subdivision and
first patch, the patch corners, which element each side of a patch is, and the
emitters (the front of each area light's object) with the distribution that
samples a point on them uniformly by area.

Rays leave a surface as Mitsuba's own do (``Interaction::offset_p``: along
the geometric normal, by (1 + max|p|)·RayEpsilon), and shadow rays stop at
(1 − ShadowEpsilon) of the distance, so that visibility is the reference's.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from ..local.arrays import Jit
from ..local.raycast import NO_FACE, Raycaster
from ..scene import Scene
from .options import RadiosityError
from .patches import Patches

__all__ = ["NO_FACE", "DeviceScene", "Emitter", "rng"]


@dataclass(frozen=True)
class Emitter:
    """The emitting front of one object: its faces, area and radiance."""

    object_index: int
    first_face: int
    last_face: int
    area: float
    radiance: np.ndarray


def rng(mi: ModuleType, seed: int, stream: int, lane: Any) -> Any:
    """A PCG32 generator per lane: the lane's own sequence of stream ``stream`` of ``seed``.

    The seed reaches the kernel as an opaque value: a new seed does not compile a new kernel.
    """
    import drjit as dr

    v0, v1 = mi.sample_tea_32(dr.opaque(mi.UInt32, seed & 0xFFFFFFFF), lane)
    gen = mi.PCG32()
    gen.seed(mi.UInt64(v0), mi.UInt64(v1) * 64 + stream)
    return gen


class DeviceScene:
    """The scene and its patches as Dr.Jit arrays of a JIT Mitsuba variant.

    Parameters
    ----------
    scene : Scene
    patches : Patches
    mi : module
        ``mitsuba`` with a JIT (LLVM, CUDA) variant set.
    """

    def __init__(self, scene: Scene, patches: Patches, mi: ModuleType) -> None:
        if not mi.variant().startswith(("llvm_", "cuda_")):
            raise RadiosityError(f"radiosity runs on a JIT Mitsuba variant (llvm_*, cuda_*); "
                                 f"the current one is {mi.variant()!r}")
        import drjit as dr

        self.mi, self.dr, self.xp = mi, dr, Jit(mi)
        self.patches = patches
        self.raycaster = Raycaster(scene, mi)
        if int(self.raycaster.face_offsets[-1]) != patches.triangles.shape[0]:
            raise RadiosityError("the patches' triangles do not match the scene's objects")
        xp = self.xp
        self.ray_epsilon, self.shadow_epsilon = float(mi.math.RayEpsilon), float(mi.math.ShadowEpsilon)
        self.element_count = patches.element_count
        self.triangles = xp.floats(patches.triangles.reshape(-1))
        self.face_normal = xp.vectors(patches.face_normal)
        self.face_subdivision = xp.uints(patches.face_subdivision)
        self.first_patch = xp.uints(patches.first_patch[:-1])
        self.patch_face = xp.uints(patches.patch_face)
        self.corners = xp.floats(patches.corners.reshape(-1))
        element_of = np.where(patches.element_of < 0, NO_FACE, patches.element_of).astype(np.uint32)
        self.element_of = xp.uints(element_of.reshape(-1))
        self.element_patch = xp.uints(patches.element_patch)
        self.element_side = xp.uints(patches.element_side)
        self.face_closed = xp.bools(patches.object_closed[patches.face_object])
        self.rho = xp.colours(patches.rho)
        self.emitters = _emitters(scene, patches)
        face_emitter = np.full(patches.triangles.shape[0], NO_FACE, dtype=np.uint32)
        for k, em in enumerate(self.emitters):
            face_emitter[em.first_face:em.last_face] = k
        self.face_emitter = xp.uints(face_emitter)
        self.emitter_area = xp.floats([em.area for em in self.emitters] or [0.0])
        self.emitter_radiance = xp.colours(np.array([em.radiance for em in self.emitters]).reshape(-1, 3)
                                           if self.emitters else np.zeros((1, 3)))
        areas = 0.5 * np.linalg.norm(np.cross(patches.triangles[:, 1] - patches.triangles[:, 0],
                                              patches.triangles[:, 2] - patches.triangles[:, 0]), axis=1)
        self._emitter_pick = [mi.DiscreteDistribution(mi.Float(np.ascontiguousarray(
            areas[em.first_face:em.last_face], dtype=np.float32))) for em in self.emitters]

    # ------------------------------------------------------------------ geometry

    def vertex(self, table: Any, index: Any, corner: int, active: Any = True) -> Any:
        """Corner ``corner`` of triangle (or patch) ``index`` of a flat (N·9) table, as a Point3f."""
        dr, mi = self.dr, self.mi
        base = index * 9 + 3 * corner
        return mi.Point3f(dr.gather(mi.Float, table, base, active), dr.gather(mi.Float, table, base + 1, active),
                          dr.gather(mi.Float, table, base + 2, active))

    def point_in(self, table: Any, index: Any, b: Any, active: Any = True) -> Any:
        """The point of barycentrics ``b`` = (u, v) in triangle (or patch) ``index``: (1−u−v)·c₀ + u·c₁ + v·c₂."""
        c0 = self.vertex(table, index, 0, active)
        c1 = self.vertex(table, index, 1, active)
        c2 = self.vertex(table, index, 2, active)
        return c0 + (c1 - c0) * b[0] + (c2 - c0) * b[1]

    def locate(self, face: Any, uv: Any, active: Any = True) -> tuple[Any, Any]:
        """The patch holding barycentrics ``uv`` of ``face``, and the point's weights there (:func:`patches.locate`)."""
        dr, mi = self.dr, self.mi
        n = dr.gather(mi.UInt32, self.face_subdivision, face, active)
        nf = mi.Float(n)
        fu, fv = uv[0] * nf, uv[1] * nf
        i = dr.minimum(mi.UInt32(dr.maximum(fu, 0.0)), n - 1)  # float → unsigned floors a non-negative value
        j = dr.minimum(mi.UInt32(dr.maximum(fv, 0.0)), n - 1 - i)
        ru, rv = fu - mi.Float(i), fv - mi.Float(j)
        upper = (ru + rv > 1.0) & (i + j < n - 1)
        index = dr.gather(mi.UInt32, self.first_patch, face, active) + i * (2 * n - i) + 2 * j
        index = dr.select(upper, index + 1, index)
        w = [dr.select(upper, 1.0 - rv, 1.0 - ru - rv), dr.select(upper, ru + rv - 1.0, ru),
             dr.select(upper, 1.0 - ru, rv)]
        return index, w

    def element(self, patch: Any, front: Any, active: Any = True) -> Any:
        """Element of a patch's front or back side; :data:`NO_FACE` where that side absorbs."""
        dr, mi = self.dr, self.mi
        return dr.gather(mi.UInt32, self.element_of, patch * 2 + dr.select(front, 0, 1), active)

    def offset(self, p: Any, n: Any, d: Any) -> Any:
        """Mitsuba's ``offset_p``: ``p`` moved off the surface of geometric normal ``n`` toward ``d``."""
        dr = self.dr
        mag = (1.0 + dr.max(dr.abs(p))) * self.ray_epsilon
        return dr.fma(dr.mulsign(mag, dr.dot(n, d)), n, p)

    def segment(self, o: Any, d: Any, maxt: Any) -> Any:
        """A world-space ray ``o + t·d``, 0 < t < maxt."""
        mi = self.mi
        return mi.Ray3f(mi.Ray3f(o, mi.Vector3f(d)), mi.Float(maxt))

    def intersect(self, ray: Any, active: Any = True) -> Any:
        """Mitsuba's preliminary intersection with the scene's triangles."""
        return self.raycaster.mi_scene.ray_intersect_preliminary(ray, coherent=False, active=active)

    def occluded(self, ray: Any, active: Any = True) -> Any:
        return self.raycaster.mi_scene.ray_test(ray, active)

    # ------------------------------------------------------------------ emitters

    def sample_emitter(self, k: int, u: Any, sample: Any, active: Any = True) -> tuple[Any, Any]:
        """A point of emitter ``k``, uniform by area (a triangle ∝ its area, then uniform in it).

        Returns the point and the unit normal of its triangle (world space);
        the density is 1 / ``emitters[k].area`` per unit area.
        """
        mi = self.mi
        em = self.emitters[k]
        local = self._emitter_pick[k].sample(u, active)
        face = local + em.first_face
        b = mi.warp.square_to_uniform_triangle(sample)
        y = self.point_in(self.triangles, face, b, active)
        return y, self.dr.gather(mi.Vector3f, self.face_normal, face, active)

    def emitter_pdf_solid_angle(self, emitter: Any, dist2: Any, cos_e: Any, active: Any = True) -> Any:
        """Solid-angle density of sampling the emitter point at ``dist2`` [m²] seen at ``cos_e`` by area: r²/(A·cos)."""
        dr, mi = self.dr, self.mi
        area = dr.gather(mi.Float, self.emitter_area, emitter, active)
        return dr.select(active & (cos_e > 0), dist2 / (area * cos_e), 0.0)


def _emitters(scene: Scene, patches: Patches) -> list[Emitter]:
    """The objects whose front emits (area lights), with their faces, areas and radiance."""
    out = []
    offsets = np.searchsorted(patches.face_object, np.arange(len(scene.objects) + 1), side="left")
    tri = patches.triangles
    areas = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    for k in range(len(scene.objects)):
        first = patches.first_patch[offsets[k]]
        if offsets[k] == offsets[k + 1]:
            continue
        radiance = patches.emission[first]  # the object's first patch front (the element of index = patch)
        if not (radiance > 0).any():
            continue
        area = float(areas[offsets[k]:offsets[k + 1]].sum())
        if area <= 0:
            continue
        out.append(Emitter(k, int(offsets[k]), int(offsets[k + 1]), area, np.asarray(radiance, dtype=np.float64)))
    return out


def element_lanes(device: DeviceScene, e0: int, e1: int, per: int, seed: int, stream: int) -> tuple[Any, ...]:
    """One lane per (element, sample k) of elements e0..e1 − 1, ``per`` samples each: (e, k, its generator,
    its patch, the element's outward normal — the face normal, flipped for a back-side element — and the face
    normal itself)."""
    mi, dr = device.mi, device.dr
    lane = dr.arange(mi.UInt32, (e1 - e0) * per)
    local_e = lane // per
    k = lane - local_e * per
    e = local_e + e0
    gen = rng(mi, seed, stream, e * per + k)
    patch = dr.gather(mi.UInt32, device.element_patch, e)
    back_side = dr.gather(mi.UInt32, device.element_side, e) == 1
    n_face = dr.gather(mi.Vector3f, device.face_normal, dr.gather(mi.UInt32, device.patch_face, patch))
    return e, k, gen, patch, dr.select(back_side, -n_face, n_face), n_face

