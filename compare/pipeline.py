"""Render and measure one scene point: the renderers, then the comparison, into a :class:`SceneResult`.

:func:`render_scene` runs, for one validated scene (one sweep point), the
reference (:mod:`compare.reference`, Mitsuba 3): independent passes of global,
direct, per-bounce and sky-only direct illumination with the AOVs; the local
renderer (:mod:`compare.local`) in physical units with flat, Gouraud and Phong
shading, each without and with shadow rays, at each reference pass's own
samples (docs/design.md §2); and the comparison
(:mod:`compare.comparison`): the layers, the gap decomposition and the image
metrics. The batch runner (:mod:`compare.batch`) and the report
(:mod:`compare.report`) only ever see a :class:`~compare.comparison.SceneResult`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from .backends import Backend, MitsubaBackend
from .comparison import LOCAL_MODES, PAIRED_MODES, SceneResult, assemble_layers, convergence_from_passes, measure
from .errors import PipelineError, SceneError
from .jsonable import plain
from .limits import require_render_memory
from .presets import MIN_ADAPTIVE_PASSES, RenderOptions, prepare_scene
from .reference.statistics import stderr_bits
from .scene import Scene


def _local_samples(local: Mapping[str, Any]) -> str:
    """Which samples the local frames took: ``"reference passes"`` (each pass's own, paired) or
    ``"stratified"`` (the local renderer's own ``render.local_spp``, e.g. in the scalar variant)."""
    kinds = {getattr(img, "samples", "stratified") for img in local.values()}
    return kinds.pop() if len(kinds) == 1 else "mixed"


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
    # the reference first: the local frames then take its passes' own samples (docs/design.md §2)
    t = time.perf_counter()
    try:
        ref = backend.render_reference(effective, target_error=options.target_error)
    except (PipelineError, SceneError):
        raise
    except Exception as e:  # any renderer failure is reported with its step
        raise PipelineError(f"reference renderer failed: {type(e).__name__}: {e}") from e
    timings["reference"] = time.perf_counter() - t
    for k, v in ref.timings.items():
        timings[f"reference.{k}"] = v
    t = time.perf_counter()
    try:
        local = backend.render_local(effective, LOCAL_MODES, reference=ref, paired=PAIRED_MODES)
    except (PipelineError, SceneError):
        raise
    except Exception as e:
        raise PipelineError(f"local renderer failed: {type(e).__name__}: {e}") from e
    timings["local"] = time.perf_counter() - t
    for name, img in local.items():
        timings[f"local.{name}"] = img.seconds
    # the ladder's other rungs (docs/design.md §6), at the same samples; a backend may render none
    render_rungs = getattr(backend, "render_rungs", None)
    rungs = render_rungs(effective, ref, local) if render_rungs is not None else {}
    for name, rung in rungs.items():
        timings[f"rung.{name}"] = rung.seconds

    layers = assemble_layers(effective, local, ref, rungs)
    t = time.perf_counter()
    try:
        metrics, objects, maps = measure(effective, layers, local, ref, rungs)
        layers.update(maps)
    except Exception as e:
        raise PipelineError(f"metrics failed: {type(e).__name__}: {e}") from e
    timings["metrics"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0

    # the plot: per-pixel noise after 2, 3, … passes (averaged over every pixel, so the estimate itself is
    # steady even with few passes); the renderer's own stopping history goes with the metadata
    convergence = convergence_from_passes(ref)
    r = effective.render
    metadata = {
        "scene_hash": effective.digest,
        "source_hash": scene.digest,
        "source": str(scene.source),
        "description": effective.description,
        "settings": options.to_dict(),
        "render": {"spp": ref.spp or r.spp, "passes": int(ref.global_passes.shape[0]), "max_depth": r.max_depth,
                   "bounces": r.bounces, "local_spp": r.local_spp, "seed": r.seed,
                   "local_samples": _local_samples(local),
                   # the stderr_* layers' precision (compare.reference.statistics.stored_stderr: rounded up)
                   "stderr_mantissa_bits": stderr_bits(int(ref.global_passes.shape[0])),
                   "resolution": [effective.camera.width, effective.camera.height]},
        "backend": backend.name,
        "variant": ref.variant or versions.get("variant", ""),
        "versions": {**dict(versions), **ref.versions},
        "seeds": ref.seeds,
        "spp": str(ref.spp or r.spp),
        "timings": timings,
        "sweep": dict(sweep) if sweep else None,
        "reference_history": ref.convergence,
        "rungs": {name: rung.metadata for name, rung in rungs.items()},
    }
    return SceneResult(scene=effective.name, label=label, layers=layers, metrics=metrics, objects=objects,
                       convergence=convergence, metadata=plain(metadata, finite=True))
