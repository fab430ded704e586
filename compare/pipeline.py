"""Render everything for one scene: the one place that knows the renderers' and metrics' APIs.

:func:`render_scene` runs, for one validated scene (one sweep point),

- the local renderer (:mod:`compare.local`) in physical units with flat,
  Gouraud and Phong shading, each without and with shadow rays;
- the reference (:mod:`compare.reference`, Mitsuba 3): independent passes of
  global illumination, direct illumination and the per-bounce images, with
  the AOVs;
- the metrics (:mod:`compare.metrics`): the gap decomposition with
  confidence intervals, and the image metrics of each local image against
  the reference;

and returns a :class:`SceneResult`: named float32 layers, per-pixel standard
errors, a JSON-ready metrics dict and the metadata that goes into the EXR
header. The batch runner (:mod:`compare.batch`) and the report
(:mod:`compare.report`) only ever see a :class:`SceneResult`.

Notes
-----
Layers (linear radiance in W·m⁻²·sr⁻¹ per RGB channel unless stated):

=====================  =====================================================
layer                  content
=====================  =====================================================
local                  L: local illumination, Phong shading (per-pixel normal)
local_gouraud          local, Gouraud shading (colour per vertex)
local_flat             local, flat shading (one normal per triangle)
local_shadowed         Lv: local + shadow rays, Phong shading
local_*_shadowed       the same for Gouraud and flat shading
direct                 D: Mitsuba, direct illumination (mean of the passes)
global                 G: Mitsuba, global illumination (mean of the passes)
bounce1 … bounceK      what bounce k adds, G_k − G_{k−1} (G_k: at most k
                       bounces, G_0 = 0; bounce1 ≈ direct, DESIGN.md §4)
gap_total              G − L
gap_shadowing          Lv − L
gap_light_shape        D − Lv
gap_indirect           G − D
stderr_*               per-pixel standard error of the mean of the passes
map_<metric>           per-pixel map of a display metric of local against
                       global (ssim, flip_hdr, flip_ldr, delta_e_2000,
                       delta_e_itp), one channel; shown over the fixed ranges
                       of :data:`METRIC_MAP_RANGES`
significance_gap_total where G − L differs from 0 beyond the reference's noise
                       (Benjamini–Hochberg over every pixel and channel,
                       α = 0.05): +1 where local is too dark, −1 too bright,
                       0 elsewhere
significance_gap_*     the same for D − Lv (light shape) and G − D (indirect;
                       both noisy, from the paired passes)
depth                  distance from the eye, scene units (0 = background;
                       Mitsuba, primary ray through the pixel centre)
object_id              0 = background, i + 1 = ``scene.objects[i]`` (local
                       renderer: the object most sub-pixel samples see)
normal                 shading normal, world space (X, Y, Z) (Mitsuba)
=====================  =====================================================
"""

from __future__ import annotations

import importlib
import json
import math
import time
from dataclasses import dataclass, field
from typing import Any, Mapping, Protocol

import numpy as np

from .errors import SceneError
from .limits import check_render_memory, require_render_memory
from .scene import Scene, check_render_setting, set_key_path, scene_from_dict

#: Quality presets of a batch.
QUALITIES = ("preview", "final")

#: What ``preview`` does to a scene's own settings: caps, never raises them.
PREVIEW = {
    "max_long_side": 160,  # pixels; the camera's resolution is scaled down to this
    "spp": 64,             # reference samples per pixel, per pass
    "passes": 4,           # independent passes (>= 3: jackknife intervals)
    "bounces": 3,          # per-bounce images
    "local_spp": 16,       # sub-pixel samples of the local renderer (edges of bright emitters need them)
}

#: Local renders: layer name → (shading, shadows).
LOCAL_MODES = {
    "local": ("phong", False),
    "local_gouraud": ("gouraud", False),
    "local_flat": ("flat", False),
    "local_shadowed": ("phong", True),
    "local_gouraud_shadowed": ("gouraud", True),
    "local_flat_shadowed": ("flat", True),
}

#: The gap components of DESIGN.md §4, in the order they are stacked.
GAP_COMPONENTS = ("gap.shadowing", "gap.light_shape", "gap.indirect")
GAP_NAMES = ("gap.total",) + GAP_COMPONENTS + ("gap.bounces", "ambient_fit")

