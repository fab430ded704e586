"""Resampling over independent passes: delete-one jackknife or seeded bootstrap.

A replicate is a re-weighting of the P passes, given by a row of pass counts:
the jackknife's P replicates leave one pass out each (counts 1, one 0); the
bootstrap's draw P passes with replacement (counts from a multinomial).  A
statistic is computed on every replicate and the spread of those values gives
its standard error and confidence interval.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_choice, check_confidence
from .results import Estimate

#: Resampling methods over passes.
RESAMPLING_METHODS = ("jackknife", "bootstrap")


@dataclass(frozen=True)
class Resampling:
    """How confidence intervals are computed from passes.

    Parameters
    ----------
    method : {"jackknife", "bootstrap"}
        ``"jackknife"``: delete-one jackknife over passes, interval
        θ̂ ± t_{P−1} · SE_jack (deterministic).  ``"bootstrap"``: ``resamples``
        bootstrap draws of the passes (seeded by ``rng_seed``), percentile
        interval.
    confidence : float
        Confidence level in (0, 1).
    resamples : int
        Number of bootstrap draws (ignored by the jackknife).
    rng_seed : int
        Seed of the bootstrap's generator (``numpy.random.default_rng``).
    """

    method: str = "jackknife"
    confidence: float = 0.95
    resamples: int = 200
    rng_seed: int = 0

    def __post_init__(self) -> None:
        check_choice("resampling method", self.method, RESAMPLING_METHODS)
        object.__setattr__(self, "confidence", check_confidence(self.confidence))
        if int(self.resamples) != self.resamples or self.resamples < 2:
            raise ValueError(f"resamples must be an integer >= 2, got {self.resamples}")
        object.__setattr__(self, "resamples", int(self.resamples))

    def counts(self, passes: int) -> np.ndarray:
        """Pass counts of every replicate, shape (R, P), int."""
        if self.method == "jackknife":
            return 1 - np.eye(passes, dtype=np.int64)
        rng = np.random.default_rng(self.rng_seed)
        return rng.multinomial(passes, np.full(passes, 1.0 / passes), size=self.resamples)

    def mean_weights(self, passes: int) -> np.ndarray:
        """Weights (R, P) such that ``weights @ x`` gives each replicate's mean of per-pass ``x``."""
        c = self.counts(passes).astype(np.float64)
        return c / c.sum(axis=1, keepdims=True)

    @overload
    def interval(self, value: float, replicates: ArrayLike) -> Estimate: ...

    @overload
    def interval(self, value: ArrayLike, replicates: ArrayLike) -> Estimate | np.ndarray: ...

    def interval(self, value: ArrayLike, replicates: ArrayLike) -> Estimate | np.ndarray:
        """Estimate(s) from the full-sample ``value`` and the replicate values.

        Parameters
        ----------
        value : float or array_like, shape (...)
            Statistic on all passes.
        replicates : array_like, shape (R, ...)
            Statistic on each replicate (rows of :meth:`counts`).

        Returns
        -------
        Estimate, or an object array of Estimates of shape (...) for array input.
        """
        value = np.asarray(value, dtype=np.float64)
        reps = np.asarray(replicates, dtype=np.float64)
        low, high, se = self.bounds(value, reps)
        if value.ndim == 0:
            return Estimate(float(value), float(low), float(high), float(se), self.confidence, self.method)
        out = np.empty(value.shape, dtype=object)
        for index in np.ndindex(value.shape):
            out[index] = Estimate(float(value[index]), float(low[index]), float(high[index]), float(se[index]),
                                  self.confidence, self.method)
        return out

    def bounds(self, value: np.ndarray, reps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(ci_low, ci_high, standard_error) arrays for ``value`` (...) and replicates (R, ...)."""
        r = reps.shape[0]
        with np.errstate(invalid="ignore"):
            if self.method == "jackknife":
                from scipy.special import stdtrit

                spread = reps - reps.mean(axis=0)
                se = np.sqrt((r - 1) / r * np.sum(spread * spread, axis=0))
                t = float(stdtrit(r - 1, 0.5 + self.confidence / 2.0))
                return value - t * se, value + t * se, se
            alpha = 1.0 - self.confidence
            low, high = np.quantile(reps, [alpha / 2.0, 1.0 - alpha / 2.0], axis=0)
            return low, high, np.std(reps, axis=0, ddof=1)

    def to_dict(self) -> dict:
        """Plain description for result parameters."""
        out = {"resampling": self.method, "confidence": self.confidence}
        if self.method == "bootstrap":
            out.update(resamples=self.resamples, rng_seed=self.rng_seed)
        return out
