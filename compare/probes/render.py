"""Le, local illumination with reflection probes: mirrors and glass shaded from cube maps (docs/design.md §6).

The real-time engines' "additional method" for reflection and refraction
(Blinn and Newell's environment map, Greene's cube map, the reflection probes
of today's engines): per mirror or dielectric object, a *probe*, a cube map
(:mod:`~compare.probes.cubemap`) of 6 × ``size``² texels rendered by the local
renderer from the object's centre (its world bounding box's), with the object
itself hidden (it neither sees nor shadows itself in its probe).  Each texel is
what Lv computes for a camera there: the shadowed local model (ambient ρ_a·L_a
unshadowed, emission, each light's diffuse and specular terms times its shadow
ray) of the surface its centre's ray meets, seen from the probe's centre, and
the sky L_a (the ambient light's radiance) where it meets none, as a camera ray
that misses does in the local frames.

A frame of Le is Lv's frame with the probes' light added at the mirror and
glass samples, at each sample the surface it sees:

* a Phong / Blinn-Phong surface is Lv's sample itself: the same shader on the
  same fragment with the same shadow rays, summed and box-filtered in the same
  order, so that Le − Lv is zero there bit for bit;
* a mirror (reflectance R; black from behind unless two-sided, as in W) adds
  R·P(r), P the bilinear look-up of its own probe and r the view ray reflected
  about the interpolated shading normal (Whitted's own vertex,
  :func:`compare.whitted.trace.specular_vertex`): the reflected ray is taken
  to start at the probe's centre, so parallax (the ray's true origin),
  self-reflection and contact are what the probe misses;
* a dielectric (ior η, transmittance T) adds F·P(r) + w_t·P(t), F the exact
  unpolarised Fresnel reflectance (``mi.fresnel``, as W) and t the view ray
  refracted once at the surface it sees.  **The refraction model** is the
  real-time one (the Cg Tutorial's refractive environment map): the probe is
  looked up along the refracted direction as if the ray left the object
  unchanged, its exit interface taken as index-matched (no second deviation,
  no second Fresnel loss), so that the radiance factors (η_i/η_t)² of entering
  and (η_t/η_i)² of leaving cancel, and T, which Mitsuba's ``dielectric`` (and
  W) applies at each crossing, counts twice: w_t = (1 − F)·T².  A view ray that
  leaves the glass there (seen from inside, n·ω_i < 0) crosses one interface
  only: w_t = (1 − F)·T·(η_i/η_t)², as W; beyond the critical angle F = 1 and
  nothing is transmitted.  Under a uniform sky L_a, with nothing else in view,
  Le is therefore L_a·(F + (1 − F)·T²) on a closed glass object (L_a for T = 1,
  where W loses its internal reflections beyond its depth and weight cut), and
  L_a·(F + (1 − F)·T·(η_i/η_t)²) through a sheet seen from inside, as W.

**Flat and Gouraud Le** (``shading``): the probe term is, like the Phong terms, a function of the surface
point, its normal and the viewer (the camera), so the shading frequencies apply to it as to them.  Flat
evaluates it once per triangle (at the centroid, about the face normal, for the eye's ray to the centroid:
one colour per face, a faceted mirror) and Gouraud at the vertices (the vertex normals, the eye's rays to
the vertices), its colours interpolated with the perspective-correct barycentrics, as the local renderer's
Gouraud interpolates its colours.  The rest of the frame is the flat (Gouraud) shadowed local frame's
sample itself, bit for bit where no mirror or glass is seen.  The probes are the same in every variant:
a probe is a texture rendered in its own pass, its texels shaded per texel from its centre (flat and
Gouraud colours are computed for the camera as viewer and do not transfer to another viewpoint).

The cube maps do not depend on the samples: a :class:`ProbeRenderer` renders
them once (per unit system) and every frame, pass and share looks into them.
JIT variants only (Dr.Jit's loop over a pixel's samples, as the local frames).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from ..geometry import frozen_array
from ..local.cameras import camera_directions
from ..local.options import LocalRenderError, check_shading, check_units
from ..local.raycast import NO_FACE, Raycaster
from ..local.render import LocalRenderer
from ..local.shading import interpolate
from ..mitsuba.samples import PassSamples
from ..scene import Scene
from ..whitted.trace import KIND_LOCAL, camera_frame, material_kinds, specular_vertex
from . import cubemap

__all__ = ["PROBE_SIZE", "Probe", "ProbeRenderer", "ProbeView", "probe_objects", "render_probe"]

#: Texels per cube-map face edge: 6 × 256² per probe, as a real-time engine's reflection probe.
PROBE_SIZE = 256


@dataclass(frozen=True)
class Probe:
    """One object's reflection probe: ``texels`` (6, size, size, 3) float32, its cube map face by face
    (:data:`~compare.probes.cubemap.FACES`), row j, column i, rendered from ``centre`` (world, float64, the
    centre of the bounding box of ``scene.objects[object_index]``); ``hidden`` whether the object was hidden from
    it (False only for an area light's emitter, whose light the local model needs: it is then seen from
    inside)."""

    object_index: int
    centre: np.ndarray
    texels: np.ndarray
    hidden: bool


def probe_objects(scene: Scene) -> list[int]:
    """The objects that get a probe: the mirrors and dielectrics, by index in ``scene.objects``."""
    return [i for i, o in enumerate(scene.objects) if scene.material_of(o).is_delta]


@dataclass(frozen=True)
class ProbeView:
    """What a probe is rendered from and with: its object, centre, and the local renderer of the scene without it.

    Attributes
    ----------
    object_index : int
    centre : ndarray, (3,) float64
        The centre of the object's world bounding box.
    renderer : LocalRenderer or None
        The local renderer of the scene with the object hidden (None: nothing is left but the sky).
    hidden : bool
        False for an area light's emitter, kept (its light is the local model's).
    """

    object_index: int
    centre: np.ndarray
    renderer: LocalRenderer | None
    hidden: bool

    @classmethod
    def of(cls, scene: Scene, index: int, mi: ModuleType | None = None) -> ProbeView:
        """The view of ``scene.objects[index]``'s probe (its renderer prepared: BVH, vertex stage, materials)."""
        obj = scene.objects[index]
        world = obj.world_mesh().positions
        centre = 0.5 * (world.min(axis=0) + world.max(axis=0))
        emitter = any(getattr(light, "object", None) == obj.name for light in scene.lights)
        rest = scene if emitter else dataclasses.replace(
            scene, objects=tuple(o for i, o in enumerate(scene.objects) if i != index))
        renderer = LocalRenderer(rest, spp=1, mi=mi) if rest.objects else None
        if renderer is not None and not renderer.variant.startswith(("llvm_", "cuda_")):
            raise LocalRenderError(f"reflection probes are rendered in a JIT variant only (this is "
                                   f"{renderer.variant!r})")
        return cls(index, centre, renderer, not emitter)