#: Linear metrics of each local image against the reference (with noise-aware intervals).
LINEAR_METRICS = ("mse", "relmse", "smape", "energy_ratio")
#: Display metrics of the Phong local image against the global reference.
DISPLAY_METRICS = ("ssim", "flip_hdr", "flip_ldr", "delta_e_2000", "delta_e_itp")

#: Shown range of each metric map (value at the dark end, value at the bright end of the colour map).
METRIC_MAP_RANGES = {"ssim": (1.0, 0.0), "flip_hdr": (0.0, 1.0), "flip_ldr": (0.0, 1.0),
                     "delta_e_2000": (0.0, 10.0), "delta_e_itp": (0.0, 20.0)}

#: Why every energy fraction of a black reference is undefined (its ``undefined`` entry).
NO_REFERENCE_ENERGY = "the reference has no energy (Σ Y(G) = 0): fractions of it are undefined"

#: Significance level (Benjamini–Hochberg false discovery rate) of the significance map.
SIGNIFICANCE_ALPHA = 0.05

#: Metrics shown in the report's index table, in order.
KEY_METRICS = GAP_NAMES[:4] + ("ambient_fit", "relmse", "flip_hdr", "energy_ratio")


class PipelineError(RuntimeError):
    """A scene could not be rendered or measured; the message says which step failed and why."""


# --------------------------------------------------------------------------- options


@dataclass(frozen=True)
class RenderOptions:
    """How a batch renders each scene.

    Parameters
    ----------
    quality : {"preview", "final"}
        ``preview`` caps resolution, samples, passes and bounces
        (:data:`PREVIEW`); ``final`` uses the scene's own ``[render]``.
    spp : int, optional
        Reference samples per pixel per pass; overrides the preset and the scene.
    target_error : float, optional
        Relative standard error at which the reference stops adding passes
        (passed to the reference renderer); mutually exclusive with ``spp``.
    variant : str
        Mitsuba variant requested (``"auto"``: see :mod:`compare.variants`).
    """

    quality: str = "preview"
    spp: int | None = None
    target_error: float | None = None
    variant: str = "auto"

    def __post_init__(self) -> None:
        if self.quality not in QUALITIES:
            raise ValueError(f"unknown quality {self.quality!r}; valid: {', '.join(QUALITIES)}")
        if self.spp is not None:  # the same limits as a scene file's render.spp
            problem = check_render_setting("spp", self.spp)
            if problem is not None:
                raise ValueError(f"--spp: {problem}")
        if self.target_error is not None:
            if not (isinstance(self.target_error, (int, float)) and math.isfinite(self.target_error)
                    and self.target_error > 0):
                raise ValueError(f"target_error must be a positive number, got {self.target_error!r}")
            if self.spp is not None:
                raise ValueError("give either spp or target_error, not both")

    def to_dict(self) -> dict:
        """Plain values (for cache keys, EXR headers and JSON)."""
        d = {"quality": self.quality, "spp": self.spp, "target_error": self.target_error, "variant": self.variant}
        if self.quality == "preview":
            d["preview"] = dict(PREVIEW)
        return d


def prepare_scene(scene: Scene, options: RenderOptions, *, fixed_keys: tuple[str, ...] = ()) -> Scene:
    """The scene as it is rendered under ``options``: the quality preset and ``spp`` applied.

    Parameters
    ----------
    scene : Scene
        One validated scene (one sweep point).
    options : RenderOptions
    fixed_keys : tuple of str
        Key paths being swept; the preset leaves them as they are (a sweep of
        ``render.spp`` in preview quality still sweeps).

    Returns
    -------
    Scene
        Re-validated through :func:`~compare.scene.scene_from_dict` (so its
        ``digest`` covers the settings actually used); ``scene`` itself when
        nothing changes.
    """
    changes: dict[str, Any] = {}
    fixed = set(fixed_keys)
    r = scene.render
    if options.quality == "preview":
        cam = scene.camera
        long_side = max(cam.width, cam.height)
        if long_side > PREVIEW["max_long_side"] and "camera.resolution" not in fixed and "camera" not in fixed:
            s = PREVIEW["max_long_side"] / long_side
            changes["camera.resolution"] = [max(1, round(cam.width * s)), max(1, round(cam.height * s))]
        for key in ("spp", "passes", "bounces", "local_spp"):
            if f"render.{key}" not in fixed and "render" not in fixed and getattr(r, key) > PREVIEW[key]:
                changes[f"render.{key}"] = PREVIEW[key]
    if options.spp is not None and options.spp != r.spp:
        changes["render.spp"] = options.spp
    if not changes:
        return scene
    data = {k: v for k, v in scene.raw.items() if k != "sweep"}
    for key, value in changes.items():
        data = set_key_path(data, key, value)
    return scene_from_dict(data, source=scene.source, base_dir=scene.base_dir)


