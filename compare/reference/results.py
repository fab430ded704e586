"""What a reference render returns: its passes, their statistics, the run's history and metadata."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .aovs import AOVs
from .statistics import mean_and_stderr

__all__ = ["ConvergenceStep", "ReferenceResult"]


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
    sky_passes : ndarray, (P, H, W, 3) float32, or None
        D_sky, the direct light of the sky alone (the ambient lights) with its
        occlusion, one image per pass with the pass's seed; the direct passes
        themselves when the sky is all that emits; None without a sky.
    base_seed : int
        The seed of the scene's sampler (``render.seed``): pass p's samples
        are where Mitsuba's sampler seeded with ``seeds[p] + base_seed`` puts
        them (:func:`compare.mitsuba.samples.sampler_seed`).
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
    sky_passes: np.ndarray | None = None
    base_seed: int = 0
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
