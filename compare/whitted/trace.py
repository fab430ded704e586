"""Whitted ray tracing: the local model with shadow rays, plus recursive mirror and glass rays (docs/design.md §6).

W, the ladder's ray-tracing rung, is the local renderer carried one step further
(Whitted 1980, in the physical units of docs/design.md §1): from each camera
sample, at the surface it sees,

* a Phong / Blinn-Phong surface gets the local model with shadow rays, exactly
  as the shadowed local frame Lv computes it (the ambient term ρ_a·L_a
  unshadowed, emission, each light's diffuse and specular terms times its
  shadow ray); at the first hit it *is* Lv's sample, the same code on the same
  fragment;
* a ``mirror`` (reflectance R) adds R times the radiance W along the mirrored
  ray; a one-sided mirror seen from behind is black, as Mitsuba's ``conductor``;
* a ``dielectric`` (ior η, transmittance T) adds F·W(reflected) +
  (1 − F)·T·(η_i/η_t)²·W(refracted): F the exact unpolarised Fresnel
  reflectance (Mitsuba's own ``mi.fresnel``), total internal reflection where
  there is no refracted ray, and the (η_i/η_t)² by which radiance changes
  across an interface (Mitsuba's ``dielectric`` in radiance transport);
* a ray that leaves the scene sees the sky (the ambient light's radiance L_a,
  as a camera ray that misses does in the local frames).

Both branches are followed at every dielectric, to at most ``depth`` specular
vertices per path (a delta surface met after that adds only its emission)
while a ray's weight exceeds :data:`MIN_WEIGHT`: the tree of rays is traced
level by level, each level one wavefront of the rays still alive (compacted),
their contributions scattered into their samples.  A secondary hit is shaded by the local renderer's own shader and
shadow rays (:class:`compare.local.shading.Shader`), its viewer the ray's
origin.  Everything runs on the local renderer's Mitsuba BVH (the scene's own
float32 triangles) and samples: a reference pass's, or the local renderer's
stratified grid.  JIT variants only (the tree of wavefronts is Dr.Jit's).

**Flat W** (``shading="flat"``): Whitted ray tracing of the faceted mesh with flat shading.  Every vertex
of a path takes its triangle's face normal: mirrors and glass reflect and refract about it (each facet a
plane mirror), and a non-specular hit gets one colour per face, the local model evaluated at the triangle's
centroid about its face normal with the ray's origin as viewer (at the first hit the camera: the flat
shadowed local frame's colours), its shadow rays from the hit itself as in the flat local frames.  Gouraud
W is declined: its vertex colours are computed for one viewer, the camera, and do not transfer to a
reflected ray's (docs/design.md §6).
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from ..local.options import LocalRenderError, check_shading, check_units
from ..local.raycast import NO_FACE, Raycaster
from ..local.render import LocalRenderer
from ..mitsuba.samples import PassSamples
from ..scene import Scene

__all__ = ["DEPTH", "KIND_DIELECTRIC", "KIND_LOCAL", "KIND_MIRROR", "MIN_WEIGHT", "W_SHADINGS", "WhittedRenderer",
           "camera_frame", "check_w_shading", "material_kinds", "specular_vertex"]

#: The most specular (mirror or glass) vertices a Whitted path follows.
DEPTH = 8

#: A ray whose weight (the product of its path's reflectances and Fresnel factors) is at most this in every
#: channel is not followed: 2⁻²⁴, below the float32 resolution of a camera ray's weight 1 (Hall and
#: Greenberg's adaptive depth control; what it drops is a glass ball's ever fainter internal reflections).
MIN_WEIGHT = 2.0 ** -24

#: Material kinds: shaded by the local model, a mirror, a dielectric.
KIND_LOCAL, KIND_MIRROR, KIND_DIELECTRIC = 0, 1, 2

#: The shadings W is rendered in (module notes: Gouraud is declined).
W_SHADINGS = ("phong", "flat")


def check_w_shading(shading: str) -> str:
    """``shading`` if W renders it (:data:`W_SHADINGS`), else a :class:`LocalRenderError` saying why not."""
    if check_shading(shading) not in W_SHADINGS:
        raise LocalRenderError(f"Whitted ray tracing has no {shading!r} shading: Gouraud's vertex colours are "
                               "computed for the camera as viewer and do not transfer to reflected rays")
    return shading


class WhittedRenderer:
    """Whitted ray tracing of one scene on the local renderer's BVH, shader and samples (JIT variants).

    Parameters
    ----------
    scene : Scene
    spp : int, optional
        The local renderer's stratified samples per pixel (a perfect square), when ``samples`` is None.
    samples : PassSamples, optional
        A reference pass's own samples (:mod:`compare.mitsuba.samples`).
    depth : int
        The most specular vertices per path (:data:`DEPTH`).
    mi : module, optional
        ``mitsuba`` with a JIT variant set.
    """

    def __init__(self, scene: Scene, *, spp: int | None = None, samples: PassSamples | None = None,
                 depth: int = DEPTH, mi: ModuleType | None = None) -> None:
        if depth < 0:
            raise LocalRenderError(f"the Whitted depth must be >= 0, got {depth}")
        self.local = LocalRenderer(scene, spp=spp, mi=mi, samples=samples)
        if not self.local.variant.startswith(("llvm_", "cuda_")):
            raise LocalRenderError(f"Whitted ray tracing runs in a JIT variant only (this is {self.local.variant!r})")
        self.scene = scene
        self.depth = int(depth)
        self._kind, self._reflectance, self._transmittance, self._ior = material_kinds(
            scene, list(self.local.materials.names))
        self._two_sided = self.local.xp.bools(self.local.materials.two_sided) if scene.objects else None
        #: rays traced per level of the last frame (level 0: the camera rays)
        self.rays_per_level: list[int] = []

    @property
    def any_delta(self) -> bool:
        """Whether some object of the scene is a mirror or a dielectric (else W is Lv)."""
        return bool((self._kind != KIND_LOCAL).any())

    def use_samples(self, samples: PassSamples) -> None:
        """Take another reference pass's (or share's) samples for the next frames."""
        self.local.use_samples(samples)

    def render(self, *, units: str = "physical", shading: str = "phong") -> np.ndarray:
        """One frame of W: (H, W, 3) float32, the box filter's mean over each pixel's samples; ``shading``
        ``"phong"`` or ``"flat"`` (flat W, module notes)."""
        return self.render_images(units=units, shading=shading)[0]

    def render_images(self, *, units: str = "physical", shading: str = "phong") -> tuple[np.ndarray, np.ndarray]:
        """(W, We) of one frame, (H, W, 3) float32 each, the box filter's means.

        We is the part of W that arrives after exactly one specular vertex as emission (an emitter's, or the
        sky where the ray leaves the scene) and nothing else: what Mitsuba's direct illumination D also counts
        on a mirror or glass (a delta BSDF's sampled ray that meets an emitter), docs/design.md §4.
        """
        units, shading = check_units(units), check_w_shading(shading)
        loc = self.local
        cam = loc.camera
        h, w, spp = cam.height, cam.width, loc.spp
        if not self.scene.objects:
            return np.broadcast_to(np.asarray(loc.ambient, dtype=np.float32), (h, w, 3)).copy(), \
                np.zeros((h, w, 3), dtype=np.float32)
        with loc._running():
            samples = self._trace(units, h * w * spp, shading == "flat")

        def pixels(x: np.ndarray) -> np.ndarray:  # the box filter (one sample: the sample itself)
            if spp == 1:
                return x.reshape(h, w, 3)
            return x.reshape(h * w, spp, 3).astype(np.float64).mean(axis=1).astype(np.float32).reshape(h, w, 3)

        return pixels(samples[0]), pixels(samples[1])

    # ------------------------------------------------------------------ the tree of rays

    def _trace(self, units: str, n: int, flat: bool = False) -> tuple[np.ndarray, np.ndarray]:
        import drjit as dr

        loc, mi = self.local, self.local.mi
        xp, geometry = loc.xp, loc.geometry
        shader = loc._shader(units)
        colours = loc._colours_at("flat", units, True) if flat else None  # the flat local frame's, the camera's

        def faceted(frag: dict[str, Any]) -> dict[str, Any]:  # flat W: the face normal at every vertex
            return {**frag, "n": xp.gather(geometry.face_normals, frag["face"], frag["valid"])} if flat else frag

        kind, refl = xp.uints(self._kind), xp.colours(self._reflectance)
        trans, ior = xp.colours(self._transmittance), xp.floats(self._ior)
        to_world, to_camera, eye = camera_frame(loc)
        raycaster = loc.raycaster
        assert isinstance(raycaster, Raycaster)  # a JIT variant's (checked in __init__)
        acc, emitted = dr.zeros(mi.Color3f, n), dr.zeros(mi.Color3f, n)
        index = dr.arange(mi.UInt32, n)
        ray, d_cam = raycaster.rays(loc.samples, index)
        frag = faceted(geometry.fragments(raycaster.first_face_of(ray), d_cam))
        sample, weight, direction, view = index, mi.Color3f(1.0), mi.Vector3f(ray.d), None
        origin: Any = None
        self.rays_per_level = [n]
        for level in range(self.depth + 1):
            valid = frag["valid"]
            k = xp.gather(kind, frag["material"], valid)
            if flat:
                shaded = self._flat_colours(shader, colours, frag, valid, origin, to_camera, eye)
            else:
                shaded = shader.shade(frag["p"], frag["n"], frag["material"], valid, per_light=True, view=view), None
            local, emission = self._local_terms(shader, shaded, frag, valid, valid & (k == KIND_LOCAL))
            contribution = weight * local
            if level == 0:
                acc = contribution
            else:
                dr.scatter_reduce(dr.ReduceOp.Add, acc, contribution, sample)
            if level == 1:
                dr.scatter_reduce(dr.ReduceOp.Add, emitted, weight * emission, sample)
            if level == self.depth:
                break
            # one kernel per level: the hits, their shading and shadow rays, and the next level's rays
            children = self._spawn(frag, k, weight, direction, valid, refl, trans, ior, to_world, eye,
                                   also=(acc,) if level == 0 else ())
            if children is None:
                break
            lane, weight, origin, direction = children
            sample = dr.gather(mi.UInt32, sample, lane)
            alive = dr.width(sample)
            self.rays_per_level.append(alive)
            hit = mi.Ray3f(mi.Ray3f(origin, direction), mi.Float(dr.inf))
            pi = raycaster.mi_scene.ray_intersect_preliminary(hit, coherent=False)
            face = dr.select(pi.is_valid(), pi.prim_index, NO_FACE)
            u, v = pi.prim_uv[0], pi.prim_uv[1]
            frag = faceted(geometry.fragments(face, lam=[1.0 - u - v, u, v]))
            view = -to_camera(direction)
        dr.eval(acc, emitted)
        return tuple(np.asarray(dr.ravel(x).numpy()).reshape(n, 3)  # type: ignore[return-value]  # float32
                     for x in (acc, emitted))

    def _flat_colours(self, shader: Any, colours: Any, frag: dict[str, Any], valid: Any, origin: Any,
                      to_camera: Any, eye: Any) -> tuple[Any, Any]:
        """Flat W's (shaded, per-face gather) at fragments: the flat local frame's colours at the first hit
        (``origin`` None), else the local model at the face's centroid about its normal, the ray's origin as
        viewer."""
        import drjit as dr

        xp, g = self.local.xp, self.local.geometry
        if origin is None:
            return colours, frag["face"]
        c = xp.gather(g.centroids, frag["face"], valid)
        view = dr.normalize(to_camera(origin - self.local.mi.Point3f(*eye)) - c)
        return shader.shade(c, frag["n"], frag["material"], valid, per_light=True, view=view), None

    def _local_terms(self, shader: Any, shaded: tuple[Any, Any], frag: dict[str, Any], valid: Any,
                     lit: Any) -> tuple[Any, Any]:
        """The local model with shadow rays at fragments, ``shaded`` (its colours, and the faces to gather them
        at or None: they are the fragments'), the sky at misses; and its emitted part alone (the emission, or
        the sky)."""
        xp, loc = self.local.xp, self.local
        colours, faces = shaded
        terms = shader.fragment_terms(colours, (lambda x: x) if faces is None else (
            lambda x: xp.gather(x, faces, valid)), frag, valid)
        total = terms["ambient"]
        for light, dl, sl in zip(loc.lights, terms["diffuse"], terms["specular"], strict=True):
            vis = loc._light_visible(light, frag, lit)
            total = total + xp.select(vis, dl + sl, 0.0)
        total = xp.select(valid, total, 0.0)
        emitted = xp.select(valid, terms["emission"], loc._sky)
        return total + emitted, emitted

    def _spawn(self, frag: dict[str, Any], k: Any, weight: Any, direction: Any, valid: Any, refl: Any, trans: Any,
               ior: Any, to_world: Any, eye: Any, also: tuple[Any, ...] = ()) -> tuple[Any, Any, Any, Any] | None:
        """The next level's rays at the mirror and glass hits: (their parents' lanes, weights, origins,
        directions), or None if no ray is left; ``also``: arrays to evaluate in the same kernel.

        The reflected rays of mirrors and dielectrics take the first half of a wavefront of twice the lanes, the
        refracted ones the second; only the rays that carry something are kept (compacted).
        """
        import drjit as dr

        loc = self.local
        mi = loc.mi
        v = specular_vertex(loc, frag, k, direction, valid, refl, trans, ior, self._two_sided, to_world, eye)
        mirror, glass, p_w, ng_w = v["mirror"], v["glass"], v["p_w"], v["ng_w"]
        reflected, refracted = v["reflected"], v["refracted"]
        w_r = weight * v["w_reflected"]
        w_t = dr.select(glass, weight * ((1.0 - v["f"]) * dr.square(v["eta_ti"])) * v["transmittance"], 0.0)
        alive_r = (mirror | glass) & (dr.max(w_r) > MIN_WEIGHT)
        alive_t = glass & (dr.max(w_t) > MIN_WEIGHT)
        n = dr.width(valid)
        w_r, w_t = dr.select(alive_r, w_r, 0.0), dr.select(alive_t, w_t, 0.0)
        mag = (1.0 + dr.max(dr.abs(p_w))) * float(mi.math.RayEpsilon)  # Mitsuba's Interaction::offset_p

        def origin(d: Any) -> Any:
            return p_w + ng_w * dr.mulsign(mag, dr.dot(ng_w, d))

        fields = [(w_r, w_t), (origin(reflected), origin(refracted)),
                  (dr.normalize(reflected), dr.normalize(refracted))]
        fields = [tuple(dr.select(valid, x, 0.0) for x in pair) for pair in fields]
        dr.eval(alive_r, alive_t, *[x for pair in fields for x in pair], *also)
        both = dr.arange(mi.UInt32, 2 * n)
        half = dr.opaque(mi.UInt32, n)  # not a literal: every level's and share's kernels are the first ones
        second = both >= half
        lane = dr.select(second, both - half, both)
        keep = dr.compress(dr.select(second, dr.gather(mi.Bool, alive_t, lane), dr.gather(mi.Bool, alive_r, lane)))
        if dr.width(keep) == 0:
            return None
        lane = dr.gather(mi.UInt32, lane, keep)
        second = dr.gather(mi.Bool, second, keep)
        out = [dr.select(second, dr.gather(type(t), t, lane), dr.gather(type(r), r, lane)) for r, t in fields]
        dr.eval(lane, *out)
        return lane, out[0], out[1], out[2]


def camera_frame(loc: LocalRenderer) -> tuple[Any, Any, list[float]]:
    """(to_world, to_camera, eye) of the local renderer's camera: its rotation of vectors camera → world and
    back (Dr.Jit vectors; Python floats as coefficients, so no Dr.Jit constant is shared between uses) and the
    eye's world position."""
    xp = loc.xp
    r = [[float(x) for x in row] for row in loc.camera.world_from_camera[:3, :3]]  # camera → world rotation
    eye = [float(x) for x in loc.camera.world_from_camera[:3, 3]]

    def to_world(v: Any) -> Any:
        return xp.vector3(*(v[0] * r[i][0] + v[1] * r[i][1] + v[2] * r[i][2] for i in range(3)))

    def to_camera(v: Any) -> Any:
        return xp.vector3(*(v[0] * r[0][j] + v[1] * r[1][j] + v[2] * r[2][j] for j in range(3)))

    return to_world, to_camera, eye


