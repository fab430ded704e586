"""The local renderer: visibility, interpolation, shading and the pixel filter, put together.

One frame runs the stages of the lecture's pipeline:

1. vertex stage (:mod:`~compare.local.vertices`): object → world → camera
   space, normals by the normal matrix;
2. coverage and depth test (:mod:`~compare.local.raycast`): the triangle
   each sub-pixel sample sees, found by Mitsuba with the reference's own
   triangles and rays;
3. interpolation (:mod:`~compare.local.interpolation`): perspective-correct
   barycentrics of each sample from the camera-space triangle, then every
   varying interpolated with them;
4. shading (:mod:`~compare.local.shading`) per triangle, vertex or sample;
5. the pixel filter (:mod:`~compare.local.pixels`): a box, the mean of the
   pixel's samples, as Mitsuba's ``box`` reconstruction filter; a frame's
   images are a :class:`~compare.local.image.LocalImage`.

The stages that do not depend on the shading options (visibility, the
geometric buffers, the shadow rays) run once per :class:`LocalRenderer` and
are shared by all its frames.

Stages 3–5 are written once, against an array namespace ``xp``
(:mod:`~compare.local.arrays`): Dr.Jit arrays traced into one kernel per
frame in a JIT variant, NumPy arrays in a scalar one, where stage 2 casts
Mitsuba's rays one by one (:class:`~compare.local.raycast.ScalarRaycaster`).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator, Sequence
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from ..geometry import frozen_array
from ..mitsuba.samples import PassSamples
from ..scene import Scene
from . import arrays
from .cameras import Samples, samples_per_pixel
from .image import LocalImage, sky_image
from .interpolation import GeometryArrays
from .lights import LocalLight, ambient_radiance, local_lights
from .options import SHADINGS, LocalRenderError, check_shading, check_spp, check_units
from .pixels import UNROLLED_MAJORITY, box_filter, majority, majority_unrolled
from .raycast import NO_FACE, Raycaster, ScalarRaycaster
from .shading import MaterialTable, Shaded, Shader, interpolate
from .vertices import VertexBuffer

__all__ = ["BACKENDS", "LocalImage", "LocalRenderer", "mitsuba_variant", "render_local", "render_local_set"]


#: Prefixes of the Mitsuba variants the local renderer runs on → the arrays it computes with there.
BACKENDS = {"llvm_": "Dr.Jit, one kernel per frame", "cuda_": "Dr.Jit, one kernel per frame",
            "scalar_": "NumPy; Mitsuba casts the rays one by one"}


def mitsuba_variant(mi: ModuleType | None = None) -> ModuleType:
    """The ``mitsuba`` module with a variant set that the local renderer runs on.

    With ``mi`` None, Mitsuba's current variant is used, or chosen by
    :func:`compare.mitsuba.variants.activate` if none is set yet. JIT variants
    (``llvm_*``, ``cuda_*``) run on Dr.Jit arrays, scalar ones on NumPy
    arrays (:mod:`compare.local.arrays`).

    Raises
    ------
    LocalRenderError
        The variant belongs to none of :data:`BACKENDS`.
    """
    if mi is None:
        import mitsuba

        if mitsuba.variant() is None:
            from ..mitsuba import variants

            variants.activate("auto")
        mi = mitsuba
    variant = mi.variant()
    if variant is None or not variant.startswith(tuple(BACKENDS)):
        raise LocalRenderError(
            f"the local renderer runs on Mitsuba variants {', '.join(p + '*' for p in BACKENDS)}; "
            f"the current one is {variant!r}")
    return mi


class LocalRenderer:
    """Local illumination of one scene: the frames of several shading options share their visibility.

    Parameters
    ----------
    scene : Scene
    spp : int, optional
        Sub-pixel samples per pixel, a perfect square; defaults to
        ``scene.render.local_spp``.
    mi : module, optional
        ``mitsuba`` with a variant set (see :func:`mitsuba_variant`).
    vertices : VertexBuffer, optional
        The vertex stage's output; by default
        ``VertexBuffer.from_scene(scene)``.

    Notes
    -----
    The renderer belongs to the Mitsuba variant active when it was made
    (:attr:`variant`) and runs every later call inside
    ``mi.variant_context(variant)``, whatever variant is current then.

    ==============  ==========================================================
    variant         how a frame runs
    ==============  ==========================================================
    LLVM, CUDA      one Dr.Jit kernel per frame: each lane a pixel, looping
                    over its samples (primary rays, interpolation, shading,
                    shadow rays, the box filter)
    scalar          Mitsuba's scalar sensor and BVH cast the same rays one by
                    one from Python (the first frame's primary rays, then the
                    shadow rays a frame needs); everything else is the same
                    code on NumPy arrays, all samples at once
    ==============  ==========================================================
    """

    def __init__(self, scene: Scene, *, spp: int | None = None, mi: ModuleType | None = None,
                 vertices: VertexBuffer | None = None, samples: PassSamples | None = None) -> None:
        self.mi = mi = mitsuba_variant(mi)
        self.variant: str = mi.variant()
        self.scene = scene
        self.camera = scene.camera
        if samples is not None and not mi.variant().startswith(("llvm_", "cuda_")):
            raise LocalRenderError(f"a reference pass's own samples can be followed in a JIT variant only "
                                   f"(this is {mi.variant()!r}): Mitsuba's scalar render places them per image block")
        #: the samples a frame takes (its own stratified grid, or a reference pass's)
        self.samples: Samples = samples if samples is not None else check_spp(
            scene.render.local_spp if spp is None else spp)
        self.spp = samples_per_pixel(self.samples)
        self.vertices = vb = vertices if vertices is not None else VertexBuffer.from_scene(scene)
        self.materials = MaterialTable.from_scene(scene)
        self.lights: tuple[LocalLight, ...] = local_lights(scene)
        self.ambient = ambient_radiance(scene)
        if not scene.objects:  # every sample sees the sky: nothing to cast or shade (see _sky_only)
            return
        with mi.variant_context(self.variant):
            #: the array operations of this variant (:mod:`compare.local.arrays`)
            self.xp = xp = arrays.for_variant(mi)
            self.raycaster = Raycaster(scene, mi) if xp.jit else ScalarRaycaster(scene, mi)
            self._ray_epsilon, self._shadow_epsilon = float(mi.math.RayEpsilon), float(mi.math.ShadowEpsilon)
            if not np.array_equal(self.raycaster.face_offsets, vb.face_offsets):
                raise LocalRenderError("the vertex buffer's faces do not match the scene's objects")
            #: the vertex stage's buffers and the materials as arrays of ``xp``; the interpolation stage
            self.geometry = GeometryArrays(xp, vb, self.materials.object_material)
            self._sky = xp.colour(self.ambient)  # the ambient light seen directly, where no surface is
        # shared between frames, filled by the first one that needs them
        self._seen: Any = None  # face each sample sees (JIT: a Dr.Jit UInt32; scalar: an ndarray)
        self._d_cam: np.ndarray | None = None  # scalar variants: camera-space ray direction of each sample
        self._frag: dict[str, Any] | None = None  # scalar variants: the interpolation stage's output
        self._buffers: dict[str, np.ndarray] | None = None
        # per light: JIT, a UInt32 per sample (1: visible); scalar, (visible, tested) bool arrays
        self._visibility: dict[int, object] = {}
        self._shaders: dict[str, Shader] = {}
        self._stage_colours: dict[tuple[str, str, bool], Shaded] = {}

    def use_samples(self, samples: PassSamples) -> None:
        """Take another reference pass's (or share's) samples for the next frames (JIT variants).

        What depends on the samples (the faces they see, their shadow tests,
        the buffers of the first frame) is dropped; the scene's BVH, the
        vertex stage, the materials, the shaders and the per-face and
        per-vertex colours are kept: a pass costs only its frames' kernels.
        """
        if not self.variant.startswith(("llvm_", "cuda_")):
            raise LocalRenderError(f"a reference pass's own samples can be followed in a JIT variant only "
                                   f"(this is {self.variant!r})")
        self.samples, self.spp = samples, samples_per_pixel(samples)
        self._seen, self._buffers = None, None
        self._visibility = {}

    @contextlib.contextmanager
    def _running(self) -> Iterator[None]:
        """This renderer's variant, and NumPy's warnings off (Dr.Jit's arithmetic gives none either)."""
        with self.mi.variant_context(self.variant), np.errstate(all="ignore"):
            yield

    # ------------------------------------------------------------------ stages

    def _shader(self, units: str) -> Shader:
        if units not in self._shaders:
            self._shaders[units] = Shader(self.xp, self.materials, self.lights, self.ambient, units)
        return self._shaders[units]

    def _shade_fragments(self, frag: dict[str, Any], shading: str, units: str, per_light: bool,
                         view: Any = None) -> dict[str, Any]:
        """The radiance terms of fragments for one shading frequency.

        Returns a dict with ``ambient``, ``emission``, ``rho_a``, ``sky`` (colours) and
        ``diffuse``, ``specular`` (lists of colours: one per light if
        ``per_light``, else one summed over the lights, empty without lights).  ``view``: unit directions
        toward the viewer, camera space (Phong shading only; default toward the eye, :meth:`Shader.shade`).
        """
        xp = self.xp
        valid = frag["valid"]
        if shading == "phong":  # the reflection model per fragment
            shaded = self._shader(units).shade(frag["p"], frag["n"], frag["material"], valid, per_light=per_light,
                                               view=view)

            def at(x):
                return x
        elif shading == "gouraud":  # colours per vertex, interpolated with the perspective-correct barycentrics
            shaded = self._colours_at("gouraud", units, per_light)
            corners, lam = frag["corners"], frag["lam"]

            def at(x):
                return interpolate([xp.gather(x, c, valid) for c in corners], lam)
        else:  # one colour per triangle
            shaded = self._colours_at("flat", units, per_light)

            def at(x):
                return xp.gather(x, frag["face"], valid)

        # each term taken at the fragment, textures modulating it there (docs/design.md §8)
        return self._shader(units).fragment_terms(shaded, at, frag, valid)

    def _colours_at(self, kind: str, units: str, per_light: bool) -> Shaded:
        """Flat (per face) or Gouraud (per vertex) colours, evaluated once per option set."""
        key = (kind, units, per_light)
        if key not in self._stage_colours:
            xp = self.xp
            shader = self._shader(units)
            if kind == "flat":
                g = self.geometry
                p, n, mat = g.centroids, g.face_normals, g.face_material
            else:
                g = self.geometry
                p, n, mat = g.positions, g.normals, g.vertex_material
            shaded = shader.shade(p, n, mat, xp.trues(xp.width(mat)), per_light=per_light)
            xp.eval(shaded)
            self._stage_colours[key] = shaded
        return self._stage_colours[key]

    def _light_visible(self, light: LocalLight, frag: dict[str, Any], active: Any) -> Any:
        """Shadow ray of the ``active`` samples toward ``light`` (world space): True where nothing blocks it."""
        xp = self.xp
        m = self.camera.world_from_camera
        left, up, fwd = (xp.vector(m[:3, c]) for c in range(3))
        eye = xp.point(m[:3, 3])
        p = frag["p"]
        p_w = eye + left * p[0] + up * p[1] + fwd * p[2]  # world space
        ng = xp.gather(self.geometry.face_normals, frag["face"], active)
        ng_w = left * ng[0] + up * ng[1] + fwd * ng[2]  # geometric normal, world space
        # Mitsuba's Interaction::offset_p: leave the surface along the geometric normal
        mag = (1.0 + xp.maximum(xp.maximum(xp.abs(p_w[0]), xp.abs(p_w[1])), xp.abs(p_w[2]))) * self._ray_epsilon
        if light.kind == "directional":
            d = -xp.vector(light.world_direction)
            o = p_w + ng_w * xp.mulsign(mag, xp.dot(ng_w, d))
            return active & ~self.raycaster.occluded(o, d, math.inf, active)
        target = xp.point(light.world_position)
        o = p_w + ng_w * xp.mulsign(mag, xp.dot(ng_w, target - p_w))
        to = target - o
        dist = xp.norm(to)
        d = to / dist
        maxt = dist * (1.0 - self._shadow_epsilon)
        if light.kind != "area":
            return active & ~self.raycaster.occluded(o, d, maxt, active)
        # area light as a point at its centre: reaching the emitter itself counts as reaching the light
        hit = self.raycaster.first_face(o, d, maxt, active)
        lo, hi = (int(x) for x in self.raycaster.face_offsets[light.object_index:light.object_index + 2])
        return active & ((hit == NO_FACE) | ((hit >= lo) & (hit < hi)))

    def _sample_terms(self, frag: dict[str, Any], shading: str, units: str, shadows: bool,
                      visible: Callable[..., Any], geometry: bool, view: Any = None) -> dict[str, Any]:
        """Everything samples contribute to their pixels, before the box filter.

        ``visible(light, frag, diffuse, specular)`` gives the shadow test of
        ``light`` at the samples (with ``shadows``); ``geometry`` adds the
        buffers (alpha, depth, normal); ``view`` as for :meth:`_shade_fragments` (a reflection probe's
        texels are seen from the probe's centre, :mod:`compare.probes`).
        """
        xp = self.xp
        valid = frag["valid"]
        terms = self._shade_fragments(frag, shading, units, per_light=shadows, view=view)
        diffuse = specular = xp.zero_colour()
        if shadows:
            for light, dl, sl in zip(self.lights, terms["diffuse"], terms["specular"], strict=True):
                vis = visible(light, frag, dl, sl)
                diffuse = diffuse + xp.select(vis, dl, 0.0)
                specular = specular + xp.select(vis, sl, 0.0)
        elif self.lights:
            diffuse, specular = terms["diffuse"][0], terms["specular"][0]

        def keep(x):
            return xp.select(valid, x, 0.0)

        out = {"ambient": keep(terms["ambient"]), "diffuse": keep(diffuse), "specular": keep(specular),
               "emission": xp.select(valid, terms["emission"], self._sky), "rho_a": keep(terms["rho_a"]),
               "sky": keep(terms["sky"])}
        if geometry:
            out["alpha"] = xp.select(valid, 1.0, 0.0)
            out["depth"] = keep(xp.norm(frag["p"]))
            out["normal"] = xp.select(valid, frag["n"], 0.0)
        return out

    # ------------------------------------------------------------------ frames

    def render(self, *, shading: str = "phong", units: str = "physical", shadows: bool = False) -> LocalImage:
        """Render one frame.

        Parameters
        ----------
        shading : str
            ``"flat"``, ``"gouraud"`` or ``"phong"`` (:data:`~compare.local.options.SHADINGS`).
        units : str
            ``"physical"`` or ``"classic"`` (:data:`~compare.local.options.UNITS`).
        shadows : bool
            Multiply each point, spot, directional and area-as-point light
            by a hard shadow ray from the sample's surface point; the ambient
            term stays unshadowed. Not local illumination: it only splits
            the gap (docs/design.md §4).

        Returns
        -------
        LocalImage

        Notes
        -----
        The first frame casts the primary rays, one per sample, and keeps
        the face each sample sees (and, with ``shadows``, each light's
        shadow test) for later frames. In a JIT variant the frame itself is
        one kernel: each lane is a pixel and loops over its ``spp`` samples,
        accumulating the box filter in registers. In a scalar variant it
        runs on all samples at once with NumPy, and casts a shadow ray only
        where the light would contribute and no earlier frame tested it.
        """
        shading = check_shading(shading)
        units = check_units(units)
        shadows = bool(shadows)
        if not self.scene.objects:
            return sky_image(self.camera, self.ambient, shading=shading, units=units, shadows=shadows, spp=self.spp)
        first = self._buffers is None
        names = (["ambient", "diffuse", "specular", "emission", "rho_a", "sky"]
                 + (["alpha", "depth", "normal"] if first else []))
        with self._running():
            if self._seen is None:
                self._cast_primary_rays()
            self._shader(units)  # its arrays and the colours below exist before the frame's kernel records
            if shading != "phong":
                self._colours_at(shading, units, shadows)
            frame = self._frame_jit if self.xp.jit else self._frame_numpy
            images = frame(shading, units, shadows, names)  # every term, and their sum "total"
            if self._buffers is None:  # the first frame
                self._buffers = {"object_id": frozen_array(self._pixel_ids()),
                                 **{k: images[k] for k in ("depth", "normal", "alpha")}}
        return LocalImage(**{k: images[k] for k in ("total", "ambient", "diffuse", "specular", "emission", "rho_a",
                                                     "sky")},
                          **self._buffers, shading=shading, units=units, shadows=shadows, spp=self.spp)

    def _frame_jit(self, shading: str, units: str, shadows: bool, names: list[str]) -> dict[str, np.ndarray]:
        """One frame as one Dr.Jit kernel: a lane per pixel, looping over its samples."""
        import drjit as dr

        mi, cam, spp = self.mi, self.camera, self.spp
        n_pix = cam.width * cam.height
        new_vis = {}
        if shadows:
            for light in self.lights:
                if light.index not in self._visibility:
                    new_vis[light.index] = dr.zeros(mi.UInt32, n_pix * spp)
        colour_names = {"ambient", "diffuse", "specular", "emission", "rho_a", "sky"}
        acc0 = [dr.zeros(mi.Color3f if n in colour_names else mi.Vector3f if n == "normal" else mi.Float, n_pix)
                for n in names]
        pixel = dr.arange(mi.UInt32, n_pix)

        def sample(j):
            """Everything sample j of every pixel contributes."""
            index = pixel * spp + j
            _, d_cam = self.raycaster.rays(self.samples, index)
            frag = self.geometry.fragments(dr.gather(mi.UInt32, self._seen, index), d_cam)

            def visible(light, frag, dl, sl):
                if light.index in new_vis:
                    vis = self._light_visible(light, frag, frag["valid"])
                    dr.scatter(new_vis[light.index], dr.select(vis, mi.UInt32(1), mi.UInt32(0)), index)
                    return vis
                return dr.gather(mi.UInt32, self._visibility[light.index], index) != 0

            out = self._sample_terms(frag, shading, units, shadows, visible, geometry="alpha" in names)
            return [out[n] for n in names]

        def body(j, *acc):
            return (j + 1, *[a + x for a, x in zip(acc, sample(j), strict=True)])

        _, *acc = dr.while_loop((dr.zeros(mi.UInt32, n_pix), *acc0), lambda j, *acc: j < spp, body,
                                label="lightgap-local-frame")
        # the box filter: the mean over the pixel's samples
        out = {n: a * (1.0 / spp) for n, a in zip(names, acc, strict=True)}
        out["total"] = out["ambient"] + out["diffuse"] + out["specular"] + out["emission"]
        # colours and normals interleaved (H, W, 3) by Dr.Jit itself: the images are views of its memory
        out = {n: dr.ravel(a) if dr.size_v(a) == 3 else a for n, a in out.items()}
        dr.eval(*out.values(), *new_vis.values())  # one kernel: interpolation, shading, shadow rays, filter
        self._visibility.update(new_vis)
        h, w = cam.height, cam.width
        return {n: frozen_array(a.numpy().reshape((h, w) if n in ("alpha", "depth") else (h, w, 3)))
                for n, a in out.items()}

    def _frame_numpy(self, shading: str, units: str, shadows: bool, names: list[str]) -> dict[str, np.ndarray]:
        """One frame on NumPy arrays, all samples at once (scalar variants)."""
        cam, spp = self.camera, self.spp
        n = cam.width * cam.height * spp
        if self._frag is None:
            self._frag = self.geometry.fragments(self._seen, self._d_cam)

        def visible(light, frag, dl, sl):
            if light.index not in self._visibility:
                self._visibility[light.index] = (np.zeros(n, dtype=bool), np.zeros(n, dtype=bool))
            vis, tested = self._visibility[light.index]
            # a shadow ray only where the light contributes (elsewhere its test changes nothing)
            needed = frag["valid"] & ~tested & (np.any(dl != 0, axis=0) | np.any(sl != 0, axis=0))
            if needed.any():
                vis[needed] = self._light_visible(light, frag, needed)[needed]
                tested |= needed
            return vis

        out = self._sample_terms(self._frag, shading, units, shadows, visible, geometry="alpha" in names)
        images = {name: box_filter(out[name], (cam.height, cam.width), spp) for name in names}
        images["total"] = frozen_array(images["ambient"] + images["diffuse"] + images["specular"] + images["emission"])
        return images

    def _pixel_ids(self) -> np.ndarray:
        """Object id of every pixel (H, W) int32, from the faces its samples see."""
        spp = self.spp
        if self.xp.jit:
            import drjit as dr

            mi = self.mi
            seen = self._seen != NO_FACE
            ids = dr.select(seen, dr.gather(mi.UInt32, self.geometry.face_object, self._seen, seen) + 1, 0)
            if spp <= UNROLLED_MAJORITY:
                out = majority_unrolled(mi, ids, spp).numpy()
            else:
                out = majority(ids.numpy().reshape(-1, spp))
        else:
            seen = self._seen != NO_FACE
            ids = np.where(seen, self.vertices.face_object[np.where(seen, self._seen, 0)] + 1, 0)
            out = majority(ids.reshape(-1, spp))
        return out.astype(np.int32).reshape(self.camera.height, self.camera.width)

    def _cast_primary_rays(self) -> None:
        """Coverage and depth test: the face every sub-pixel sample sees (JIT: one kernel, all samples)."""
        if self.xp.jit:
            import drjit as dr

            raycaster = self.raycaster
            assert isinstance(raycaster, Raycaster)  # the JIT variants' raycaster
            ray, _ = raycaster.rays(self.samples)
            face = raycaster.first_face_of(ray)
            dr.eval(face)
            self._seen = face
        else:
            scalar = self.raycaster
            assert isinstance(scalar, ScalarRaycaster)  # the scalar variants' raycaster
            self._seen, self._d_cam = scalar.primary(self.spp)

    def reset(self) -> None:
        """Forget what frames share (visibility, shadow tests, per-vertex and per-face colours).

        The next frame then recomputes everything, as a renderer made anew
        would (without rebuilding the vertex stage and Mitsuba's BVH): what
        a benchmark of whole frames needs.
        """
        self._seen = None
        self._d_cam = None
        self._frag = None
        self._buffers = None
        self._visibility.clear()
        self._stage_colours.clear()

    # ------------------------------------------------------------------ inspection

    def faces_seen(self) -> np.ndarray:
        """Global face index each sub-pixel sample sees, shape (H, W, spp) int64, −1 for the background.

        Faces index :attr:`vertices` (``vertices.face_object`` gives the
        object). Casts the primary rays if no frame has been rendered yet.
        """
        cam, spp = self.camera, self.spp
        with self._running():
            if self._seen is None:
                self._cast_primary_rays()
            f = np.asarray(self._seen.numpy() if self.xp.jit else self._seen).astype(np.int64)
        f[f == NO_FACE] = -1
        return f.reshape(cam.height, cam.width, spp)

    def shade_fragments(self, faces: npt.ArrayLike, barycentrics: npt.ArrayLike, *, shading: str = "phong",
                        units: str = "physical") -> dict[str, np.ndarray]:
        """The radiance terms of arbitrary fragments, through the same stages as a frame (no shadows).

        Parameters
        ----------
        faces : array_like, (N,) int
            Global face indices (into :attr:`vertices`).
        barycentrics : array_like, (N, 3)
            Barycentric coordinates (λ₀, λ₁, λ₂) of each fragment in its face.
        shading, units : str
            As for :meth:`render`.

        Returns
        -------
        dict
            ``ambient``, ``diffuse``, ``specular``, ``emission``, ``rho_a``, ``sky``:
            (N, 3) float32 arrays (radiance terms summed over the lights).
        """
        xp = self.xp
        shading, units = check_shading(shading), check_units(units)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1)
        lam_np = np.asarray(barycentrics, dtype=np.float32).reshape(-1, 3)
        if lam_np.shape[0] != faces.shape[0]:
            raise LocalRenderError(f"{faces.shape[0]} faces but {lam_np.shape[0]} barycentric triples")
        if faces.size and (faces.min() < 0 or faces.max() >= self.vertices.face_count):
            raise LocalRenderError(f"face indices must lie in [0, {self.vertices.face_count - 1}]")
        with self._running():
            frag = self.geometry.fragments(xp.uints(faces), lam=[xp.floats(lam_np[:, k]) for k in range(3)])
            self._shader(units)
            if shading != "phong":
                self._colours_at(shading, units, False)
            terms = self._shade_fragments(frag, shading, units, per_light=False)
            zero = xp.zero_colour()
            out = {"ambient": terms["ambient"], "diffuse": terms["diffuse"][0] if terms["diffuse"] else zero,
                   "specular": terms["specular"][0] if terms["specular"] else zero, "emission": terms["emission"],
                   "rho_a": terms["rho_a"], "sky": terms["sky"]}
            xp.eval(out)
            return {k: xp.to_numpy(v, faces.shape[0]).astype(np.float32, copy=False) for k, v in out.items()}


