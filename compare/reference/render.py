"""The global-illumination reference: Mitsuba path tracing of a validated Scene, with its own noise.

A :class:`ReferenceRenderer` loads the scene into Mitsuba once (through
:mod:`compare.mitsuba.bridge`) together with one ``path`` integrator per image kind,
and then renders *passes*: each pass is one ``mi.render`` per image with a seed
of its own, so that the spread of the passes gives a per-pixel standard error.

Images of one pass (all with the pass's seed)

=================  ====================================  =====================================
image              meaning                               Mitsuba integrator
=================  ====================================  =====================================
global G           all light transport (or ≤ max_depth)  ``path``, ``max_depth`` (-1 = ∞)
bounce G_k         light with at most k bounces          ``path``, ``max_depth = k + 1``
direct D           G_1: emission seen directly + one     (the k = 1 image)
                   bounce of light
sky direct D_sky   the direct light of the sky alone     ``path``, ``max_depth = 2``, on the
                   (the ambient lights), with its        scene with only its ambient lights
                   occlusion                             (D itself when the sky is all that
                                                         emits; none without a sky)
=================  ====================================  =====================================

All images are linear radiance, W·m⁻²·sr⁻¹ per RGB channel, float32 (H, W, 3).

Statistics (:mod:`~compare.reference.statistics`). The passes are independent
(different seeds, TEA-scrambled streams), so the mean over P passes has the
standard error std/√P per pixel (std over passes, ddof = 1). Within one pass every image uses the same seed: G_k and
G_{k+1} then share their first k bounces, so differences such as G − D or
G_{k+1} − G_k are less noisy than the images, and their standard error is
computed from the per-pass differences (:meth:`ReferenceResult.difference`).

Convergence. With ``target_error`` (and/or ``time_budget``) passes are rendered
until an error measure reaches the target: by default the relative standard
error of the image mean (:func:`image_mean_rse`), or :func:`pixel_rms_rse`, or
any callable on the partial :class:`ReferenceResult` (the hook for a later
metric's confidence interval). The history of every run is recorded.

Determinism and kernel reuse. The same seed gives bit-identical images (box
filter, docs/design.md §2). The seed, and the plugin's exponent and normalisation,
reach the kernel as opaque Dr.Jit values, so the kernels compiled during the
first pass serve every later pass, and a later scene of the same structure
once the earlier one is freed (Dr.Jit numbers the instances of a virtual call
by their registry ids).

Example
-------
>>> from compare.scene import load_scene
>>> from compare.reference import ReferenceRenderer
>>> renderer = ReferenceRenderer(load_scene("scenes/cornell.toml"))       # doctest: +SKIP
>>> result = renderer.render(spp=32, target_error=0.005, time_budget=60)  # doctest: +SKIP
>>> result.global_, result.global_stderr, result.bounce_increment(2)      # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import VariantError
from ..mitsuba import bridge, variants
from ..scene import Scene
from .aovs import AOVs, primary_aovs
from .options import RunSettings, check_max_depth, run_settings
from .results import ConvergenceStep, ReferenceResult
from .statistics import ERROR_MEASURES, RunningError, image_mean_rse, mean_and_stderr, pass_seed, pixel_rms_rse

# the names imported from here before the statistics, results and AOVs got modules of their own
__all__ = ["AOVs", "ConvergenceStep", "ERROR_MEASURES", "ReferenceRenderer", "ReferenceResult", "image_mean_rse",
           "mean_and_stderr", "pass_seed", "pixel_rms_rse", "render_reference"]


def _resolve_variant(variant_choice: variants.VariantChoice | str | None) -> variants.VariantChoice:
    """A VariantChoice whose variant can be entered with ``mi.variant_context``."""
    import mitsuba as mi

    if variant_choice is None:
        current = mi.variant()
        if current is not None:
            return variants.VariantChoice(current, "the Mitsuba variant already active",
                                          os.environ.get("DRJIT_LIBLLVM_PATH") if current.startswith("llvm") else None)
        return variants.activate("auto")
    if isinstance(variant_choice, str):
        previous = mi.variant()
        choice = variants.activate(variant_choice)
        if previous is not None and previous != choice.name:
            mi.set_variant(previous)  # leave the caller's current variant as it was
        return choice
    if isinstance(variant_choice, variants.VariantChoice):
        if variant_choice.name not in mi.variants():
            raise VariantError(f"unknown variant {variant_choice.name!r}; this Mitsuba has: {', '.join(mi.variants())}")
        return variants.prepare(variant_choice)
    raise TypeError("variant_choice must be None, a variant name or a compare.mitsuba.variants.VariantChoice, "
                    f"got {variant_choice!r} ({type(variant_choice).__name__})")


class ReferenceRenderer:
    """Mitsuba path tracing of one scene, loaded once and rendered in independent passes.

    Parameters
    ----------
    scene : Scene
        A validated scene (:func:`compare.scene.load_scene`).
    variant_choice : VariantChoice or str, optional
        The Mitsuba variant. ``None``: the variant already active, else
        ``compare.mitsuba.variants.activate("auto")``; a name (``"auto"``,
        ``"llvm_ad_rgb"``, ...) is chosen and probed by :mod:`compare.mitsuba.variants`.
        Every Mitsuba call of the renderer runs inside
        ``mi.variant_context(variant)``; the caller's variant is left alone.
    force_plugin : bool
        Send every material through the ``lightgap_phong`` plugin (purely
        diffuse ones otherwise use Mitsuba's ``diffuse``).

    Notes
    -----
    The scene is loaded once, here, with one ``path`` integrator per
    ``max_depth`` that the scene's defaults need (others are created on first
    use and kept); :meth:`render` only calls ``mi.render`` with a new seed, so
    Dr.Jit compiles the kernels during the first pass and reuses them for every
    later pass and call. The AOVs are computed once, here.
    """

    def __init__(self, scene: Scene, *, variant_choice: variants.VariantChoice | str | None = None,
                 force_plugin: bool = False) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a compare.scene.Scene (from load_scene or scene_from_dict), "
                            f"got {type(scene).__name__}")
        if not isinstance(force_plugin, bool):
            raise TypeError(f"force_plugin must be True or False, got {force_plugin!r}")
        self.scene = scene
        self.force_plugin = force_plugin
        width, height = scene.camera.width, scene.camera.height
        self.shape = (height, width)
        self.variant_choice = _resolve_variant(variant_choice)
        self.variant = self.variant_choice.name
        self.versions = MappingProxyType(variants.versions(self.variant_choice))
        import mitsuba as mi

        self._mi = mi
        self._jit = not self.variant.startswith("scalar")
        t0 = time.perf_counter()
        with mi.variant_context(self.variant):
            depth = check_max_depth(scene.render.max_depth)
            self._mscene = bridge.load(scene, mi, integrator={"type": "path", "max_depth": depth},
                                       spp=scene.render.spp, seed=scene.render.seed, force_plugin=force_plugin)
            sky, other = bridge.emits(scene)
            #: how D_sky is had: None (no sky), "direct" (the sky is all that emits), "render" (a scene of its own)
            self.sky_kind: str | None = None if not sky else "render" if other else "direct"
            # the sky alone, with the same sampler seed: its passes take the same film samples as the others
            self._sky_scene = bridge.load(scene, mi, spp=scene.render.spp, seed=scene.render.seed,
                                          force_plugin=force_plugin, emitters="sky") if self.sky_kind == "render" \
                else None
            # one path integrator per max_depth, created once and reused by every pass
            self._integrators = {depth: self._mscene.integrator()}
            for k in range(1, scene.render.bounces + 1):
                self._integrator(k + 1)
            t1 = time.perf_counter()
            self.aov = primary_aovs(mi, self._mscene, scene, self.shape, jit=self._jit)
        t2 = time.perf_counter()
        self.load_seconds = t1 - t0
        self.aov_seconds = t2 - t1

    def _integrator(self, max_depth: int) -> Any:
        """The ``path`` integrator of a given ``max_depth`` (created on first use, then cached)."""
        if max_depth not in self._integrators:
            self._integrators[max_depth] = self._mi.load_dict({"type": "path", "max_depth": int(max_depth)})
        return self._integrators[max_depth]

    @property
    def mitsuba_scene(self) -> Any:
        """The loaded ``mi.Scene`` (use it only inside ``mi.variant_context(self.variant)``)."""
        return self._mscene

    # ---- one image

    def _render_image(self, integrator: Any, seed: int, spp: int, scene: Any = None) -> np.ndarray:
        mi = self._mi
        if self._jit:
            import drjit as dr

            seed_value = dr.opaque(mi.UInt32, seed)  # opaque: a new seed does not recompile the kernel
        else:
            seed_value = seed
        img = mi.render(self._mscene if scene is None else scene, integrator=integrator, seed=seed_value, spp=spp)
        out = np.array(img, dtype=np.float32)
        if out.shape != self.shape + (3,):
            raise RuntimeError(f"Mitsuba returned an image of shape {out.shape}; expected {self.shape + (3,)}")
        return out

    # ---- passes

    def render(self, *, spp: int | None = None, passes: int | None = None, max_depth: int | None = None,
               bounces: int | None = None, seed: int | None = None, target_error: float | None = None,
               time_budget: float | None = None,
               min_passes: int = 2, max_passes: int = 256,
               error: str | Callable[[ReferenceResult], float] = "image-mean",
               progress: Callable[[ConvergenceStep], None] | None = None) -> ReferenceResult:
        """Render independent passes of the global, direct and per-bounce images.

        Two modes:

        * fixed: ``passes`` passes (default ``scene.render.passes``) of ``spp``
          samples per pixel each;
        * adaptive (``target_error`` and/or ``time_budget`` given): passes until
          the error measure is ≤ ``target_error``, or until the next pass would
          end past ``time_budget``, or ``max_passes``; never fewer than
          ``min_passes`` (≥ 2).

        Parameters
        ----------
        spp : int, optional
            Samples per pixel per pass, ≥ 1. Default ``scene.render.spp``.
        passes : int, optional
            Number of passes (fixed mode), ≥ 2.
        max_depth : int, optional
            Mitsuba ``max_depth`` of the global image: -1 = unbounded, ≥ 1
            (1 = emitters seen directly, 2 = direct illumination, k + 1 = at most
            k bounces). Default ``scene.render.max_depth``.
        bounces : int, optional
            K ≥ 1: render G_1..G_K (G_1 is the direct image). Default
            ``scene.render.bounces``.
        seed : int, optional
            Seed of the run, in [0, 2³²); pass p uses :func:`pass_seed`\\ (seed, p).
            Default ``scene.render.seed``.
        target_error : float, optional
            Stop once ``error`` ≤ this (dimensionless for the built-in measures).
        time_budget : float, optional
            Seconds of rendering (the scene load and AOVs not included).
        min_passes, max_passes : int
            Bounds on the passes in adaptive mode. Every pass is kept: memory is
            P·(K+1)·H·W·12 bytes (256 passes of 256² with K = 4: 1 GB), so
            prefer more samples per pass over very many passes.
        error : {"image-mean", "pixel-rms"} or callable
            The convergence measure recorded in the history and compared with
            ``target_error``: :func:`image_mean_rse` or :func:`pixel_rms_rse` of
            the global passes, or a callable that takes the partial
            :class:`ReferenceResult` (the passes so far) and returns a float
            (e.g. the CI width of a gap metric): the hook for other criteria.
        progress : callable, optional
            Called with each :class:`ConvergenceStep`.

        Returns
        -------
        ReferenceResult

        Raises
        ------
        TypeError, ValueError
            A bad argument; the message names it and what is valid.
        """
        run = run_settings(self.scene, self.shape, spp=spp, passes=passes, max_depth=max_depth, bounces=bounces,
                           seed=seed, target_error=target_error, time_budget=time_budget, min_passes=min_passes,
                           max_passes=max_passes, error=error, progress=progress)
        buf, reached, stop_reason, render_seconds = self._run(run)
        timings = {
            "load": self.load_seconds,
            "aov": self.aov_seconds,
            "global": buf.t_global,
            "bounces": buf.t_bounces,
            "sky": buf.t_sky,
            "first_pass": buf.first_pass,
            "render": render_seconds,
            "total": self.load_seconds + self.aov_seconds + render_seconds,
        }
        g, b, sky = buf.images()
        return self._result(run, buf, g, b, reached, stop_reason, timings, sky)

    def _run(self, run: RunSettings) -> tuple[_Passes, float, str, float]:
        """The pass loop: passes until ``run`` says stop; (passes, error reached, stop reason, seconds)."""
        buf = _Passes(run.first_capacity(), len(run.bounce_depths), self.shape, sky=self._sky_scene is not None)
        running = RunningError(run.error_name if run.error_fn is None else None, self.shape)
        reached = math.nan
        mi = self._mi
        start = time.perf_counter()
        with mi.variant_context(self.variant):
            global_integrator = self._integrator(run.max_depth)
            bounce_integrators = [self._integrator(d) for d in run.bounce_depths]
            while True:
                p = buf.next_index(run.max_passes)
                self._render_pass(buf, p, pass_seed(run.seed, p), run.spp, global_integrator, bounce_integrators)
                n = p + 1
                running.add(buf.g[p])
                if n >= 2:
                    if run.error_fn is None:
                        reached = running.value()
                    else:  # the hook sees the passes so far (views, not copies)
                        partial = self._result(run, buf, buf.g[:n], buf.b[:, :n], math.nan, "partial", {},
                                               None if buf.sky is None else buf.sky[:n])
                        reached = float(run.error_fn(partial))
                elapsed = time.perf_counter() - start
                step = ConvergenceStep(n, n * run.spp, reached, elapsed)
                buf.history.append(step)
                if run.progress is not None:
                    run.progress(step)
                stop_reason = run.stop_reason(n, reached, elapsed, buf.last_pass)
                if stop_reason is not None:
                    break
        return buf, reached, stop_reason, time.perf_counter() - start

    def _render_pass(self, buf: _Passes, p: int, seed: int, spp: int, global_integrator: Any,
                     bounce_integrators: list[Any]) -> None:
        """Pass ``p``: the global image, G_1..G_K and the sky's direct light, all with ``seed``, into ``buf``."""
        t0 = time.perf_counter()
        buf.g[p] = self._render_image(global_integrator, seed, spp)
        t1 = time.perf_counter()
        for k, integrator in enumerate(bounce_integrators):
            if integrator is global_integrator:  # same max_depth, same seed: the same image
                buf.b[k, p] = buf.g[p]
            else:
                buf.b[k, p] = self._render_image(integrator, seed, spp)
        t2 = time.perf_counter()
        if buf.sky is not None:
            buf.sky[p] = self._render_image(self._integrator(2), seed, spp, scene=self._sky_scene)
        buf.record(seed, t0, t1, t2, time.perf_counter())

    def _result(self, run: RunSettings, buf: _Passes, g: np.ndarray, b: np.ndarray, reached: float,
                stop_reason: str, timings: dict[str, float], sky: np.ndarray | None) -> ReferenceResult:
        if self.sky_kind == "direct":
            sky = b[0]  # the sky is all that emits: its direct light is D
        return ReferenceResult(
            global_passes=g,
            bounce_passes=b,
            aov=self.aov,
            spp_per_pass=run.spp,
            seeds=tuple(buf.seeds),
            max_depth=run.max_depth,
            bounce_depths=run.bounce_depths,
            timings=MappingProxyType(dict(timings)),
            variant=self.variant,
            versions=self.versions,
            history=tuple(buf.history),
            pass_seconds=tuple(buf.pass_seconds),
            error_measure=run.error_name,
            target_error=run.target_error,
            reached_error=reached,
            stop_reason=stop_reason,
            force_plugin=self.force_plugin,
            scene_name=self.scene.name,
            scene_digest=self.scene.digest,
            sky_passes=sky,
            base_seed=int(self.scene.render.seed),
        )


