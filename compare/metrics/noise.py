"""Noise-aware metrics: the reference is a Monte Carlo estimate with its own error.

The reference comes as P ≥ 2 independent passes ``(P, ..., 3)``, each an
unbiased estimate of the true image; their mean is the reference r̄ and the
per-pixel standard error of that mean is s = std(passes, ddof=1) / √P.

Noise correction
    For a deterministic test image x, E[(x − r̄)²] = (x − r)² + Var(r̄), so the
    squared error of a noisy reference overstates the true one by Var(r̄) ≈ s².
    The corrected MSE is mean((x − r̄)² − s²), an unbiased estimate of the true
    MSE (it may come out slightly negative when x is the truth).  relMSE and
    MRSE are corrected the same way, term by term, with their denominators
    taken at r̄ (first order); RMSE and PSNR follow from the corrected MSE;
    the energy ratio needs no correction.  MAE and SMAPE have no unbiased
    correction: they are reported as measured and carry no verdict.

Noisy test images
    A test image may itself come as P passes (``test_passes``: Mitsuba's
    direct light against its global illumination, say).  Pass p of both is
    left out together, and the variance of x̄ − r̄ is estimated from the P
    paired differences x_p − r_p, which holds whether the two are correlated
    or not; the significance map is then a paired t-test.

Confidence intervals
    From the passes, by delete-one jackknife (default; Student-t interval with
    P − 1 degrees of freedom, deterministic) or seeded bootstrap (percentile
    interval).  The verdict "difference explained by noise" holds when the
    interval contains the value of two identical images (0; 1 for the energy
    ratio).  The linear metrics' replicates all come from one blockwise sweep
    over the passes (exact for MSE, MAE and the energy ratio; relMSE, MRSE and
    SMAPE denominators expanded to second order in the replicate's shift of
    the mean, within ≈ 2 % of the recomputed jackknife's standard error at
    10–30 % noise per pass).  The display metrics (SSIM, FLIP, ΔE) are not
    linear in the reference: each replicate recomputes them, so their
    intervals cost P (jackknife) or ``resamples`` (bootstrap) evaluations;
    they have no noise correction and no verdict.

Significance map
    See :mod:`compare.metrics.significance` (its names are importable from
    here too).

Layout: the sweeps are in :mod:`compare.metrics._noise_sweep`; this module
turns their sums into results.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_epsilon, check_passes, check_peak
from ._noise_sweep import SMOOTH, SWEPT, check_noise_inputs, difference_standard_error, replicate_values, sweep
from ._resampling import Resampling
from .display import DisplayModel
from .linear import NO_REFERENCE_ENERGY, linear_parameters, psnr_from_mse
from .pair import DEFAULT_EPSILON, Pair
from .registry import METRICS, MetricSpec, check_options, compute_on_pair, metric_spec
from .results import MetricResult
from .significance import (
    CORRECTIONS,
    NULL_DISTRIBUTIONS,
    ROUNDING_RESOLUTION,
    SignificanceMap,
    significance_from_standard_error,
    significance_map,
)

__all__ = ["CORRECTIONS", "NOISE_CORRECTABLE", "NULL_DISTRIBUTIONS", "ROUNDING_RESOLUTION", "SignificanceMap",
           "compute_all_with_noise", "compute_with_noise", "mean_and_standard_error", "noise_corrected_mse",
           "significance_from_standard_error", "significance_map"]

#: Metrics with an unbiased (or first-order) noise correction, hence a verdict.
NOISE_CORRECTABLE = ("mse", "rmse", "relmse", "mrse", "psnr", "energy_ratio")


def mean_and_standard_error(passes: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Mean of independent passes and the per-pixel standard error of that mean.

    Parameters
    ----------
    passes : array_like, shape (P, ..., 3)
        P ≥ 2 independent unbiased radiance estimates.

    Returns
    -------
    mean : numpy.ndarray, shape (..., 3)
        The reference r̄, same units as the passes.
    standard_error : numpy.ndarray, shape (..., 3)
        std over passes (ddof = 1) / √P, same units.
    """
    mean, _, se = difference_standard_error(check_passes("reference_passes", passes, convert=False), None, False)
    return mean, se