def render_local(scene: Scene, *, shading: str = "phong", units: str = "physical", shadows: bool = False,
                 spp: int | None = None, mi: ModuleType | None = None) -> LocalImage:
    """Render ``scene`` with local illumination (one frame; see :class:`LocalRenderer`).

    Parameters
    ----------
    scene : Scene
    shading : {"flat", "gouraud", "phong"}
    units : {"physical", "classic"}
    shadows : bool
        Hard shadow rays for point, spot, directional and area-as-point
        lights (ambient unshadowed); only to split the gap.
    spp : int, optional
        Sub-pixel samples per pixel (a perfect square); defaults to
        ``scene.render.local_spp``.
    mi : module, optional
        ``mitsuba`` with a variant set (JIT or scalar; see :func:`mitsuba_variant`).

    Returns
    -------
    LocalImage
    """
    return LocalRenderer(scene, spp=spp, mi=mi).render(shading=shading, units=units, shadows=shadows)


def render_local_set(scene: Scene, *, shadings: Sequence[str] = tuple(SHADINGS),
                     shadows: Sequence[bool] = (False, True), units: str = "physical", spp: int | None = None,
                     mi: ModuleType | None = None,
                     samples: PassSamples | None = None) -> dict[tuple[str, bool], LocalImage]:
    """Several frames of ``scene`` sharing one visibility pass (and one set of shadow rays).

    Parameters
    ----------
    shadings : sequence of str
        Shading frequencies to render.
    shadows : sequence of bool
        For each shading, a frame without (False) and/or with (True) shadow rays.
    units, spp, mi
        As for :func:`render_local`.
    samples : PassSamples, optional
        Take a reference pass's own samples (JIT variants) instead of the
        stratified grid of ``spp`` (docs/design.md §2).

    Returns
    -------
    dict
        ``{(shading, shadows): LocalImage}``, in the order asked for.
    """
    shadings = [check_shading(s) for s in shadings]
    if not shadings or not len(shadows):
        raise LocalRenderError("render_local_set needs at least one shading and one shadows value")
    renderer = LocalRenderer(scene, spp=spp, mi=mi, samples=samples)
    return {(s, bool(sh)): renderer.render(shading=s, units=units, shadows=bool(sh))
            for s in shadings for sh in shadows}