#: Fewest passes of a reference rendered to a target error (the jackknife of noise-corrected metrics needs 3).
MIN_ADAPTIVE_PASSES = 3
#: Most passes a reference rendered to a target error may take (every pass is kept in memory).
MAX_ADAPTIVE_PASSES = 256


def max_reference_passes(scene: Scene) -> int:
    """The most reference passes (≤ :data:`MAX_ADAPTIVE_PASSES`) whose buffers fit the memory limit.

    Every pass is kept (the intervals resample them), so a target error on a
    large image stops adding passes where memory ends rather than where the
    machine does (:func:`compare.limits.check_render_memory`).
    """
    lo, hi = MIN_ADAPTIVE_PASSES, MAX_ADAPTIVE_PASSES
    if check_render_memory(scene, passes=hi) is None:
        return hi
    while hi - lo > 1:  # the estimate grows with the passes: bisect for the last that fits
        mid = (lo + hi) // 2
        lo, hi = (mid, hi) if check_render_memory(scene, passes=mid) is None else (lo, mid)
    return lo


# --------------------------------------------------------------------------- result


def stderr_layer_of(layer: str, layers: Mapping[str, Any]) -> str | None:
    """The name of the standard-error layer that goes with ``layer``, if there is one in ``layers``."""
    candidates = {
        "global": "stderr_global", "gap_total": "stderr_global",
        "direct": "stderr_direct", "gap_light_shape": "stderr_direct",
        "gap_indirect": "stderr_gap_indirect",
    }
    name = candidates.get(layer)
    if name is None and layer.startswith("bounce"):
        name = f"stderr_{layer}"
    return name if name is not None and name in layers else None


def layer_kind(name: str) -> str:
    """How a layer is shown: ``radiance``, ``signed`` (differences), ``error``, ``depth``, ``id`` or ``normal``."""
    if name.startswith("gap_"):
        return "signed"
    if name.startswith("stderr_"):
        return "error"
    if name.startswith("map_"):
        return "metric"
    if name.startswith("significance_"):
        return "significance"
    if name in ("depth", "object_id", "normal"):
        return {"depth": "depth", "object_id": "id", "normal": "normal"}[name]
    return "radiance"


def layer_order(names) -> list[str]:
    """Layers in report order: local ones, reference ones, gaps, errors, AOVs, others."""
    fixed = list(LOCAL_MODES) + ["direct", "global"]
    bounces = sorted((n for n in names if n.startswith("bounce") and n[6:].isdigit()), key=lambda n: int(n[6:]))
    gaps = ["gap_total", "gap_shadowing", "gap_light_shape", "gap_indirect", "significance_gap_total",
            "significance_gap_light_shape", "significance_gap_indirect"]
    maps = [f"map_{m}" for m in METRIC_MAP_RANGES]
    errs = sorted(n for n in names if n.startswith("stderr_"))
    aovs = ["depth", "object_id", "normal"]
    order = [n for n in fixed + bounces + gaps + maps + errs + aovs if n in names]
    return order + sorted(n for n in names if n not in order)


