"""What a metric returns: its value, its per-pixel map, and the parameters that produced it."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..jsonable import plain


def freeze(parameters: Mapping[str, Any] | None) -> Mapping[str, Any]:
    """A read-only copy of ``parameters`` (empty for None), for the ``parameters`` of a frozen result."""
    return MappingProxyType(dict(parameters or {}))


@dataclass(frozen=True)
class MetricResult:
    """The result of one metric on one reference/test pair.

    Parameters
    ----------
    name : str
        Registry name of the metric (``"mse"``, ``"flip_hdr"``, …).
    value : float
        The metric's value (float64), in the unit given by its registry entry.
    map : numpy.ndarray or None
        Per-pixel contribution, shape ``image.shape[:-1]`` (channels reduced), or
        None for metrics without one (PSNR, energy ratio).
    parameters : Mapping
        Every option used, including the display model for display metrics;
        read-only.
    ci_low, ci_high : float or None
        Confidence interval of ``value`` when computed from reference passes
        (:mod:`compare.metrics.noise`); None otherwise.
    explained_by_noise : bool or None
        For noise-aware results: True when the confidence interval contains the
        value of two identical images (0 for errors, 1 for the energy ratio), i.e.
        the measured difference is explained by the reference's noise.  None
        when no interval was computed or the metric has no unbiased noise
        correction (MAE, SMAPE).
    """

    name: str
    value: float
    map: np.ndarray | None = None
    parameters: Mapping[str, Any] = field(default_factory=dict)
    ci_low: float | None = None
    ci_high: float | None = None
    explained_by_noise: bool | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", float(self.value))
        object.__setattr__(self, "parameters", freeze(self.parameters))
        if self.map is not None:
            m = np.asarray(self.map, dtype=np.float64)
            m.setflags(write=False)
            object.__setattr__(self, "map", m)
        for key in ("ci_low", "ci_high"):
            v = getattr(self, key)
            if v is not None:
                object.__setattr__(self, key, float(v))

    def to_dict(self) -> dict:
        """Plain values (no map) for JSON: name, value, CI, verdict and parameters."""
        out = {"name": self.name, "value": self.value}
        if self.ci_low is not None:
            out["ci_low"] = self.ci_low
            out["ci_high"] = self.ci_high
        if self.explained_by_noise is not None:
            out["explained_by_noise"] = bool(self.explained_by_noise)
        out["parameters"] = plain(dict(self.parameters))
        return out


@dataclass(frozen=True)
class Estimate:
    """A scalar estimated from independent passes, with its confidence interval.

    Parameters
    ----------
    value : float
        Point estimate from all passes.
    ci_low, ci_high : float
        Bounds of the ``confidence`` interval.
    standard_error : float
        Standard error of ``value`` (jackknife or bootstrap over passes).
    confidence : float
        Confidence level of the interval, in (0, 1).
    method : str
        ``"jackknife"`` (Student-t interval with P − 1 degrees of freedom) or
        ``"bootstrap"`` (percentile interval).
    """

    value: float
    ci_low: float
    ci_high: float
    standard_error: float
    confidence: float
    method: str

    def __post_init__(self) -> None:
        for key in ("value", "ci_low", "ci_high", "standard_error", "confidence"):
            object.__setattr__(self, key, float(getattr(self, key)))

    def contains(self, x: float) -> bool:
        """True when ``x`` lies in the closed interval [ci_low, ci_high]."""
        return bool(self.ci_low <= x <= self.ci_high)

    @property
    def explained_by_noise(self) -> bool:
        """True when the interval contains 0: the quantity is not distinguishable from zero."""
        return self.contains(0.0)

    def to_dict(self) -> dict:
        """``{"value", "ci_low", "ci_high", "standard_error", "explained_by_noise"}`` as plain floats/bools."""
        return {
            "value": self.value,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "standard_error": self.standard_error,
            "explained_by_noise": bool(self.explained_by_noise) if not math.isnan(self.value) else None,
        }

