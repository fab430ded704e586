"""The linear image metrics: MSE, RMSE, MAE, relMSE, MRSE, SMAPE, PSNR and the energy ratio.

Each has a kernel on a checked :class:`~compare.metrics.pair.Pair` (in
:data:`KERNELS`, for the registry) and a public function on two images.  The
per-value terms come from the pair's one blockwise sweep
(:meth:`~compare.metrics.pair.Pair.terms`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from . import display as _display
from ._checks import check_epsilon, check_peak
from .pair import DEFAULT_EPSILON, Pair
from .results import MetricResult

__all__ = ["KERNELS", "NO_REFERENCE_ENERGY", "energy_ratio", "energy_ratio_value", "linear_parameters", "mae",
           "mrse", "mse", "psnr", "psnr_from_mse", "relmse", "rmse", "smape"]

_LINEAR_DEFINITIONS = {
    "mse": "mean((test - reference)^2)",
    "rmse": "sqrt(mean((test - reference)^2))",
    "mae": "mean(|test - reference|)",
    "relmse": "mean((test - reference)^2 / (reference^2 + epsilon))",
    "mrse": "mean((test - reference)^2 / (reference + epsilon)^2)  (pbrt-v4 MRSE)",
    "smape": "mean(|test - reference| / (|test| + |reference| + epsilon))",
    "psnr": "10 log10(peak^2 / mse)",
    "energy_ratio": "sum(Y(test)) / sum(Y(reference)), Rec. 709 Y",
}


def linear_parameters(name: str, *, epsilon: float | None = None, peak: float | None = None) -> dict:
    """The ``parameters`` of linear metric ``name`` (its definition and the options it used)."""
    out: dict = {"domain": "linear"}
    if name in ("relmse", "mrse", "smape"):
        out["epsilon"] = DEFAULT_EPSILON if epsilon is None else epsilon
    if name == "psnr":
        out["peak"], out["unit"] = peak, "dB"
    if name == "energy_ratio":
        out["luminance_weights"] = _display.LUMINANCE_WEIGHTS.tolist()
    out["definition"] = _LINEAR_DEFINITIONS[name]
    return out


# --------------------------------------------------------------------------- kernels

def _mse(pair: Pair) -> MetricResult:
    value, per_pixel = pair.terms(("sq",))["sq"]
    return MetricResult("mse", value, per_pixel, linear_parameters("mse"))


def _rmse(pair: Pair) -> MetricResult:
    value, per_pixel = pair.terms(("sq",))["sq"]
    return MetricResult("rmse", np.sqrt(value), np.sqrt(per_pixel), linear_parameters("rmse"))


def _mae(pair: Pair) -> MetricResult:
    value, per_pixel = pair.terms(("abs",))["abs"]
    return MetricResult("mae", value, per_pixel, linear_parameters("mae"))


def _relmse(pair: Pair, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    epsilon = check_epsilon(epsilon)
    value, per_pixel = pair.terms(("rel",), epsilon)["rel"]
    return MetricResult("relmse", value, per_pixel, linear_parameters("relmse", epsilon=epsilon))


def _mrse(pair: Pair, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    epsilon = check_epsilon(epsilon)
    value, per_pixel = pair.terms(("mrse",), epsilon)["mrse"]
    return MetricResult("mrse", value, per_pixel, linear_parameters("mrse", epsilon=epsilon))


def _smape(pair: Pair, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    epsilon = check_epsilon(epsilon)
    value, per_pixel = pair.terms(("smape",), epsilon)["smape"]
    return MetricResult("smape", value, per_pixel, linear_parameters("smape", epsilon=epsilon))



def psnr_from_mse(mse: float, peak: float) -> float:
    if mse <= 0.0:
        return float("inf")
    return float(10.0 * np.log10(peak * peak / mse))


def _psnr(pair: Pair, *, peak: float) -> MetricResult:
    peak = check_peak(peak)
    return MetricResult("psnr", psnr_from_mse(pair.mse, peak), None, linear_parameters("psnr", peak=peak))


def energy_ratio_value(reference_energy: float, test_energy: float) -> float:
    if reference_energy == 0.0:
        return float("nan") if test_energy == 0.0 else float("inf")
    return test_energy / reference_energy


#: Why the energy ratio of a black reference is undefined (recorded as the result's ``undefined`` parameter).
NO_REFERENCE_ENERGY = "the reference has no energy (Σ Y = 0): a ratio to it is undefined"


def _energy_ratio(pair: Pair) -> MetricResult:
    reference_energy, test_energy = pair.terms(("energy",))["energy"]
    params = linear_parameters("energy_ratio")
    if reference_energy == 0.0:
        params["undefined"] = NO_REFERENCE_ENERGY
    return MetricResult("energy_ratio", energy_ratio_value(reference_energy, test_energy), None, params)



#: The kernels ``k(pair, **options)`` of the linear metrics, by registry name.
KERNELS: dict[str, Callable[..., MetricResult]] = {
    "mse": _mse, "rmse": _rmse, "mae": _mae, "relmse": _relmse, "mrse": _mrse, "smape": _smape, "psnr": _psnr,
    "energy_ratio": _energy_ratio,
}


# --------------------------------------------------------------------------- public functions


def mse(reference: ArrayLike, test: ArrayLike) -> MetricResult:
    """Mean squared error, mean over pixels and channels of (test − reference)².

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance [W·m⁻²·sr⁻¹], non-negative, finite.

    Returns
    -------
    MetricResult
        ``value`` in radiance²; ``map`` the per-pixel mean over channels.
    """
    return _mse(Pair(reference, test))


def rmse(reference: ArrayLike, test: ArrayLike) -> MetricResult:
    """Root mean squared error √MSE, in radiance units; map: per-pixel √(mean over channels)."""
    return _rmse(Pair(reference, test))


def mae(reference: ArrayLike, test: ArrayLike) -> MetricResult:
    """Mean absolute error, mean over pixels and channels of |test − reference|, in radiance units."""
    return _mae(Pair(reference, test))


def relmse(reference: ArrayLike, test: ArrayLike, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    """Relative MSE: mean of (test − reference)² / (reference² + ε) over pixels and channels.

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    epsilon : float
        ε > 0 in radiance² units (default 1e-2), keeps dark pixels from dominating.

    Returns
    -------
    MetricResult
        Dimensionless value; ``map`` per pixel (mean over channels).

    Notes
    -----
    The definition of Rousselle, Knaus and Zwicker (2011); see :func:`mrse` for
    pbrt-v4's variant.
    """
    return _relmse(Pair(reference, test), epsilon=epsilon)


def mrse(reference: ArrayLike, test: ArrayLike, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    """pbrt-v4's mean relative squared error: mean of (test − reference)² / (reference + ε)².

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    epsilon : float
        ε > 0 in radiance units (default 1e-2, pbrt's 0.01).
    """
    return _mrse(Pair(reference, test), epsilon=epsilon)


def smape(reference: ArrayLike, test: ArrayLike, *, epsilon: float = DEFAULT_EPSILON) -> MetricResult:
    """Symmetric mean absolute percentage error: mean of |x − r| / (|x| + |r| + ε), in [0, 1).

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    epsilon : float
        ε > 0 in radiance units (default 1e-2).
    """
    return _smape(Pair(reference, test), epsilon=epsilon)


def psnr(reference: ArrayLike, test: ArrayLike, *, peak: float) -> MetricResult:
    """Peak signal-to-noise ratio 10·log10(peak² / MSE) in dB, with an explicit peak.

    Parameters
    ----------
    reference, test : array_like, shape (..., 3)
        Linear radiance, non-negative, finite.
    peak : float
        Peak radiance (required: an HDR image has no natural peak).

    Returns
    -------
    MetricResult
        ``value`` in dB, ``inf`` for identical images; no map.
    """
    return _psnr(Pair(reference, test), peak=peak)


def energy_ratio(reference: ArrayLike, test: ArrayLike) -> MetricResult:
    """Energy ratio Σ Y(test) / Σ Y(reference), Y the Rec. 709 luminance.

    Returns
    -------
    MetricResult
        Dimensionless; 1 when the test image carries the reference's energy;
        ``nan`` when both are black, ``inf`` when only the reference is.
    """
    return _energy_ratio(Pair(reference, test))