def compute_all_with_noise(reference_passes: ArrayLike, test: ArrayLike | None = None, *,
                           test_passes: ArrayLike | None = None, names: Iterable[str] | None = None,
                           confidence: float = 0.95, resampling: str = "jackknife", resamples: int = 200,
                           rng_seed: int = 0, noise_corrected: bool = True,
                           **options: Any) -> dict[str, MetricResult]:
    """Metrics of a test image against a noisy reference, with confidence intervals.

    Parameters
    ----------
    reference_passes : array_like, shape (P, ..., 3)
        P ≥ 2 independent passes of the reference (P ≥ 3 for the jackknife of
        noise-corrected metrics), linear radiance.
    test : array_like, shape (..., 3)
        Deterministic test image (e.g. the local renderer's), linear radiance.
    test_passes : array_like, shape (P, ..., 3), optional
        Instead of ``test``: P passes of a noisy test image (e.g. Mitsuba's
        direct illumination against its global illumination), the same P as
        the reference.  Pass p of both is left out together, and the noise
        correction subtracts the variance of x̄ − r̄ estimated from the paired
        differences, so the two may be correlated or independent.
    names : iterable of str, optional
        Metrics to compute (default: all linear metrics, PSNR only when
        ``peak`` is given).  Display metrics (SSIM, FLIP, ΔE) are computed
        only when named: their intervals recompute them on every replicate
        (as for a registered linear metric without a one-sweep formula).
    confidence : float
        Confidence level of the intervals.
    resampling : {"jackknife", "bootstrap"}
        Interval method over passes (see module notes).
    resamples : int
        Bootstrap draws (the jackknife uses P replicates).
    rng_seed : int
        Seed of the bootstrap.
    noise_corrected : bool
        Subtract the variance of the difference from squared errors
        (metrics in :data:`NOISE_CORRECTABLE`).
    **options
        The selected metrics' options, as for :func:`~compare.metrics.compute_all`:
        ``epsilon`` (relMSE, MRSE, SMAPE), ``peak`` (PSNR), ``display``
        (a :class:`~compare.metrics.DisplayModel`, for the display metrics), …
        An option that no selected metric takes is an error.

    Returns
    -------
    dict of str to MetricResult
        Each with ``ci_low``, ``ci_high`` and ``explained_by_noise`` (None for
        MAE, SMAPE and the display metrics, which have no noise correction);
        ``parameters`` record the correction, the uncorrected value, the
        number of passes and the resampling.

    Notes
    -----
    For the linear metrics, one sweep over blocks of pixels gives every value
    and every replicate: the squared-error terms (d² − v)·h(r̄) are expanded to
    second order in the replicates' shifts of the means (exact for MSE), |d|
    is evaluated exactly per replicate, the energy ratio from per-pass sums.
    Denominators are taken at r̄ (first order) as in the module notes.
    """
    rs = Resampling(resampling, confidence, resamples, rng_seed)
    if names is None:
        specs = [s for s in METRICS.values()
                 if s.domain == "linear" and all(k in options for k in s.required_options)]
    else:
        specs = [metric_spec(n) for n in names]
    names = [s.name for s in specs]
    check_options(specs, options)
    swept = [s.name for s in specs if s.name in SWEPT]
    recomputed = [s for s in specs if s.name not in SWEPT]
    peak = check_peak(options["peak"]) if "psnr" in swept else None
    epsilon = check_epsilon(options.get("epsilon", DEFAULT_EPSILON))
    display = options.get("display", DisplayModel())
    if not isinstance(display, DisplayModel):
        raise TypeError(f"display must be a DisplayModel, got {type(display).__name__}")

    passes, tst, noisy_test = check_noise_inputs(reference_passes, test, test_passes)
    n_passes = passes.shape[0]
    corrected = bool(noise_corrected)
    if rs.method == "jackknife" and corrected and n_passes < 3 and swept:
        raise ValueError("a jackknife interval of a noise-corrected metric needs at least 3 passes "
                         f"(the variance of P − 1 passes), got {n_passes}")
    counts = rs.counts(n_passes).astype(np.float64)
    base_parameters = {"passes": n_passes, "noise_corrected": corrected, "test": "passes" if noisy_test else
                       "deterministic", **rs.to_dict()}
    own = {**options, "display": display}
    own = {k: v for k, v in own.items() if any(k in s.options for s in recomputed)}
    results = _recomputed_with_noise(passes, tst, noisy_test, recomputed, own, rs, counts, base_parameters)
    if swept:
        results.update(_linear_with_noise(passes, tst, noisy_test, swept, rs, counts, corrected, epsilon,
                                          peak, base_parameters))
    return {n: results[n] for n in names}