@dataclass
class SceneResult:
    """Everything rendered and measured for one scene (one sweep point).

    Attributes
    ----------
    scene : str
        Scene name.
    label : str
        Sweep label (``""`` without a sweep).
    layers : dict of str to ndarray
        float32 images (see the module notes), ``stderr_*`` included; AOVs
        ``object_id`` as uint32, ``depth`` (H, W), ``normal`` (H, W, 3).
    metrics : dict
        JSON-ready: ``gap.*`` and ``ambient_fit`` as ``{"value", "ci_low",
        "ci_high", ...}``, every image metric as ``{"value", ..., "parameters"}``.
    objects : list of dict
        Per object: ``id``, ``name``, ``material``, ``pixels`` and its gap values.
    convergence : list of dict
        The reference's convergence history: ``{"spp", "seconds", "rel_stderr"}``.
    metadata : dict
        Settings, variant, versions, seeds, spp, timings, digest, sweep point.
    """

    scene: str
    label: str
    layers: dict[str, np.ndarray]
    metrics: dict[str, Any] = field(default_factory=dict)
    objects: list[dict] = field(default_factory=list)
    convergence: list[dict] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def render_seconds(self) -> float:
        """Seconds spent rendering and measuring (``metadata["timings"]["total"]``)."""
        return float(self.metadata.get("timings", {}).get("total", 0.0))

    def exr_attributes(self) -> dict[str, str]:
        """EXR header attributes: every metadata entry as an exact string (JSON for structures)."""
        attrs = {}
        for key, value in self.metadata.items():
            attrs[f"lightgap.{key}"] = value if isinstance(value, str) else json.dumps(to_json(value), sort_keys=True)
        attrs["lightgap.scene"] = self.scene
        attrs["lightgap.label"] = self.label
        return attrs

    def summary(self) -> dict:
        """The JSON document of this result without the images (what ``SCENE.json`` holds)."""
        return to_json({"scene": self.scene, "label": self.label, "metrics": self.metrics,
                        "objects": self.objects, "convergence": self.convergence, "metadata": self.metadata,
                        "layers": {n: list(np.shape(a)) for n, a in self.layers.items()}})

    @classmethod
    def from_files(cls, layers: dict[str, np.ndarray], summary: Mapping[str, Any]) -> "SceneResult":
        """Rebuild a result from its EXR layers and its JSON summary."""
        return cls(scene=summary["scene"], label=summary.get("label", ""), layers=dict(layers),
                   metrics=dict(summary.get("metrics", {})), objects=list(summary.get("objects", [])),
                   convergence=list(summary.get("convergence", [])), metadata=dict(summary.get("metadata", {})))