def render_probe(scene: Scene, index: int | ProbeView, *, size: int = PROBE_SIZE, units: str = "physical",
                 mi: ModuleType | None = None) -> Probe:
    """The probe of ``scene.objects[index]`` (or of a prepared :class:`ProbeView`): its cube map rendered by the
    local renderer (module notes).

    Raises
    ------
    LocalRenderError
        A size below 1, or a scalar variant.
    """
    import drjit as dr

    if int(size) < 1:
        raise LocalRenderError(f"a probe's face needs at least 1 texel, got size {size}")
    units, n = check_units(units), int(size)
    view = index if isinstance(index, ProbeView) else ProbeView.of(scene, index, mi)
    loc = view.renderer
    if loc is None:  # nothing but the sky around it
        from ..local.lights import ambient_radiance

        sky = np.asarray(ambient_radiance(scene), dtype=np.float32)
        return Probe(view.object_index, view.centre, frozen_array(np.broadcast_to(sky, (6, n, n, 3)).copy()), True)
    with loc._running():
        mi = loc.mi
        d = cubemap.texel_directions(mi, n)
        ray = mi.Ray3f(mi.Ray3f(mi.Point3f(*(float(x) for x in view.centre)), d), mi.Float(dr.inf))
        pi = loc.raycaster.mi_scene.ray_intersect_preliminary(ray, coherent=True)
        face = dr.select(pi.is_valid(), pi.prim_index, NO_FACE)
        u, v = pi.prim_uv[0], pi.prim_uv[1]
        frag = loc.geometry.fragments(face, lam=[1.0 - u - v, u, v])
        toward = -camera_directions(loc.xp, loc.camera, d)  # toward the probe's centre, camera space
        t = loc._sample_terms(frag, "phong", units, True, lambda light, f, dl, sl: loc._light_visible(
            light, f, f["valid"]), geometry=False, view=toward)
        total = dr.ravel(t["ambient"] + t["diffuse"] + t["specular"] + t["emission"])  # Lv's order
        dr.eval(total)
        texels = np.asarray(total.numpy(), dtype=np.float32).reshape(6, n, n, 3)
    return Probe(view.object_index, view.centre, frozen_array(texels), view.hidden)


