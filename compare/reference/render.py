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
=================  ====================================  =====================================

All images are linear radiance, W·m⁻²·sr⁻¹ per RGB channel, float32 (H, W, 3).

Statistics. The passes are independent (different seeds, TEA-scrambled streams),
so the mean over P passes has the standard error std/√P per pixel (std over
passes, ddof = 1). Within one pass every image uses the same seed: G_k and
G_{k+1} then share their first k bounces, so differences such as G − D or
G_{k+1} − G_k are less noisy than the images, and their standard error is
computed from the per-pass differences (:meth:`ReferenceResult.difference`).

Convergence. With ``target_error`` (and/or ``time_budget``) passes are rendered
until an error measure reaches the target: by default the relative standard
error of the image mean (:func:`image_mean_rse`), or :func:`pixel_rms_rse`, or
any callable on the partial :class:`ReferenceResult` (the hook for a later
metric's confidence interval). The history of every run is recorded.

Determinism and kernel reuse. The same seed gives bit-identical images (box
filter, DESIGN.md §2). The seed, and the plugin's exponent and normalisation,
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
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np

from ..mitsuba import bridge, variants
from ..errors import VariantError
from ..scene import Scene

#: Names of the built-in convergence measures (see :func:`image_mean_rse`, :func:`pixel_rms_rse`).
ERROR_MEASURES = ("image-mean", "pixel-rms")

_MAX_SEED = (1 << 32) - 1


# --------------------------------------------------------------------------- statistics


def mean_and_stderr(passes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over the first axis and its standard error std/√P (ddof = 1), float32.

    Parameters
    ----------
    passes : ndarray, (P, ...)
        P ≥ 2 independent estimates.
    """
    passes = np.asarray(passes)
    if passes.ndim < 1 or passes.shape[0] < 2:
        raise ValueError(f"a standard error needs at least 2 passes; got shape {passes.shape}")
    p = passes.shape[0]
    mean = passes.mean(axis=0, dtype=np.float64)
    std = passes.std(axis=0, ddof=1, dtype=np.float64)
    return mean.astype(np.float32), (std / math.sqrt(p)).astype(np.float32)


def image_mean_rse(passes: np.ndarray) -> float:
    """Relative standard error of the image mean (over pixels and channels), from P ≥ 2 passes.

    m_p is the mean of pass p over every pixel and channel; the result is
    std_p(m_p) / √P / |mean_p(m_p)| (ddof = 1). 0 for an exactly black image,
    inf when the mean is 0 but the passes differ.
    """
    passes = np.asarray(passes)
    if passes.shape[0] < 2:
        return math.inf
    m = passes.reshape(passes.shape[0], -1).mean(axis=1, dtype=np.float64)
    se = float(m.std(ddof=1) / math.sqrt(m.size))
    mu = abs(float(m.mean()))
    if mu == 0.0:
        return 0.0 if se == 0.0 else math.inf
    return se / mu


def pixel_rms_rse(passes: np.ndarray) -> float:
    """Per-pixel noise relative to the image's brightness: √(mean over pixels of stderr²) / |image mean|.

    A stricter measure than :func:`image_mean_rse` (it does not average the
    noise of different pixels away): the RMS per-pixel standard error over
    pixels and channels, divided by the mean radiance of the image.
    """
    passes = np.asarray(passes)
    if passes.shape[0] < 2:
        return math.inf
    p = passes.shape[0]
    var = passes.reshape(p, -1).var(axis=0, ddof=1, dtype=np.float64) / p
    mu = abs(float(passes.mean(dtype=np.float64)))
    rms = float(math.sqrt(var.mean()))
    if mu == 0.0:
        return 0.0 if rms == 0.0 else math.inf
    return rms / mu


def pass_seed(seed: int, index: int) -> int:
    """The Mitsuba seed of pass ``index`` of a run seeded with ``seed`` (a 32-bit integer).

    Derived with NumPy's ``SeedSequence(seed, spawn_key=(index,))``, so that runs
    with nearby seeds share no pass (``seed + index`` would: pass 1 of seed 0 is
    pass 0 of seed 1).
    """
    return int(np.random.SeedSequence(int(seed), spawn_key=(int(index),)).generate_state(1, np.uint32)[0])


# --------------------------------------------------------------------------- results


class ConvergenceStep(NamedTuple):
    """One row of a run's convergence history, recorded after each pass."""

    passes: int
    #: samples per pixel of the global image so far (passes × spp per pass)
    spp_total: int
    #: the run's error measure after this pass (nan before the second pass)
    error: float
    #: seconds since the run started (the scene load and AOVs not included)
    seconds: float


@dataclass(frozen=True, eq=False)
class AOVs:
    """Per-pixel geometry of the primary ray through each pixel's centre.

    Attributes
    ----------
    depth : ndarray, (H, W) float32
        Distance in scene units from the camera origin (the eye, not the
        near-clip plane that Mitsuba's ``depth`` AOV starts from) to the first
        hit; 0 where the ray hits nothing.
    normal : ndarray, (H, W, 3) float32
        World-space unit shading normal at the hit (interpolated vertex normals
        on smooth objects), as Mitsuba's shading frame has it; 0 on background.
    object_id : ndarray, (H, W) int32
        0 = background, i + 1 = ``scene.objects[i]``; identical on every variant
        (found from the hit shape's id, i.e. the object's name).
    """

    depth: np.ndarray
    normal: np.ndarray
    object_id: np.ndarray


@dataclass(frozen=True, eq=False)
class ReferenceResult:
    """The passes of a reference render and everything needed to interpret them.

    Attributes
    ----------
    global_passes : ndarray, (P, H, W, 3) float32
        Global illumination, one image per pass, W·m⁻²·sr⁻¹.
    bounce_passes : ndarray, (K, P, H, W, 3) float32
        Cumulative G_1..G_K (at most k bounces of light); ``bounce_passes[0]``
        is the direct image.
    aov : AOVs
    spp_per_pass : int
    seeds : tuple of int
        Mitsuba seed of each pass (every image of a pass uses it).
    max_depth : int
        Mitsuba ``max_depth`` of the global image (-1 = unbounded).
    bounce_depths : tuple of int
        Mitsuba ``max_depth`` of G_1..G_K (k + 1).
    timings : Mapping[str, float]
        Seconds: ``load`` (scene into Mitsuba, integrators), ``aov``,
        ``global``, ``bounces`` (sum over passes of those renders),
        ``first_pass`` (includes kernel compilation), ``render`` (all passes),
        ``total`` (``load`` + ``aov`` + ``render``).
    pass_seconds : tuple of (float, float)
        Per pass: seconds of its global render and of its G_k renders.
    variant : str
    versions : Mapping[str, str]
        :func:`compare.mitsuba.variants.versions` of the run.
    history : tuple of ConvergenceStep
    error_measure : str
        Name of the measure in ``history`` (a callable's ``__name__``).
    target_error : float or None
    reached_error : float
        The error measure after the last pass.
    stop_reason : str
        ``"passes"`` (fixed count), ``"target"``, ``"time_budget"`` or ``"max_passes"``.
    force_plugin : bool
        Whether every material went through ``lightgap_phong``.
    scene_name, scene_digest : str
    """

    global_passes: np.ndarray
    bounce_passes: np.ndarray
    aov: AOVs
    spp_per_pass: int
    seeds: tuple[int, ...]
    max_depth: int
    bounce_depths: tuple[int, ...]
    timings: Mapping[str, float]
    variant: str
    versions: Mapping[str, str]
    history: tuple[ConvergenceStep, ...]
    pass_seconds: tuple[tuple[float, float], ...]
    error_measure: str
    target_error: float | None
    reached_error: float
    stop_reason: str
    force_plugin: bool
    scene_name: str = ""
    scene_digest: str = ""
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    @property
    def passes(self) -> int:
        return int(self.global_passes.shape[0])

    @property
    def bounces(self) -> int:
        """K, the number of per-bounce images."""
        return int(self.bounce_passes.shape[0])

    @property
    def spp_total(self) -> int:
        return self.passes * self.spp_per_pass

    @property
    def converged(self) -> bool | None:
        """Whether the target error was reached (``None`` without a target)."""
        return None if self.target_error is None else self.reached_error <= self.target_error

    @property
    def direct_passes(self) -> np.ndarray:
        """(P, H, W, 3): the direct image of each pass (G_1)."""
        return self.bounce_passes[0]

    def _stats(self, key: str, passes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if key not in self._cache:
            mean, se = mean_and_stderr(passes)
            mean.setflags(write=False)
            se.setflags(write=False)
            self._cache[key] = (mean, se)
        return self._cache[key]

    @property
    def global_(self) -> np.ndarray:
        """(H, W, 3) float32: mean global image."""
        return self._stats("global", self.global_passes)[0]

    @property
    def global_stderr(self) -> np.ndarray:
        """(H, W, 3) float32: per-pixel standard error of :attr:`global_`."""
        return self._stats("global", self.global_passes)[1]

    @property
    def direct(self) -> np.ndarray:
        """(H, W, 3) float32: mean direct image (G_1)."""
        return self._stats("bounce1", self.bounce_passes[0])[0]

    @property
    def direct_stderr(self) -> np.ndarray:
        return self._stats("bounce1", self.bounce_passes[0])[1]

    def bounce(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(mean, stderr) of G_k, light with at most ``k`` bounces (1 ≤ k ≤ K)."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= self.bounces:
            raise ValueError(f"bounce {k!r} was not rendered; expected an integer in 1..{self.bounces}")
        return self._stats(f"bounce{int(k)}", self.bounce_passes[int(k) - 1])

    def bounce_increment(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(mean, stderr) of G_k − G_{k−1}, the light of the k-th bounce (2 ≤ k ≤ K).

        The standard error comes from the per-pass differences (the two images of
        a pass share a seed and are positively correlated).
        """
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 2 <= k <= self.bounces:
            raise ValueError(f"bounce increment {k!r} needs G_k and G_(k-1); expected an integer in 2..{self.bounces}")
        k = int(k)
        return self._stats(f"increment{k}", self.bounce_passes[k - 1] - self.bounce_passes[k - 2])

    def difference(self, minuend: str, subtrahend: str) -> tuple[np.ndarray, np.ndarray]:
        """(mean, stderr) of the difference of two images, e.g. ``("global", "direct")`` for indirect light.

        Names: ``"global"``, ``"direct"``, ``"bounce<k>"``. The standard error is
        that of the per-pass differences.
        """
        a, b = self.passes_of(minuend), self.passes_of(subtrahend)
        return self._stats(f"{minuend}-{subtrahend}", a - b)

    def passes_of(self, name: str) -> np.ndarray:
        """(P, H, W, 3) passes of ``"global"``, ``"direct"`` or ``"bounce<k>"``."""
        if name == "global":
            return self.global_passes
        if name == "direct":
            return self.bounce_passes[0]
        if name.startswith("bounce") and name[6:].isdigit() and 1 <= int(name[6:]) <= self.bounces:
            return self.bounce_passes[int(name[6:]) - 1]
        raise ValueError(f"unknown image {name!r}; expected 'global', 'direct' or 'bounce1'..'bounce{self.bounces}'")


# --------------------------------------------------------------------------- the renderer


def _check_int(name: str, value: Any, lo: int, hi: int | None = None, extra: str = "") -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if value < lo or (hi is not None and value > hi):
        rng = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
        raise ValueError(f"{name} = {value} is out of range; expected {rng}{extra}")
    return value


def _check_positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} = {value!r} must be a finite number > 0")
    return value


def _check_max_depth(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"max_depth must be an integer, got {value!r} ({type(value).__name__})")
    value = int(value)
    if value == 0 or value < -1:
        raise ValueError(f"max_depth = {value} is invalid; expected -1 (unbounded) or >= 1 "
                         "(Mitsuba's convention: 1 = emitters seen directly, 2 = direct illumination)")
    return value


def _resolve_variant(variant_choice) -> variants.VariantChoice:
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

    def __init__(self, scene: Scene, *, variant_choice=None, force_plugin: bool = False):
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
            depth = _check_max_depth(scene.render.max_depth)
            self._mscene = bridge.load(scene, mi, integrator={"type": "path", "max_depth": depth},
                                       spp=scene.render.spp, seed=scene.render.seed, force_plugin=force_plugin)
            # one path integrator per max_depth, created once and reused by every pass
            self._integrators = {depth: self._mscene.integrator()}
            for k in range(1, scene.render.bounces + 1):
                self._integrator(k + 1)
            t1 = time.perf_counter()
            self.aov = self._primary_aovs()
        t2 = time.perf_counter()
        self.load_seconds = t1 - t0
        self.aov_seconds = t2 - t1

    def _integrator(self, max_depth: int):
        """The ``path`` integrator of a given ``max_depth`` (created on first use, then cached)."""
        if max_depth not in self._integrators:
            self._integrators[max_depth] = self._mi.load_dict({"type": "path", "max_depth": int(max_depth)})
        return self._integrators[max_depth]

    @property
    def mitsuba_scene(self):
        """The loaded ``mi.Scene`` (use it only inside ``mi.variant_context(self.variant)``)."""
        return self._mscene

    # ---- one image

    def _render_image(self, integrator, seed: int, spp: int) -> np.ndarray:
        mi = self._mi
        if self._jit:
            import drjit as dr

            seed_value = dr.opaque(mi.UInt32, seed)  # opaque: a new seed does not recompile the kernel
        else:
            seed_value = seed
        img = mi.render(self._mscene, integrator=integrator, seed=seed_value, spp=spp)
        out = np.array(img, dtype=np.float32)
        if out.shape != self.shape + (3,):
            raise RuntimeError(f"Mitsuba returned an image of shape {out.shape}; expected {self.shape + (3,)}")
        return out

    # ---- AOVs of the primary rays

    def _primary_aovs(self) -> AOVs:
        mi = self._mi
        height, width = self.shape
        sensor = self._mscene.sensors()[0]
        names = {o.name: i + 1 for i, o in enumerate(self.scene.objects)}
        shapes = list(self._mscene.shapes())
        unknown = [s.id() for s in shapes if s.id() not in names]
        if unknown:
            raise RuntimeError(f"Mitsuba shapes {unknown} match no scene object (ids must be object names)")
        eye = np.asarray(self.scene.camera.origin, dtype=np.float64)
        if self._jit:
            import drjit as dr

            idx = dr.arange(mi.UInt32, width * height)
            x = mi.Float(idx % width)
            y = mi.Float(idx // width)
            pos = mi.Point2f((x + 0.5) / width, (y + 0.5) / height)
            ray, _ = sensor.sample_ray(mi.Float(0.0), mi.Float(0.5), pos, mi.Point2f(0.5, 0.5))
            si = self._mscene.ray_intersect(ray)
            valid = si.is_valid()
            d = si.p - mi.Point3f(*eye.tolist())
            depth = dr.select(valid, dr.norm(d), 0.0)
            normal = dr.select(valid, si.sh_frame.n, mi.Normal3f(0.0))
            # object ids: the shape pointer's registry index → object index, via a lookup table
            ptr = dr.reinterpret_array(mi.UInt32, si.shape)
            keys = [int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s))[0]) for s in shapes]
            table = np.zeros(max(keys + [0]) + 1, dtype=np.int32)
            for s, key in zip(shapes, keys):
                table[key] = names[s.id()]
            oid = dr.gather(mi.Int32, mi.Int32(table), dr.minimum(ptr, len(table) - 1))
            oid = dr.select(valid & (ptr < len(table)), oid, 0)
            depth_np = np.array(depth, dtype=np.float32).reshape(height, width)
            normal_np = np.array(normal, dtype=np.float32).T.reshape(height, width, 3)
            oid_np = np.array(oid, dtype=np.int32).reshape(height, width)
        else:
            depth_np = np.zeros((height, width), np.float32)
            normal_np = np.zeros((height, width, 3), np.float32)
            oid_np = np.zeros((height, width), np.int32)
            for j in range(height):
                for i in range(width):
                    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((i + 0.5) / width, (j + 0.5) / height),
                                               mi.Point2f(0.5, 0.5))
                    si = self._mscene.ray_intersect(ray)
                    if si.is_valid():
                        depth_np[j, i] = np.linalg.norm(np.array(si.p, dtype=np.float64) - eye)
                        normal_np[j, i] = np.array(si.sh_frame.n, dtype=np.float32)
                        oid_np[j, i] = names[si.shape.id()]
        for a in (depth_np, normal_np, oid_np):
            a.setflags(write=False)
        return AOVs(depth_np, normal_np, oid_np)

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
        scene = self.scene
        spp = _check_int("spp", scene.render.spp if spp is None else spp, 1, 1 << 20)
        h, w = self.shape
        if w * h * spp >= 1 << 32:
            raise ValueError(f"spp = {spp} at {w}x{h} is {w * h * spp} samples per pass, more than Mitsuba's "
                             "2^32 limit; use more passes with fewer samples each")
        seed = _check_int("seed", scene.render.seed if seed is None else seed, 0, _MAX_SEED)
        max_depth = _check_max_depth(scene.render.max_depth if max_depth is None else max_depth)
        k_count = _check_int("bounces", scene.render.bounces if bounces is None else bounces, 1, 64)
        bounce_depths = tuple(k + 1 for k in range(1, k_count + 1))
        adaptive = target_error is not None or time_budget is not None
        if adaptive and passes is not None:
            raise ValueError("passes fixes the number of passes; with target_error or time_budget give "
                             "min_passes / max_passes instead")
        if target_error is not None:
            target_error = _check_positive("target_error", target_error)
        if time_budget is not None:
            time_budget = _check_positive("time_budget", time_budget)
        min_passes = _check_int("min_passes", min_passes, 2, extra=" (a standard error needs 2 passes)")
        max_passes = _check_int("max_passes", max_passes, min_passes, extra=" (and >= min_passes)")
        if not adaptive:
            passes = _check_int("passes", scene.render.passes if passes is None else passes, 2,
                                extra=" (a standard error needs 2 passes)")
        if isinstance(error, str):
            if error not in ERROR_MEASURES:
                raise ValueError(f"unknown error measure {error!r}; expected one of: {', '.join(ERROR_MEASURES)} "
                                 "or a callable taking a ReferenceResult")
            error_name = error
            error_fn = None
        elif callable(error):
            error_name = getattr(error, "__name__", type(error).__name__)
            error_fn = error
        else:
            raise TypeError(f"error must be one of {ERROR_MEASURES} or a callable, got {error!r}")
        if progress is not None and not callable(progress):
            raise TypeError(f"progress must be callable, got {progress!r}")

        capacity = passes if not adaptive else min(max_passes, max(8, min_passes))
        g_buf = np.empty((capacity, h, w, 3), np.float32)
        b_buf = np.empty((k_count, capacity, h, w, 3), np.float32)
        seeds: list[int] = []
        history: list[ConvergenceStep] = []
        pass_seconds: list[tuple[float, float]] = []
        t_global = t_bounces = 0.0
        first_pass = math.nan
        stop_reason = "passes"
        reached = math.nan
        running = _RunningError(error_name if error_fn is None else None, self.shape)
        mi = self._mi
        last_pass = 0.0
        start = time.perf_counter()
        with mi.variant_context(self.variant):
            global_integrator = self._integrator(max_depth)
            bounce_integrators = [self._integrator(d) for d in bounce_depths]
            while True:
                p = len(seeds)
                if p == capacity:
                    capacity = min(max_passes, capacity * 2)
                    g_buf = _grow(g_buf, capacity, axis=0)
                    b_buf = _grow(b_buf, capacity, axis=1)
                s = pass_seed(seed, p)
                t0 = time.perf_counter()
                g_buf[p] = self._render_image(global_integrator, s, spp)
                t1 = time.perf_counter()
                for k, integrator in enumerate(bounce_integrators):
                    if integrator is global_integrator:  # same max_depth, same seed: the same image
                        b_buf[k, p] = g_buf[p]
                    else:
                        b_buf[k, p] = self._render_image(integrator, s, spp)
                t2 = time.perf_counter()
                t_global += t1 - t0
                t_bounces += t2 - t1
                pass_seconds.append((t1 - t0, t2 - t1))
                if p == 0:
                    first_pass = t2 - t0
                last_pass = t2 - t0
                seeds.append(s)
                n = p + 1
                running.add(g_buf[p])
                if n >= 2:
                    if error_fn is None:
                        reached = running.value()
                    else:  # the hook sees the passes so far (views, not copies)
                        partial = self._result(g_buf[:n], b_buf[:, :n], spp, seeds, max_depth, bounce_depths,
                                               history, pass_seconds, error_name, target_error, math.nan,
                                               "partial", {})
                        reached = float(error_fn(partial))
                elapsed = time.perf_counter() - start
                step = ConvergenceStep(n, n * spp, reached, elapsed)
                history.append(step)
                if progress is not None:
                    progress(step)
                if not adaptive:
                    if n >= passes:
                        break
                    continue
                if n < min_passes:
                    continue
                if target_error is not None and reached <= target_error:
                    stop_reason = "target"
                    break
                if n >= max_passes:
                    stop_reason = "max_passes"
                    break
                if time_budget is not None:
                    if elapsed + last_pass > time_budget:  # the next pass would end past the budget
                        stop_reason = "time_budget"
                        break
        render_seconds = time.perf_counter() - start
        n = len(seeds)
        timings = {
            "load": self.load_seconds,
            "aov": self.aov_seconds,
            "global": t_global,
            "bounces": t_bounces,
            "first_pass": first_pass,
            "render": render_seconds,
            "total": self.load_seconds + self.aov_seconds + render_seconds,
        }
        g = g_buf if g_buf.shape[0] == n else g_buf[:n].copy()
        b = b_buf if b_buf.shape[1] == n else b_buf[:, :n].copy()
        g.setflags(write=False)
        b.setflags(write=False)
        return self._result(g, b, spp, seeds, max_depth, bounce_depths, history, pass_seconds, error_name,
                            target_error, reached, stop_reason, timings)

    def _result(self, g, b, spp, seeds, max_depth, bounce_depths, history, pass_seconds, error_name, target_error,
                reached, stop_reason, timings):
        return ReferenceResult(
            global_passes=g,
            bounce_passes=b,
            aov=self.aov,
            spp_per_pass=spp,
            seeds=tuple(seeds),
            max_depth=max_depth,
            bounce_depths=bounce_depths,
            timings=MappingProxyType(dict(timings)),
            variant=self.variant,
            versions=self.versions,
            history=tuple(history),
            pass_seconds=tuple(pass_seconds),
            error_measure=error_name,
            target_error=target_error,
            reached_error=reached,
            stop_reason=stop_reason,
            force_plugin=self.force_plugin,
            scene_name=self.scene.name,
            scene_digest=self.scene.digest,
        )


class _RunningError:
    """The built-in error measures, updated pass by pass in O(pixels) (Welford's running variance).

    Gives the same values as :func:`image_mean_rse` / :func:`pixel_rms_rse` on the
    stacked passes, without rereading every pass after each new one.
    """

    def __init__(self, measure: str | None, shape: tuple[int, int]):
        self.measure = measure
        self.n = 0
        self.pass_means: list[float] = []
        if measure == "pixel-rms":
            self.mean = np.zeros(shape + (3,), np.float64)
            self.m2 = np.zeros(shape + (3,), np.float64)

    def add(self, image: np.ndarray) -> None:
        self.n += 1
        if self.measure == "image-mean":
            self.pass_means.append(float(image.mean(dtype=np.float64)))
        elif self.measure == "pixel-rms":
            x = image.astype(np.float64)
            delta = x - self.mean
            self.mean += delta / self.n
            self.m2 += delta * (x - self.mean)

    def value(self) -> float:
        if self.n < 2:
            return math.inf
        if self.measure == "image-mean":
            return image_mean_rse(np.asarray(self.pass_means)[:, None])
        var_of_mean = self.m2 / (self.n - 1) / self.n
        rms = float(math.sqrt(var_of_mean.mean()))
        mu = abs(float(self.mean.mean()))
        if mu == 0.0:
            return 0.0 if rms == 0.0 else math.inf
        return rms / mu


def _grow(buf: np.ndarray, capacity: int, axis: int) -> np.ndarray:
    shape = list(buf.shape)
    old = shape[axis]
    shape[axis] = capacity
    out = np.empty(shape, buf.dtype)
    index = [slice(None)] * buf.ndim
    index[axis] = slice(0, old)
    out[tuple(index)] = buf
    return out


def render_reference(scene: Scene, *, variant_choice=None, force_plugin: bool = False, **render_kw) -> ReferenceResult:
    """Load ``scene`` into a :class:`ReferenceRenderer` and :meth:`~ReferenceRenderer.render` it once.

    Keyword arguments are those of :class:`ReferenceRenderer` and
    :meth:`ReferenceRenderer.render`.
    """
    renderer = ReferenceRenderer(scene, variant_choice=variant_choice, force_plugin=force_plugin)
    return renderer.render(**render_kw)