def _recomputed_with_noise(passes: np.ndarray, tst: np.ndarray, noisy_test: bool, specs: list[MetricSpec],
                           options: dict, rs: Resampling, counts: np.ndarray,
                           base_parameters: dict) -> dict[str, MetricResult]:
    """Metrics of the pass means, with intervals from the metric recomputed on every replicate.

    SSIM, FLIP and ΔE are not linear in the reference: each replicate (P for
    the jackknife, ``resamples`` for the bootstrap) costs a full evaluation,
    the test image's conversions shared.  No noise correction exists for them
    (noise raises FLIP and ΔE and lowers SSIM), so they carry no verdict.
    The same holds for a registered linear metric without a one-sweep formula.
    """
    if not specs:
        return {}
    names = [s.name for s in specs]

    def mean(weights: np.ndarray, stack: np.ndarray) -> np.ndarray:
        return np.tensordot(weights, stack, axes=1)

    uniform = np.full(passes.shape[0], 1.0 / passes.shape[0])
    test_mean = mean(uniform, tst) if noisy_test else np.asarray(tst, dtype=np.float64)
    pair = Pair(mean(uniform, passes), test_mean, checked=True)
    full = compute_on_pair(pair, specs, options)
    weights = counts / counts.sum(axis=1, keepdims=True)
    reps: dict[str, list[float]] = {n: [] for n in names}
    for w in weights:
        rep_pair = (Pair(mean(w, passes), mean(w, tst), checked=True) if noisy_test
                    else pair.with_reference(mean(w, passes)))
        for n, r in compute_on_pair(rep_pair, specs, options).items():
            reps[n].append(r.value)
    out = {}
    for n in names:
        low, high, se = rs.bounds(np.asarray(full[n].value), np.asarray(reps[n]))
        params = {**full[n].parameters, **base_parameters, "noise_corrected": False,
                  "standard_error": float(se), "uncorrected_value": full[n].value}
        out[n] = MetricResult(n, full[n].value, full[n].map, params, float(low), float(high), None)
    return out


