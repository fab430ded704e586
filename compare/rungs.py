"""The ladder's other rungs (docs/design.md §6): renderers between local illumination and path tracing.

A rung renders the scene by one more of the lecture's algorithms (the local
renderer with reflection probes, Whitted ray tracing, radiosity) from the same
triangles, camera and sample positions as the local renderer and the
reference, in the same physical units.  Each is a :class:`Rung` in
:data:`RUNGS`; the pipeline (:func:`compare.pipeline.render_scene`) renders
every rung that applies to a scene after the reference and the local frames,
and hands what each returns (a :class:`RungRender`) to the comparison: its
layers go into the EXR, its images (:data:`compare.metrics.gap_images.RUNG_IMAGES`)
into the gap decomposition, its metadata into the scene's.

A rung lives in its own package and is named here once, by the module that
defines it (``BUILTIN``, imported only when a scene is rendered); tests add
one with :func:`register_rung`.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .errors import PipelineError, SceneError

if TYPE_CHECKING:
    from .backends import LocalRender, ReferenceRender
    from .mitsuba.samples import PassSamples
    from .scene import Scene

__all__ = ["BUILTIN", "Rung", "RungRender", "reference_pass_samples", "register_rung", "render_rungs", "rungs",
           "unregister_rung"]


@dataclass
class RungRender:
    """What one rung hands the comparison.

    ``layers``: EXR layers by their catalogue name (:mod:`compare.comparison.layers`), (H, W, 3) float32
    mean images (and their ``stderr_*`` where the rung is noisy).  ``images``: the decomposition's images
    (:data:`~compare.metrics.gap_images.RUNG_IMAGES`) by name, each one image (H, W, 3) or its passes paired
    with the reference's (P, H, W, 3: pass p at the film samples of the reference's pass p,
    :mod:`compare.mitsuba.samples`).  ``metadata``: what the scene's JSON records of it (its settings,
    iterations, residuals; plain JSON values).
    """

    layers: dict[str, np.ndarray] = field(default_factory=dict)
    images: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0


class Rung(Protocol):
    """One rung of the ladder: which scenes it renders, and how."""

    name: str

    def applies(self, scene: Scene) -> bool:
        """Whether this rung adds anything to ``scene`` (e.g. Whitted only with mirrors or glass)."""

    def render(self, scene: Scene, reference: ReferenceRender, local: Mapping[str, LocalRender]) -> RungRender:
        """Its layers and images of ``scene``, at the reference passes' own samples where it samples."""


#: The rungs of the ladder, by name → ``"module:attribute"`` of their :class:`Rung`, in the ladder's order.
BUILTIN: Mapping[str, str] = {"probes": "compare.probes.rung:RUNG", "whitted": "compare.whitted.rung:RUNG",
                              "radiosity": "compare.radiosity.rung:RUNG"}

_REGISTERED: dict[str, Rung] = {}


def register_rung(rung: Rung) -> Rung:
    """Add a rung (after the built-in ones); its name must be new."""
    if not getattr(rung, "name", ""):
        raise ValueError("a rung needs a name")
    if rung.name in BUILTIN or rung.name in _REGISTERED:
        raise ValueError(f"rung {rung.name!r} is already registered")
    _REGISTERED[rung.name] = rung
    return rung


def unregister_rung(name: str) -> None:
    """Remove a rung added by :func:`register_rung`."""
    if name not in _REGISTERED:
        raise ValueError(f"rung {name!r} is not registered (built-in rungs cannot be removed)")
    del _REGISTERED[name]


def rungs() -> Iterator[Rung]:
    """Every rung, the built-in ones first (imported here), in order."""
    for name, target in BUILTIN.items():
        module, _, attribute = target.partition(":")
        try:
            yield getattr(importlib.import_module(module), attribute)
        except (ImportError, AttributeError) as e:
            raise PipelineError(f"rung {name!r} ({target}) is not available: {e}") from e
    yield from _REGISTERED.values()


def reference_pass_samples(reference: ReferenceRender, who: str, instead: str) -> list[PassSamples] | str:
    """The reference passes' own samples, for a rung that follows them (JIT variants); or, where it cannot, why:
    a sentence for its metadata (``who`` renders nothing there, the decomposition takes ``instead``)."""
    import mitsuba as mi

    variant = str(mi.variant() or "")
    if not variant.startswith(("llvm_", "cuda_")) or not reference.seeds:
        return (f"not rendered: {who} follows the reference passes' own samples in a JIT variant only (this is "
                f"{variant or 'none'!r}{'' if reference.seeds else ', without reference seeds'}); the decomposition "
                f"takes {instead}")
    from .mitsuba.samples import PassSamples, sampler_seed

    return [PassSamples(sampler_seed(seed, reference.base_seed), reference.spp) for seed in reference.seeds]


def render_rungs(scene: Scene, reference: ReferenceRender, local: Mapping[str, LocalRender]) -> dict[str, RungRender]:
    """Every rung that applies to ``scene``, rendered; a failure names its rung."""
    out: dict[str, RungRender] = {}
    for rung in rungs():
        if not rung.applies(scene):
            continue
        start = time.perf_counter()
        try:
            result = rung.render(scene, reference, local)
        except (PipelineError, SceneError):
            raise
        except Exception as e:  # any renderer failure is reported with its rung
            raise PipelineError(f"{rung.name} renderer failed: {type(e).__name__}: {e}") from e
        result.seconds = result.seconds or time.perf_counter() - start
        out[rung.name] = result
    return out