class _Passes:
    """The passes of a run so far: the image buffers (grown as needed), seeds, history and timings."""

    def __init__(self, capacity: int, bounces: int, shape: tuple[int, int], *, sky: bool = False) -> None:
        h, w = shape
        self.capacity = capacity
        self.g = np.empty((capacity, h, w, 3), np.float32)
        self.b = np.empty((bounces, capacity, h, w, 3), np.float32)
        self.sky = np.empty((capacity, h, w, 3), np.float32) if sky else None
        self.seeds: list[int] = []
        self.history: list[ConvergenceStep] = []
        self.pass_seconds: list[tuple[float, float]] = []
        self.t_global = self.t_bounces = self.t_sky = 0.0
        self.first_pass = math.nan
        self.last_pass = 0.0

    def next_index(self, max_passes: int) -> int:
        """The index of the next pass, the buffers grown (doubled, at most to ``max_passes``) when full."""
        p = len(self.seeds)
        if p == self.capacity:
            self.capacity = min(max_passes, self.capacity * 2)
            self.g = _grow(self.g, self.capacity, axis=0)
            self.b = _grow(self.b, self.capacity, axis=1)
            if self.sky is not None:
                self.sky = _grow(self.sky, self.capacity, axis=0)
        return p

    def record(self, seed: int, t0: float, t1: float, t2: float, t3: float) -> None:
        """A pass is rendered: its seed and timings (its global image took t1 − t0, the G_k t2 − t1, the sky
        t3 − t2)."""
        self.t_global += t1 - t0
        self.t_bounces += t2 - t1
        self.t_sky += t3 - t2
        self.pass_seconds.append((t1 - t0, t2 - t1))
        if not self.seeds:
            self.first_pass = t3 - t0
        self.last_pass = t3 - t0
        self.seeds.append(seed)

    def images(self) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The global, G_k and sky passes rendered, trimmed to their count and read-only."""
        n = len(self.seeds)
        g = self.g if self.g.shape[0] == n else self.g[:n].copy()
        b = self.b if self.b.shape[1] == n else self.b[:, :n].copy()
        sky = None if self.sky is None else self.sky if self.sky.shape[0] == n else self.sky[:n].copy()
        for x in (g, b, sky):
            if x is not None:
                x.setflags(write=False)
        return g, b, sky


def _grow(buf: np.ndarray, capacity: int, axis: int) -> np.ndarray:
    shape = list(buf.shape)
    old = shape[axis]
    shape[axis] = capacity
    out = np.empty(shape, buf.dtype)
    index = [slice(None)] * buf.ndim
    index[axis] = slice(0, old)
    out[tuple(index)] = buf
    return out


def render_reference(scene: Scene, *, variant_choice: variants.VariantChoice | str | None = None,
                     force_plugin: bool = False, **render_kw: Any) -> ReferenceResult:
    """Load ``scene`` into a :class:`ReferenceRenderer` and :meth:`~ReferenceRenderer.render` it once.

    Keyword arguments are those of :class:`ReferenceRenderer` and
    :meth:`ReferenceRenderer.render`.
    """
    renderer = ReferenceRenderer(scene, variant_choice=variant_choice, force_plugin=force_plugin)
    return renderer.render(**render_kw)