class ProbeRenderer:
    """Le of one scene: the local renderer's frames with its mirrors and glass looked up in probes (JIT variants).

    Parameters
    ----------
    scene : Scene
    spp, samples, mi
        The samples and variant of its local renderer (:class:`~compare.local.render.LocalRenderer`: its
        stratified grid of ``spp``, or a reference pass's samples; a JIT variant).
    size : int
        Texels per cube-map face edge (:data:`PROBE_SIZE`).
    """

    def __init__(self, scene: Scene, *, spp: int | None = None, samples: PassSamples | None = None,
                 size: int = PROBE_SIZE, mi: ModuleType | None = None) -> None:
        if int(size) < 1:
            raise LocalRenderError(f"a probe's face needs at least 1 texel, got size {size}")
        self.local = LocalRenderer(scene, spp=spp, mi=mi, samples=samples)
        if not self.local.variant.startswith(("llvm_", "cuda_")):
            raise LocalRenderError(f"reflection probes run in a JIT variant only (this is {self.local.variant!r})")
        self.scene, self.size = scene, int(size)
        self._kind, self._reflectance, self._transmittance, self._ior = material_kinds(
            scene, list(self.local.materials.names))
        self._two_sided = self.local.xp.bools(self.local.materials.two_sided) if scene.objects else None
        self.objects = probe_objects(scene)
        self._views: list[ProbeView] | None = None
        self._probes: dict[str, list[Probe]] = {}
        self._texels: dict[str, Any] = {}
        self._stage: dict[tuple[str, str], Any] = {}  # the probe term per face (flat) or vertex (Gouraud)

    def probes(self, units: str = "physical") -> list[Probe]:
        """Every probe of the scene in ``units``, rendered on first use (their views, the local renderers of the
        scene without each object, are prepared once)."""
        units = check_units(units)
        if self._views is None:
            self._views = [ProbeView.of(self.scene, i, self.local.mi) for i in self.objects]
        if units not in self._probes:
            self._probes[units] = [render_probe(self.scene, view, size=self.size, units=units)
                                   for view in self._views]
        return self._probes[units]

    def reset(self) -> None:
        """Forget the rendered probes and the local renderer's shared frame state (the probes' views, their
        scenes' BVHs, are kept): the next frame renders everything anew, as a benchmark of whole frames needs."""
        self._probes.clear()
        self._texels.clear()
        self._stage.clear()
        self.local.reset()

    def use_samples(self, samples: PassSamples) -> None:
        """Take another reference pass's (or share's) samples for the next frames (the probes are kept)."""
        self.local.use_samples(samples)

    def render(self, *, units: str = "physical", shading: str = "phong") -> np.ndarray:
        """One frame of Le: (H, W, 3) float32, the box filter's mean over each pixel's samples (module notes);
        ``shading`` ``"phong"``, ``"flat"`` or ``"gouraud"`` (flat and Gouraud Le, module notes)."""
        units, shading = check_units(units), check_shading(shading)
        loc = self.local
        cam = loc.camera
        if not self.scene.objects:
            return np.broadcast_to(np.asarray(loc.ambient, dtype=np.float32), (cam.height, cam.width, 3)).copy()
        probes = self.probes(units)
        with loc._running():
            return self._frame(units, probes, shading)

    def _texel_array(self, units: str, probes: list[Probe]) -> Any:
        if units not in self._texels:
            flat = np.concatenate([p.texels.reshape(-1, 3) for p in probes]) if probes else np.zeros((1, 3))
            self._texels[units] = self.local.xp.colours(flat)
        return self._texels[units]

    def _optics(self, units: str, probes: list[Probe]) -> dict[str, Any]:
        """The probe term's inputs as arrays of the local renderer's variant: material kinds, R, T, η, the
        texels, each object's probe slot and the camera frame."""
        xp = self.local.xp
        slot = np.zeros(max(len(self.scene.objects), 1), dtype=np.uint32)  # object → its probe
        slot[self.objects] = np.arange(len(self.objects), dtype=np.uint32)
        to_world, _, eye = camera_frame(self.local)
        return {"kind": xp.uints(self._kind), "texels": self._texel_array(units, probes), "probe_of": xp.uints(slot),
                "optics": (xp.colours(self._reflectance), xp.colours(self._transmittance), xp.floats(self._ior)),
                "to_world": to_world, "eye": eye}

    def _stage_probe(self, shading: str, units: str, o: dict[str, Any]) -> Any:
        """The probe term of every face (flat: at its centroid, about its face normal) or vertex (Gouraud: its
        normal), for the eye's ray to that point, computed once per option set (module notes)."""
        import drjit as dr

        key = (shading, units)
        if key not in self._stage:
            loc = self.local
            xp, g, vb = loc.xp, loc.geometry, loc.vertices
            if shading == "flat":
                count = vb.face_count
                frag = {"p": g.centroids, "n": g.face_normals, "material": g.face_material,
                        "face": dr.arange(loc.mi.UInt32, count)}
                obj = g.face_object
            else:  # a face of each vertex, for its face normal (the vertices of a mesh are its faces' corners)
                count = vb.vertex_count
                face_of = np.zeros(count, dtype=np.uint32)
                face_of[vb.faces.ravel()] = np.repeat(np.arange(vb.face_count, dtype=np.uint32), 3)
                frag = {"p": g.positions, "n": g.normals, "material": g.vertex_material, "face": xp.uints(face_of)}
                obj = xp.uints(vb.vertex_object)
            valid = xp.trues(count)
            k = xp.gather(o["kind"], frag["material"], valid)
            colours = self._probe_light(frag, k, dr.normalize(o["to_world"](frag["p"])), valid, obj, o)
            dr.eval(colours)
            self._stage[key] = colours
        return self._stage[key]

    def _frame(self, units: str, probes: list[Probe], shading: str = "phong") -> np.ndarray:
        """One frame as one Dr.Jit kernel: a lane per pixel looping over its samples, as Lv's frame."""
        import drjit as dr

        loc = self.local
        mi, xp, cam, spp = loc.mi, loc.xp, loc.camera, loc.spp
        n_pix = cam.width * cam.height
        o = self._optics(units, probes)
        stage = None if shading == "phong" else self._stage_probe(shading, units, o)
        names = ("ambient", "diffuse", "specular", "emission", "probe")
        if loc._seen is None:
            loc._cast_primary_rays()  # the faces the samples see, as Lv's first frame finds them
        loc._shader(units)  # its arrays exist before the frame's kernel records (as in Lv's frame)
        if shading != "phong":
            loc._colours_at(shading, units, True)  # the flat (Gouraud) colours, as Lv's flat (Gouraud) frame
        pixel = dr.arange(mi.UInt32, n_pix)
        raycaster = loc.raycaster
        assert isinstance(raycaster, Raycaster)  # a JIT variant's (checked in __init__)

        def sample(j: Any) -> list[Any]:
            index = pixel * spp + j
            ray, d_cam = raycaster.rays(loc.samples, index)
            frag = loc.geometry.fragments(dr.gather(mi.UInt32, loc._seen, index), d_cam)
            valid = frag["valid"]
            k = xp.gather(o["kind"], frag["material"], valid)
            lit = valid & (k == KIND_LOCAL)
            terms = loc._sample_terms(frag, shading, units, True,
                                      lambda light, f, dl, sl: loc._light_visible(light, f, lit), geometry=False)
            if shading == "phong":
                obj = xp.gather(loc.geometry.face_object, frag["face"], valid)
                terms["probe"] = self._probe_light(frag, k, mi.Vector3f(ray.d), valid, obj, o)
            elif shading == "flat":
                terms["probe"] = xp.gather(stage, frag["face"], valid)
            else:
                terms["probe"] = interpolate([xp.gather(stage, c, valid) for c in frag["corners"]], frag["lam"])
            return [terms[name] for name in names]

        def body(j: Any, *acc: Any) -> tuple[Any, ...]:
            return (j + 1, *[a + x for a, x in zip(acc, sample(j), strict=True)])

        acc0 = [dr.zeros(mi.Color3f, n_pix) for _ in names]
        _, *acc = dr.while_loop((dr.zeros(mi.UInt32, n_pix), *acc0), lambda j, *acc: j < spp, body,
                                label="lightgap-probe-frame")
        out = {name: a * (1.0 / spp) for name, a in zip(names, acc, strict=True)}  # the box filter, as Lv's
        total = dr.ravel(out["ambient"] + out["diffuse"] + out["specular"] + out["emission"] + out["probe"])
        dr.eval(total)
        return frozen_array(np.asarray(total.numpy(), dtype=np.float32).reshape(cam.height, cam.width, 3))

    def _probe_light(self, frag: dict[str, Any], k: Any, direction: Any, valid: Any, obj: Any,
                     o: dict[str, Any]) -> Any:
        """What the probes add at the mirror and glass points (0 elsewhere): R·P(r), F·P(r) + w_t·P(t); ``obj``
        the object of each point, ``o`` :meth:`_optics`."""
        import drjit as dr

        loc = self.local
        mi, xp = loc.mi, loc.xp
        refl, trans, ior = o["optics"]
        texels = o["texels"]
        v = specular_vertex(loc, frag, k, direction, valid, refl, trans, ior, self._two_sided, o["to_world"],
                            o["eye"])
        mirror, glass = v["mirror"], v["glass"]
        delta = mirror | glass
        probe = xp.gather(o["probe_of"], obj, delta)
        t = v["transmittance"]
        w_t = dr.select(v["cos_i"] > 0, (1.0 - v["f"]) * (t * t), ((1.0 - v["f"]) * dr.square(v["eta_ti"])) * t)
        through = glass & (dr.max(w_t) > 0)
        w_r = v["w_reflected"]
        reflected = cubemap.lookup(mi, texels, probe, v["reflected"], self.size, delta)
        refracted = cubemap.lookup(mi, texels, probe, v["refracted"], self.size, through)
        return dr.select(delta, w_r * reflected + dr.select(through, w_t * refracted, 0.0), 0.0)