def material_kinds(scene: Scene, names: list[str]) -> tuple[np.ndarray, ...]:
    """Per material row (``names``, the local renderer's material table): (kind, reflectance R (…, 3),
    transmittance T (…, 3), ior η) of the mirror and dielectric models (zeros and ones elsewhere)."""
    mats = [scene.materials[n] for n in names]
    kind = np.array([KIND_MIRROR if m.model == "mirror" else KIND_DIELECTRIC if m.model == "dielectric"
                     else KIND_LOCAL for m in mats], dtype=np.uint32)
    reflectance = np.array([m.reflectance if m.reflectance is not None else (0.0, 0.0, 0.0)
                            for m in mats], dtype=np.float64).reshape(-1, 3)
    transmittance = np.array([m.transmittance for m in mats], dtype=np.float64).reshape(-1, 3)
    return kind, reflectance, transmittance, np.array([m.ior for m in mats], dtype=np.float64)


def specular_vertex(loc: LocalRenderer, frag: dict[str, Any], k: Any, direction: Any, valid: Any, refl: Any,
                    trans: Any, ior: Any, two_sided: Any, to_world: Any, eye: Any) -> dict[str, Any]:
    """A mirror or glass vertex met by rays of world-space ``direction``: its frame, Fresnel and new directions.

    Returns (Dr.Jit arrays, world space) ``p_w`` the point, ``n_w`` the interpolated shading normal (about which
    rays reflect and refract, as Mitsuba's shading frame), ``ng_w`` the face normal, ``cos_i`` = n·ωᵢ
    (ωᵢ = −direction), masks ``mirror`` (a mirror seen from its front, or two-sided) and ``glass``, ``f`` the
    exact unpolarised Fresnel reflectance (``mi.fresnel``; 1 beyond the critical angle), ``eta_ti`` = η_i/η_t,
    ``transmittance`` T, ``w_reflected`` the reflected ray's weight (R on a mirror, F on glass, 0 elsewhere)
    and the unnormalised ``reflected`` and ``refracted`` directions.  Shared by Whitted's rays and the
    reflection probes' look-ups (:mod:`compare.probes`).
    """
    import drjit as dr

    mi, xp = loc.mi, loc.xp
    p_w = to_world(frag["p"]) + xp.point(eye)
    n_w = to_world(frag["n"])  # interpolated shading normal, as Mitsuba's shading frame
    ng_w = to_world(xp.gather(loc.geometry.face_normals, frag["face"], valid))
    wi = -direction
    cos_i = dr.dot(n_w, wi)
    material = frag["material"]
    mirror = valid & (k == KIND_MIRROR)
    glass = valid & (k == KIND_DIELECTRIC)
    mirror = mirror & ((cos_i > 0) | xp.gather(two_sided, material, mirror))
    eta = xp.gather(ior, material, glass)
    f, cos_t, _, eta_ti = mi.fresnel(cos_i, eta)
    w_reflected = dr.select(mirror, xp.gather(refl, material, mirror), dr.select(glass, f, 0.0))
    return {"p_w": p_w, "n_w": n_w, "ng_w": ng_w, "cos_i": cos_i, "mirror": mirror, "glass": glass, "f": f,
            "eta_ti": eta_ti, "transmittance": xp.gather(trans, material, glass), "w_reflected": w_reflected,
            "reflected": n_w * (2.0 * cos_i) - wi,  # mirror and glass alike (either side)
            "refracted": n_w * (cos_i * eta_ti + cos_t) - wi * eta_ti}  # Mitsuba's refract(wi, n, cos_θt, η_ti)
