"""The renderers the pipeline drives: what a local render and a reference render hand over, and Mitsuba's."""

from __future__ import annotations

import importlib
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .errors import PipelineError
from .presets import MIN_ADAPTIVE_PASSES, max_reference_passes
from .scene import Scene

if TYPE_CHECKING:
    from .mitsuba.variants import VariantChoice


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
        self.choice: VariantChoice | None = None

    def activate(self, variant: str) -> dict[str, str]:
        from .mitsuba import variants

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