def to_json(value: Any) -> Any:
    """Plain JSON values: numpy scalars/arrays to Python, non-finite floats to None, keys to str."""
    if isinstance(value, Mapping):
        return {str(k): to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_json(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if hasattr(value, "to_dict"):
        return to_json(value.to_dict())
    return str(value)


# --------------------------------------------------------------------------- backends


@dataclass
class LocalRender:
    """What the pipeline needs of one local image."""

    total: np.ndarray                      # (H, W, 3) float32
    object_id: np.ndarray | None = None    # (H, W) int, 0 = background
    depth: np.ndarray | None = None        # (H, W)
    normal: np.ndarray | None = None       # (H, W, 3)
    ambient_reflectance: np.ndarray | None = None  # (H, W, 3) ρ_a
    seconds: float = 0.0


@dataclass
class ReferenceRender:
    """What the pipeline needs of the reference."""

    global_passes: np.ndarray              # (P, H, W, 3)
    direct_passes: np.ndarray              # (P, H, W, 3)
    bounce_passes: np.ndarray | None       # (K, P, H, W, 3): G_k, at most k bounces (cumulative)
    aov: dict[str, np.ndarray] = field(default_factory=dict)  # depth, normal, object_id
    seeds: list[int] = field(default_factory=list)
    spp: int = 0                           # per pass
    variant: str = ""
    versions: dict[str, str] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    convergence: list[dict] = field(default_factory=list)


class Backend(Protocol):
    """The renderers the pipeline drives. :class:`MitsubaBackend` is the real one."""

    name: str

    def activate(self, variant: str) -> dict[str, str]:
        """Prepare the renderers (choose the Mitsuba variant); returns every version that matters."""

    def render_local(self, scene: Scene, modes: Mapping[str, tuple[str, bool]]) -> dict[str, LocalRender]:
        """Every local image in ``modes`` (layer name → (shading, shadows)), physical units."""

    def render_reference(self, scene: Scene, *, target_error: float | None) -> ReferenceRender:
        """The reference passes of ``scene`` with its own ``render`` settings."""


class MitsubaBackend:
    """The real renderers: :mod:`compare.local` and :mod:`compare.reference` (Mitsuba 3)."""

    name = "mitsuba"

    def __init__(self) -> None:
        self.choice = None

    def activate(self, variant: str) -> dict[str, str]:
        from . import variants

        self.choice = variants.activate(variant)
        return variants.versions(self.choice)

    def render_local(self, scene: Scene, modes: Mapping[str, tuple[str, bool]]) -> dict[str, LocalRender]:
        try:
            from .local import render_local_set
        except ImportError as e:
            raise PipelineError(f"the local renderer (compare.local) is not available: {e}") from e
        shadings = tuple(dict.fromkeys(shading for shading, _ in modes.values()))
        shadows = tuple(dict.fromkeys(bool(sh) for _, sh in modes.values()))
        start = time.perf_counter()
        frames = render_local_set(scene, shadings=shadings, shadows=shadows, units="physical",
                                  spp=scene.render.local_spp)
        seconds = (time.perf_counter() - start) / max(1, len(frames))
        out = {}
        for name, (shading, sh) in modes.items():
            img = frames[(shading, bool(sh))]
            # the local normal is in camera space; the EXR's normal layer comes from the reference (world space)
            out[name] = LocalRender(total=np.asarray(img.total, dtype=np.float32),
                                    object_id=np.asarray(img.object_id), depth=np.asarray(img.depth),
                                    normal=None, ambient_reflectance=np.asarray(img.rho_a, dtype=np.float32),
                                    seconds=seconds)
        return out

    def render_reference(self, scene: Scene, *, target_error: float | None) -> ReferenceRender:
        try:
            from .reference import ReferenceRenderer
        except ImportError as e:
            raise PipelineError(f"the reference renderer (compare.reference) is not available: {e}") from e
        r = scene.render
        kwargs: dict[str, Any] = {"spp": r.spp}
        if target_error is not None:
            # at least 3 passes: the jackknife intervals of the noise-corrected metrics need them
            kwargs.update(target_error=target_error, min_passes=MIN_ADAPTIVE_PASSES,
                          max_passes=max_reference_passes(scene))
        else:
            kwargs["passes"] = r.passes
        result = ReferenceRenderer(scene, variant_choice=self.choice).render(**kwargs)
        aov = result.aov
        history = [{"passes": int(h.passes), "spp": int(h.spp_total), "error": float(h.error),
                    "seconds": float(h.seconds), "measure": str(result.error_measure)} for h in result.history]
        return ReferenceRender(
            global_passes=np.asarray(result.global_passes, dtype=np.float32),
            direct_passes=np.asarray(result.direct_passes, dtype=np.float32),
            bounce_passes=np.asarray(result.bounce_passes, dtype=np.float32),
            aov={"depth": np.asarray(aov.depth), "normal": np.asarray(aov.normal),
                 "object_id": np.asarray(aov.object_id)},
            seeds=[int(s) for s in result.seeds],
            spp=int(result.spp_per_pass),
            variant=str(result.variant),
            versions={str(k): str(v) for k, v in result.versions.items()},
            timings={str(k): float(v) for k, v in result.timings.items()},
            convergence=history,
        )


def load_backend(spec: str | None) -> Backend:
    """The backend named by ``spec``: ``None``/``"mitsuba"`` or ``"module:factory"`` (tests use a fake one)."""
    if spec in (None, "", "mitsuba"):
        return MitsubaBackend()
    module, sep, attr = spec.partition(":")
    if not sep or not attr:
        raise ValueError(f"backend {spec!r}: expected 'mitsuba' or 'module:factory'")
    try:
        factory = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as e:
        raise ValueError(f"backend {spec!r} cannot be loaded: {e}") from e
    return factory()


# --------------------------------------------------------------------------- the pipeline


def _stderr(passes: np.ndarray) -> np.ndarray:
    p = passes.shape[0]
    return (np.std(passes.astype(np.float64), axis=0, ddof=1) / math.sqrt(p)).astype(np.float32)


def _mean(passes: np.ndarray) -> np.ndarray:
    return passes.astype(np.float64).mean(axis=0).astype(np.float32)


def render_scene(scene: Scene, options: RenderOptions | None = None, *, backend: Backend | None = None,
                 label: str = "", sweep: Mapping[str, Any] | None = None, versions: Mapping[str, str] | None = None,
                 fixed_keys: tuple[str, ...] = ()) -> SceneResult:
    """Render and measure one scene (one sweep point).

    Parameters
    ----------
    scene : Scene
        The validated scene at this sweep point (before the quality preset).
    options : RenderOptions, optional
        Defaults to ``RenderOptions()`` (preview quality).
    backend : Backend, optional
        Defaults to :class:`MitsubaBackend`, activated here if ``versions`` is None.
    label : str
        Sweep label of this point.
    sweep : mapping, optional
        ``{"key": ..., "value": ..., "label": ...}`` of this point, recorded in the metadata.
    versions : mapping of str to str, optional
        What ``backend.activate`` returned (the batch activates once per process).
    fixed_keys : tuple of str
        Swept key paths, left alone by the preset (see :func:`prepare_scene`).

    Returns
    -------
    SceneResult

    Raises
    ------
    SceneError
        The preset makes the scene invalid.
    PipelineError
        A renderer or a metric failed; the message names the step.
    """
    options = options or RenderOptions()
    backend = backend or MitsubaBackend()
    if versions is None:
        versions = backend.activate(options.variant)
    t0 = time.perf_counter()
    effective = prepare_scene(scene, options, fixed_keys=fixed_keys)
    # refuse what would not fit in memory before allocating any of it (with a target error: the fewest
    # passes it may stop at; the reference then adds passes only while they fit, see max_reference_passes)
    require_render_memory(effective, passes=MIN_ADAPTIVE_PASSES if options.target_error is not None else None)

    timings: dict[str, float] = {}
    t = time.perf_counter()
    try:
        local = backend.render_local(effective, LOCAL_MODES)
    except (PipelineError, SceneError):
        raise
    except Exception as e:  # noqa: BLE001 - any renderer failure is reported with its step
        raise PipelineError(f"local renderer failed: {type(e).__name__}: {e}") from e
    timings["local"] = time.perf_counter() - t
    for name, img in local.items():
        timings[f"local.{name}"] = img.seconds
    t = time.perf_counter()
    try:
        ref = backend.render_reference(effective, target_error=options.target_error)
    except (PipelineError, SceneError):
        raise
    except Exception as e:  # noqa: BLE001
        raise PipelineError(f"reference renderer failed: {type(e).__name__}: {e}") from e
    timings["reference"] = time.perf_counter() - t
    for k, v in ref.timings.items():
        timings[f"reference.{k}"] = v

    layers = _assemble_layers(effective, local, ref)
    t = time.perf_counter()
    try:
        metrics, objects, maps = _measure(effective, layers, local, ref)
        layers.update(maps)
    except Exception as e:  # noqa: BLE001
        raise PipelineError(f"metrics failed: {type(e).__name__}: {e}") from e
    timings["metrics"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0

    # the plot: per-pixel noise after 2, 3, … passes (averaged over every pixel, so the estimate itself is
    # steady even with few passes); the renderer's own stopping history goes with the metadata
    convergence = _convergence_from_passes(ref)
    r = effective.render
    metadata = {
        "scene_hash": effective.digest,
        "source_hash": scene.digest,
        "source": str(scene.source),
        "description": effective.description,
        "settings": options.to_dict(),
        "render": {"spp": ref.spp or r.spp, "passes": int(ref.global_passes.shape[0]), "max_depth": r.max_depth,
                   "bounces": r.bounces, "local_spp": r.local_spp, "seed": r.seed,
                   "resolution": [effective.camera.width, effective.camera.height]},
        "backend": backend.name,
        "variant": ref.variant or versions.get("variant", ""),
        "versions": {**dict(versions), **ref.versions},
        "seeds": ref.seeds,
        "spp": str(ref.spp or r.spp),
        "timings": timings,
        "sweep": dict(sweep) if sweep else None,
        "reference_history": ref.convergence,
    }
    return SceneResult(scene=effective.name, label=label, layers=layers, metrics=metrics, objects=objects,
                       convergence=convergence, metadata=to_json(metadata))


def _assemble_layers(scene: Scene, local: Mapping[str, LocalRender], ref: ReferenceRender) -> dict[str, np.ndarray]:
    h, w = scene.camera.height, scene.camera.width
    layers: dict[str, np.ndarray] = {}
    for name in LOCAL_MODES:
        if name in local:
            layers[name] = np.asarray(local[name].total, dtype=np.float32)
    gp, dp = ref.global_passes, ref.direct_passes
    layers["direct"] = _mean(dp)
    layers["global"] = _mean(gp)
    layers["stderr_direct"] = _stderr(dp)
    layers["stderr_global"] = _stderr(gp)
    if ref.bounce_passes is not None and len(ref.bounce_passes):
        # bounce_passes are cumulative (G_k: at most k bounces); layer bounce k = G_k − G_{k−1}
        cumulative = np.asarray(ref.bounce_passes, dtype=np.float64)
        previous = np.zeros_like(cumulative[0])
        for k, passes in enumerate(cumulative):
            layers[f"bounce{k + 1}"] = _mean(passes - previous)
            layers[f"stderr_bounce{k + 1}"] = _stderr(passes - previous)
            previous = passes
    L, Lv = layers["local"], layers.get("local_shadowed", layers["local"])
    layers["gap_total"] = (layers["global"].astype(np.float64) - L).astype(np.float32)
    layers["gap_shadowing"] = (Lv.astype(np.float64) - L).astype(np.float32)
    layers["gap_light_shape"] = (layers["direct"].astype(np.float64) - Lv).astype(np.float32)
    layers["gap_indirect"] = (layers["global"].astype(np.float64) - layers["direct"]).astype(np.float32)
    if gp.shape == dp.shape:
        layers["stderr_gap_indirect"] = _stderr(gp.astype(np.float64) - dp)
    # object ids from the local renderer (the object most of a pixel's samples see: what the per-object
    # table uses); depth and world-space normal from the reference's AOVs, else from the local renderer
    base = local.get("local")
    aov = ref.aov
    object_id = base.object_id if base is not None and base.object_id is not None else aov.get("object_id")
    depth = aov.get("depth") if aov.get("depth") is not None else (base.depth if base is not None else None)
    normal = aov.get("normal") if aov.get("normal") is not None else (base.normal if base is not None else None)
    if depth is not None:
        layers["depth"] = np.nan_to_num(np.asarray(depth, dtype=np.float32).reshape(h, w), nan=0.0, posinf=0.0)
    if object_id is not None:
        layers["object_id"] = np.asarray(object_id).reshape(h, w).astype(np.uint32)
    if normal is not None:
        layers["normal"] = np.nan_to_num(np.asarray(normal, dtype=np.float32).reshape(h, w, 3))
    for name, a in layers.items():
        if a.shape[:2] != (h, w):
            raise PipelineError(f"layer {name!r} has shape {a.shape}, expected ({h}, {w}, ...)")
    return layers


def _convergence_from_passes(ref: ReferenceRender) -> list[dict]:
    """Per-pixel relative standard error after 2, 3, … passes: √(mean over pixels of stderr²) / image mean.

    Averaged over every pixel, this estimate is steady even from two passes and
    falls as 1/√spp for an unbiased renderer; the image-mean error, with only
    P − 1 degrees of freedom, jumps about and would make a poor plot.
    """
    from .reference.render import pixel_rms_rse

    gp = ref.global_passes
    return [to_json({"passes": p, "spp": p * (ref.spp or 1), "error": pixel_rms_rse(gp[:p]),
                     "measure": "pixel-rms relative standard error"}) for p in range(2, gp.shape[0] + 1)]


def _measure(scene: Scene, layers: Mapping[str, np.ndarray], local: Mapping[str, LocalRender],
             ref: ReferenceRender) -> tuple[dict, list[dict], dict[str, np.ndarray]]:
    """Gap decomposition, image metrics, significance; the per-pixel maps as extra layers."""
    metrics: dict[str, Any] = {}
    maps: dict[str, np.ndarray] = {}
    from . import metrics as m

    object_id = layers.get("object_id")
    rho_a = local["local"].ambient_reflectance if "local" in local else None
    gap, per_object = _decompose(scene, layers, ref, object_id, rho_a)
    metrics.update(gap)
    gp, dp = ref.global_passes, ref.direct_passes
    pairs = {"": ("local", gp), "local_gouraud": ("local_gouraud", gp), "local_flat": ("local_flat", gp),
             "local_shadowed|direct": ("local_shadowed", dp)}
    for suffix, (test_name, passes) in pairs.items():
        if test_name not in layers:
            continue
        test = layers[test_name]
        if passes.shape[0] >= 3:
            results = m.compute_all_with_noise(passes, test, names=LINEAR_METRICS)
        else:
            results = m.compute_all(_mean(passes), test, names=LINEAR_METRICS)
        for name, res in results.items():
            metrics[name if not suffix else f"{name}[{suffix}]"] = _metric_dict(res)
    # Mitsuba's direct illumination against its global illumination, both noisy (paired passes): what
    # a perfect local model with exact shadows and light shapes would still miss.
    if gp.shape[0] >= 3 and dp.shape == gp.shape:
        for name, res in m.compute_all_with_noise(gp, test_passes=dp, names=LINEAR_METRICS).items():
            metrics[f"{name}[direct|global]"] = _metric_dict(res)
    # The display metrics' intervals recompute them on every jackknife replicate (P + 1 evaluations).
    for name, res in m.compute_all_with_noise(gp, layers["local"], names=DISPLAY_METRICS,
                                              display=m.DisplayModel()).items():
        metrics[name] = _metric_dict(res)
        if res.map is not None:
            maps[f"map_{name}"] = np.asarray(res.map, dtype=np.float32)
    # Where each noisy component differs from 0 beyond the noise: G − L, D − Lv, and G − D (both noisy), each
    # against the standard-error layer that goes with it (for G − D, that of the paired passes' differences).
    Lv = layers.get("local_shadowed", layers["local"])
    components = {"gap_total": ("global", layers["local"], gp, "G − L"),
                  "gap_light_shape": ("direct", Lv, dp, "D − Lv"),
                  "gap_indirect": ("global", layers["direct"], gp, "G − D")}
    for name, (upper, lower, passes, what) in components.items():
        se = stderr_layer_of(name, layers)
        if se is None:
            continue
        sig = m.significance_from_standard_error(layers[upper], lower, standard_error=layers[se],
                                                 passes=passes.shape[0], alpha=SIGNIFICANCE_ALPHA)
        brighter = (layers[upper].astype(np.float64) - lower) @ m.LUMINANCE_WEIGHTS
        maps[f"significance_{name}"] = np.where(sig.significant, np.sign(brighter), 0.0).astype(np.float32)
        metrics[f"significance.{name}"] = to_json({
            "value": sig.fraction, "count": sig.count, "explained_by_noise": sig.explained_by_noise,
            "unit": f"fraction of pixels where {what} differs from 0 beyond the noise",
            "parameters": {**dict(sig.parameters), "threshold_p": sig.threshold}})
    return metrics, per_object, maps


def _metric_dict(res: Any) -> dict:
    if hasattr(res, "to_dict"):
        d = res.to_dict()
    else:
        d = {"value": float(res)}
    d.pop("name", None)
    return to_json(d)


def _decompose(scene: Scene, layers, ref: ReferenceRender, object_id, rho_a) -> tuple[dict, list[dict]]:
    """:func:`compare.metrics.decompose` → the ``gap.*`` metrics and the per-object table."""
    from .metrics import decompose
    from .metrics.display import luminance

    names = {i + 1: o.name for i, o in enumerate(scene.objects)}
    bounce = np.asarray(ref.bounce_passes) if ref.bounce_passes is not None else None
    d = decompose(local=layers["local"], local_shadowed=layers.get("local_shadowed", layers["local"]),
                  direct_passes=ref.direct_passes, global_passes=ref.global_passes, bounce_passes=bounce,
                  object_id=object_id, object_names=names, ambient_reflectance=rho_a).to_dict()
    per_object = d.pop("per_object", {}) or {}
    out: dict[str, Any] = {}
    # a black reference (lights off, camera looking away) is a valid scene; fractions of its energy are not
    undefined = {} if d.get("reference_energy", 0.0) > 0 else {"undefined": NO_REFERENCE_ENERGY}
    for key in ("gap.total", "gap.shadowing", "gap.light_shape", "gap.indirect"):
        out[key] = {**d[key], "unit": "fraction of the reference energy", **undefined}
    out["gap.bounces"] = [{**b, **undefined} for b in d.get("gap.bounces") or []]
    if d.get("gap.bounces_beyond"):
        out["gap.bounces_beyond"] = {**d["gap.bounces_beyond"], **undefined}
    fit = d.get("ambient_fit")
    if fit:
        # the scalar of the fit: the luminance of the best constant ambient radiance c
        y = [float(luminance(np.asarray(fit[k], dtype=np.float64))) for k in ("radiance", "radiance_ci_low", "radiance_ci_high")]
        out["ambient_fit"] = {"value": y[0], "ci_low": min(y[1], y[2]), "ci_high": max(y[1], y[2]),
                              "unit": "W·m⁻²·sr⁻¹ (Rec. 709 luminance of c)", **fit}
        out["ambient_fit.residual"] = {**fit["residual"], "unit": "fraction of the reference energy", **undefined}
    out["gap.relmse"] = {"value": d.get("relmse"), "parameters": {**d.get("parameters", {}),
                                                                 "reference_energy": d.get("reference_energy")}}
    objects = []
    materials = {o.name: o.material for o in scene.objects}
    for name, entry in per_object.items():
        objects.append({"name": name, "material": materials.get(name, ""), **entry})
    objects.sort(key=lambda e: e.get("id", 0))
    return to_json(out), to_json(objects)
