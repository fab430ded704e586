"""The renderers the pipeline drives: what a local render and a reference render hand over, and Mitsuba's."""

from __future__ import annotations

import importlib
import time
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from .errors import PipelineError
from .presets import MIN_ADAPTIVE_PASSES, max_reference_passes
from .scene import Scene

if TYPE_CHECKING:
    from .mitsuba.variants import VariantChoice
    from .rungs import RungRender


@dataclass
class LocalRender:
    """What the pipeline needs of one local image.

    ``passes``: the image of each reference pass, rendered at that pass's own
    film samples (None: one deterministic image, e.g. the scalar variant's
    stratified samples); ``total`` is then their mean.  ``exact_sky`` and
    ``sky`` (with their ``*_passes``): Lx and Ls of the decomposition
    (:func:`compare.local.passes.exact_sky_images`), for the shadowed Phong
    image only.
    """

    total: np.ndarray                      # (H, W, 3) float32
    object_id: np.ndarray | None = None    # (H, W) int, 0 = background
    depth: np.ndarray | None = None        # (H, W)
    normal: np.ndarray | None = None       # (H, W, 3)
    ambient_reflectance: np.ndarray | None = None  # (H, W, 3) ρ_a
    seconds: float = 0.0
    passes: np.ndarray | None = None       # (P, H, W, 3) float32, paired with the reference's passes
    exact_sky: np.ndarray | None = None    # (H, W, 3) Lx
    sky: np.ndarray | None = None          # (H, W, 3) Ls
    exact_sky_passes: np.ndarray | None = None  # (P, H, W, 3)
    sky_passes: np.ndarray | None = None        # (P, H, W, 3)
    samples: str = "stratified"            # "reference passes": the reference's own samples


@dataclass
class ReferenceRender:
    """What the pipeline needs of the reference.

    ``sky_passes``: Ds, the direct light of the sky alone (None without a
    sky).  ``seeds``, ``spp`` and ``base_seed`` say where each pass put its
    samples (:func:`compare.mitsuba.samples.sampler_seed`), so the local side
    can take the same.
    """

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
    sky_passes: np.ndarray | None = None   # (P, H, W, 3)
    base_seed: int = 0


class Backend(Protocol):
    """The renderers the pipeline drives. :class:`MitsubaBackend` is the real one."""

    name: str

    def activate(self, variant: str) -> dict[str, str]:
        """Prepare the renderers (choose the Mitsuba variant); returns every version that matters."""

    def render_reference(self, scene: Scene, *, target_error: float | None) -> ReferenceRender:
        """The reference passes of ``scene`` with its own ``render`` settings."""

    def render_local(self, scene: Scene, modes: Mapping[str, tuple[str, bool]], *,
                     reference: ReferenceRender | None = None, paired: Collection[str] = ()) -> dict[str, LocalRender]:
        """Every local image in ``modes`` (layer name → (shading, shadows)), physical units.

        With ``reference``, at its passes' own samples where the renderer can
        (``passes`` kept for the modes in ``paired``): the pipeline renders the reference first.
        """


class MitsubaBackend:
    """The real renderers: :mod:`compare.local` and :mod:`compare.reference` (Mitsuba 3)."""

    name = "mitsuba"

    def __init__(self) -> None:
        self.choice: VariantChoice | None = None

    def activate(self, variant: str) -> dict[str, str]:
        from .mitsuba import variants

        self.choice = variants.activate(variant)
        return variants.versions(self.choice)

    def render_local(self, scene: Scene, modes: Mapping[str, tuple[str, bool]], *,
                     reference: ReferenceRender | None = None, paired: Collection[str] = ()) -> dict[str, LocalRender]:
        """The local frames at the reference passes' own samples (JIT variants), else at the local renderer's
        stratified ``render.local_spp`` samples (docs/design.md §2).

        The exact-sky images Lx and Ls go with the shadowed Phong frame (the
        decomposition's Lv), in a scene with an ambient light.
        """
        try:
            from .local import render_local_set
            from .local.lights import ambient_radiance
            from .local.passes import exact_sky_images, render_local_passes
        except ImportError as e:
            raise PipelineError(f"the local renderer (compare.local) is not available: {e}") from e
        # Lx and Ls with the shadowed Phong frame, when there is a sky (without one Lx is Lv and Ls is 0)
        sky = bool((ambient_radiance(scene) > 0).any())
        sky_modes = [name for name, mode in modes.items() if tuple(mode) == ("phong", True)] if sky else []
        start = time.perf_counter()
        if reference is not None and reference.seeds and self._jit():
            from .mitsuba.samples import PassSamples, sampler_seed

            passes = [PassSamples(sampler_seed(seed, reference.base_seed), reference.spp) for seed in reference.seeds]
            frames = render_local_passes(scene, passes, modes, paired=paired, exact_sky=sky_modes)
            seconds = (time.perf_counter() - start) / max(1, len(modes))
            return {name: LocalRender(total=f.total, object_id=np.asarray(f.object_id), depth=np.asarray(f.depth),
                                      ambient_reflectance=f.rho_a, seconds=seconds, passes=f.total_passes,
                                      exact_sky=f.exact_sky, sky=f.sky, exact_sky_passes=f.exact_sky_passes,
                                      sky_passes=f.sky_passes, samples="reference passes")
                    for name, f in frames.items()}
        shadings = tuple(dict.fromkeys(shading for shading, _ in modes.values()))
        shadows = tuple(dict.fromkeys(bool(sh) for _, sh in modes.values()))
        images = render_local_set(scene, shadings=shadings, shadows=shadows, units="physical",
                                  spp=scene.render.local_spp)
        seconds = (time.perf_counter() - start) / max(1, len(images))
        out = {}
        for name, (shading, sh) in modes.items():
            img = images[(shading, bool(sh))]
            exact = exact_sky_images(img, ambient_radiance(scene)) if name in sky_modes else None
            # the local normal is in camera space; the EXR's normal layer comes from the reference (world space)
            out[name] = LocalRender(total=np.asarray(img.total, dtype=np.float32),
                                    object_id=np.asarray(img.object_id), depth=np.asarray(img.depth),
                                    normal=None, ambient_reflectance=np.asarray(img.rho_a, dtype=np.float32),
                                    seconds=seconds,
                                    exact_sky=None if exact is None else exact[0].astype(np.float32),
                                    sky=None if exact is None else exact[1].astype(np.float32))
        return out

    def render_rungs(self, scene: Scene, reference: ReferenceRender,
                     local: Mapping[str, LocalRender]) -> dict[str, RungRender]:
        """The ladder's other rungs that apply to ``scene`` (:mod:`compare.rungs`, docs/design.md §6).

        A backend without this method renders none (the test backends); the pipeline then compares the
        local renderer and the reference alone.
        """
        from .rungs import render_rungs

        return render_rungs(scene, reference, local)

    def _jit(self) -> bool:
        """Whether the active variant can follow the reference's own samples (a JIT variant)."""
        import mitsuba as mi

        variant = self.choice.name if self.choice is not None else mi.variant()
        return bool(variant) and not str(variant).startswith("scalar")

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
            sky_passes=None if result.sky_passes is None else np.asarray(result.sky_passes, dtype=np.float32),
            base_seed=int(result.base_seed),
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