def _linear_with_noise(passes: np.ndarray, tst: np.ndarray, noisy_test: bool, names: list[str], rs: Resampling,
                       counts: np.ndarray, corrected: bool, epsilon: float, peak: float | None,
                       base_parameters: dict) -> dict[str, MetricResult]:
    """The linear metrics of :data:`~compare.metrics._noise_sweep.SWEPT`, every replicate from one sweep."""
    full = rs.method != "jackknife"
    sw = sweep(passes, tst, noisy_test, counts / counts.sum(axis=1, keepdims=True), full, epsilon, corrected)
    values, reps = replicate_values(sw, counts, full, corrected)
    uncorrected = {n: sw.point[n] / sw.values for n in SMOOTH}
    results: dict[str, MetricResult] = {}
    bounds = {k: rs.bounds(np.asarray(values[k]), np.asarray(reps[k])) for k in values}
    for name in names:
        spec = METRICS[name]
        params = linear_parameters(name, epsilon=epsilon, peak=peak)
        params.update(base_parameters)
        correctable = corrected and name in NOISE_CORRECTABLE
        params["noise_corrected"] = correctable
        if name in ("mse", "rmse", "psnr"):
            mse_value = values["mse"]
            low, high, se = bounds["mse"]
            params["mse_standard_error"] = float(se)
            plain_mse = uncorrected["mse"]
            if name == "mse":
                value, ci, plain = mse_value, (float(low), float(high)), plain_mse
                map_ = sw.maps["mse"]
            elif name == "rmse":
                value = float(np.sqrt(max(mse_value, 0.0)))
                ci = (float(np.sqrt(max(float(low), 0.0))), float(np.sqrt(max(float(high), 0.0))))
                plain, map_ = float(np.sqrt(plain_mse)), np.sqrt(np.maximum(sw.maps["mse"], 0.0))
            else:
                assert peak is not None  # checked when PSNR is asked for
                value = psnr_from_mse(mse_value, peak)
                ci = (psnr_from_mse(float(high), peak), psnr_from_mse(float(low), peak))
                plain, map_ = psnr_from_mse(plain_mse, peak), None
        else:
            low, high, se = bounds[name]
            value, ci = values[name], (float(low), float(high))
            params["standard_error"] = float(se)
            plain = uncorrected.get(name, value)
            map_ = sw.maps.get(name)
        params["uncorrected_value"] = float(plain)
        verdict = None
        if name == "energy_ratio" and not np.isfinite(value):  # only a black reference makes it so
            params["undefined"] = NO_REFERENCE_ENERGY
        elif correctable or name == "energy_ratio":
            verdict = bool(ci[0] <= spec.identical_value <= ci[1])
        results[name] = MetricResult(name, float(value), map_, params, ci[0], ci[1], verdict)
    return results




def compute_with_noise(name: str, reference_passes: ArrayLike, test: ArrayLike | None = None, *,
                       test_passes: ArrayLike | None = None, confidence: float = 0.95,
                       resampling: str = "jackknife", resamples: int = 200, rng_seed: int = 0,
                       noise_corrected: bool = True, **options: object) -> MetricResult:
    """One linear metric against a noisy reference, with its confidence interval.

    See :func:`compute_all_with_noise` for the parameters; ``name`` is a linear
    metric of :data:`~compare.metrics.METRICS`.
    """
    name = metric_spec(name).name
    return compute_all_with_noise(reference_passes, test, test_passes=test_passes, names=[name],
                                  confidence=confidence, resampling=resampling, resamples=resamples,
                                  rng_seed=rng_seed, noise_corrected=noise_corrected, **options)[name]


def noise_corrected_mse(reference_passes: ArrayLike, test: ArrayLike, *, confidence: float = 0.95,
                        resampling: str = "jackknife", resamples: int = 200,
                        rng_seed: int = 0) -> MetricResult:
    """MSE with the reference's variance of the mean subtracted, with its confidence interval.

    E[(x − r̄)²] = (x − r)² + Var(r̄): the returned value mean((x − r̄)² − s²) is an
    unbiased estimate of the MSE against the noise-free reference.

    Parameters
    ----------
    reference_passes : array_like, shape (P, ..., 3)
        Independent passes of the reference, P ≥ 3 for the jackknife.
    test : array_like, shape (..., 3)
        Deterministic test image.

    Returns
    -------
    MetricResult
        ``value`` [radiance²], ``ci_low``/``ci_high``, ``explained_by_noise``;
        ``parameters["uncorrected_value"]`` is the plain MSE against r̄.
    """
    return compute_with_noise("mse", reference_passes, test, confidence=confidence, resampling=resampling,
                              resamples=resamples, rng_seed=rng_seed)
