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

Confidence intervals
    From the passes, by delete-one jackknife (default; Student-t interval with
    P − 1 degrees of freedom, deterministic) or seeded bootstrap (percentile
    interval).  The verdict "difference explained by noise" holds when the
    interval contains the value of two identical images (0; 1 for the energy
    ratio).

Significance map
    Per pixel and channel, z = |x − r̄| / s; two-sided p-values from Student's t
    with P − 1 degrees of freedom (s is itself estimated from P passes; pass
    ``null_distribution="normal"`` for the plain z-test), corrected for the
    3·N tests by Benjamini–Hochberg (default: controls the expected share of
    false discoveries among flagged pixels, and the chance of any false flag
    when nothing differs) or Šidák (controls the chance of any false flag,
    as in Mitsuba's own image tests).  A pixel is flagged when any of its
    channels is.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from . import images as _images
from ._checks import check_channels, check_choice, check_passes, check_values
from ._resampling import Resampling
from .display import luminance
from .registry import METRICS, metric_spec
from .results import MetricResult, _freeze

#: Metrics with an unbiased (or first-order) noise correction, hence a verdict.
NOISE_CORRECTABLE = ("mse", "rmse", "relmse", "mrse", "psnr", "energy_ratio")

#: Multiple-comparison corrections of :func:`significance_map`.
CORRECTIONS = ("fdr_bh", "sidak", "none")

#: Null distributions of the per-pixel statistic.
NULL_DISTRIBUTIONS = ("t", "normal")


def mean_and_standard_error(passes) -> tuple[np.ndarray, np.ndarray]:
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
    p = check_passes("reference_passes", passes)
    mean = p.mean(axis=0)
    return mean, np.sqrt(_variance_of_mean(p, mean))


def _variance_of_mean(passes: np.ndarray, mean: np.ndarray) -> np.ndarray:
    n = passes.shape[0]
    acc = np.zeros_like(mean)
    for q in range(n):
        dev = passes[q] - mean
        acc += dev * dev
    return acc / (n * (n - 1))


def _check_inputs(reference_passes, test) -> tuple[np.ndarray, np.ndarray]:
    tst = check_channels("test", test)
    passes = check_passes("reference_passes", reference_passes, image_shape=tst.shape)
    return passes, check_values("test", tst)


# --------------------------------------------------------------------------- replicated linear values


class _Linear:
    """Scalar linear metrics of (reference r, variance of r̄, test x), shared intermediates."""

    def __init__(self, test: np.ndarray, test_energy: float, options: Mapping[str, Any]):
        self.test = test
        self.test_energy = test_energy
        self.epsilon = float(options.get("epsilon", _images.DEFAULT_EPSILON))

    def values(self, names, reference: np.ndarray, variance: np.ndarray | None) -> dict[str, float]:
        d = self.test - reference
        sq = d * d
        if variance is not None:
            sq = sq - variance
        out: dict[str, float] = {}
        if {"mse", "rmse", "psnr"} & set(names):
            out["mse"] = float(sq.mean())
        if "relmse" in names:
            out["relmse"] = float((sq / (reference * reference + self.epsilon)).mean())
        if "mrse" in names:
            den = reference + self.epsilon
            out["mrse"] = float((sq / (den * den)).mean())
        if "mae" in names:
            out["mae"] = float(np.abs(d).mean())
        if "smape" in names:
            out["smape"] = float((np.abs(d) / (self.test + reference + self.epsilon)).mean())
        if "energy_ratio" in names:
            out["energy_ratio"] = _images._energy_ratio_value(float(luminance(reference).sum()), self.test_energy)
        return out


def _replicates(passes: np.ndarray, mean: np.ndarray, resampling: Resampling, corrected: bool):
    """Yield (replicate mean, replicate variance of the mean or None) for every replicate."""
    n = passes.shape[0]
    if resampling.method == "jackknife":
        if corrected and n < 3:
            raise ValueError("a jackknife interval of a noise-corrected metric needs at least 3 passes "
                             f"(the variance of P − 1 passes), got {n}")
        sum_sq = np.zeros_like(mean) if corrected else None
        if corrected:
            for q in range(n):
                dev = passes[q] - mean
                sum_sq += dev * dev
        for q in range(n):
            dev = passes[q] - mean
            ref = mean - dev / (n - 1)
            var = None
            if corrected:
                # Σ over the other passes of (x − their mean)² = Σ dev² − dev_q² · P/(P − 1).
                var = (sum_sq - dev * dev * (n / (n - 1))) / ((n - 2) * (n - 1))
            yield ref, var
        return
    for counts in resampling.counts(n):
        w = counts.astype(np.float64)
        k = w.sum()
        ref = np.tensordot(w / k, passes, axes=1)
        var = None
        if corrected:
            acc = np.zeros_like(mean)
            for q in np.flatnonzero(counts):
                dev = passes[q] - ref
                acc += w[q] * dev * dev
            var = acc / ((k - 1) * k)
        yield ref, var


def compute_all_with_noise(reference_passes, test, *, names: Iterable[str] | None = None,
                           confidence: float = 0.95, resampling: str = "jackknife", resamples: int = 200,
                           rng_seed: int = 0, noise_corrected: bool = True,
                           **options) -> dict[str, MetricResult]:
    """Linear metrics of a test image against a noisy reference, with confidence intervals.

    Parameters
    ----------
    reference_passes : array_like, shape (P, ..., 3)
        P ≥ 2 independent passes of the reference (P ≥ 3 for the jackknife of
        noise-corrected metrics), linear radiance.
    test : array_like, shape (..., 3)
        Deterministic test image (e.g. the local renderer's), linear radiance.
    names : iterable of str, optional
        Linear metrics to compute (default: all linear metrics; PSNR only when
        ``peak`` is given).
    confidence : float
        Confidence level of the intervals.
    resampling : {"jackknife", "bootstrap"}
        Interval method over passes (see module notes).
    resamples : int
        Bootstrap draws (the jackknife uses P replicates).
    rng_seed : int
        Seed of the bootstrap.
    noise_corrected : bool
        Subtract the reference's variance of the mean from squared errors
        (metrics in :data:`NOISE_CORRECTABLE`).
    **options
        ``epsilon`` (relMSE, MRSE, SMAPE), ``peak`` (PSNR).

    Returns
    -------
    dict of str to MetricResult
        Each with ``ci_low``, ``ci_high`` and ``explained_by_noise``;
        ``parameters`` record the correction, the uncorrected value, the
        number of passes and the resampling.
    """
    rs = Resampling(resampling, confidence, resamples, rng_seed)
    linear = [n for n, s in METRICS.items() if s.domain == "linear"]
    if names is None:
        names = [n for n in linear if n != "psnr" or "peak" in options]
    names = [metric_spec(n).name for n in names]
    for n in names:
        if METRICS[n].domain != "linear":
            raise ValueError(f"noise-aware intervals are for linear metrics; {n!r} is a display metric; "
                             f"valid: {', '.join(linear)}")
    unknown = [k for k in options if k not in ("epsilon", "peak")]
    if unknown:
        raise TypeError(f"unknown option {unknown[0]!r}; valid options: epsilon, peak")
    if "psnr" in names and "peak" not in options:
        raise TypeError("metric 'psnr' needs option 'peak'")
    peak = _images._check_peak(options["peak"]) if "psnr" in names else None
    if "epsilon" in options:
        _images._check_epsilon(options["epsilon"])

    passes, tst = _check_inputs(reference_passes, test)
    mean = passes.mean(axis=0)
    corrected = bool(noise_corrected)
    variance = _variance_of_mean(passes, mean) if corrected else None
    linear_values = _Linear(tst, float(luminance(tst).sum()), options)
    value_names = set(names)
    full = linear_values.values(value_names, mean, variance)
    reps: dict[str, list[float]] = {k: [] for k in full}
    for ref, var in _replicates(passes, mean, rs, corrected):
        for k, v in linear_values.values(value_names, ref, var).items():
            reps[k].append(v)

    pair = _images.Pair(mean, tst, checked=True)
    base_parameters = {"passes": passes.shape[0], "noise_corrected": corrected, **rs.to_dict()}
    results: dict[str, MetricResult] = {}
    bounds = {k: rs.bounds(np.asarray(full[k]), np.asarray(reps[k])) for k in full}
    for name in names:
        spec = METRICS[name]
        own = {k: v for k, v in options.items() if k in spec.options}
        plain = spec.kernel(pair, **own)
        params = dict(plain.parameters)
        params.update(base_parameters)
        correctable = corrected and name in NOISE_CORRECTABLE
        params["noise_corrected"] = correctable
        params["uncorrected_value"] = plain.value
        value, map_ = plain.value, plain.map
        if name in ("mse", "rmse", "psnr"):
            mse_value = full["mse"]
            low, high, se = bounds["mse"]
            params["mse_standard_error"] = float(se)
            if name == "mse":
                value, ci = mse_value, (float(low), float(high))
            elif name == "rmse":
                value = float(np.sqrt(max(mse_value, 0.0)))
                ci = (float(np.sqrt(max(low, 0.0))), float(np.sqrt(max(high, 0.0))))
            else:
                value = _images._psnr_from_mse(mse_value, peak)
                ci = (_images._psnr_from_mse(float(high), peak), _images._psnr_from_mse(float(low), peak))
        else:
            low, high, se = bounds[name]
            value, ci = full[name], (float(low), float(high))
            params["standard_error"] = float(se)
        if correctable and name in ("mse", "rmse", "relmse", "mrse"):
            sq = pair.squared - variance
            if name == "relmse":
                sq = sq / (pair.reference_squared + linear_values.epsilon)
            elif name == "mrse":
                sq = sq / (pair.reference + linear_values.epsilon) ** 2
            map_ = sq.mean(axis=-1)
            if name == "rmse":
                map_ = np.sqrt(np.maximum(map_, 0.0))
        verdict = None
        if correctable or name == "energy_ratio":
            verdict = bool(ci[0] <= spec.identical_value <= ci[1])
        results[name] = MetricResult(name, value, map_, params, ci[0], ci[1], verdict)
    return results


def compute_with_noise(name: str, reference_passes, test, *, confidence: float = 0.95,
                       resampling: str = "jackknife", resamples: int = 200, rng_seed: int = 0,
                       noise_corrected: bool = True, **options) -> MetricResult:
    """One linear metric against a noisy reference, with its confidence interval.

    See :func:`compute_all_with_noise` for the parameters; ``name`` is a linear
    metric of :data:`~compare.metrics.METRICS`.
    """
    name = metric_spec(name).name
    return compute_all_with_noise(reference_passes, test, names=[name], confidence=confidence,
                                  resampling=resampling, resamples=resamples, rng_seed=rng_seed,
                                  noise_corrected=noise_corrected, **options)[name]


def noise_corrected_mse(reference_passes, test, *, confidence: float = 0.95, resampling: str = "jackknife",
                        resamples: int = 200, rng_seed: int = 0) -> MetricResult:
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


# --------------------------------------------------------------------------- significance


@dataclass(frozen=True)
class SignificanceMap:
    """Where the test image differs from a noisy reference beyond its noise.

    Attributes
    ----------
    significant : numpy.ndarray of bool, shape (...)
        Pixels where at least one channel's difference is significant after the
        multiple-comparison correction.
    z : numpy.ndarray, shape (...)
        Largest |x − r̄| / s over the channels (inf where s = 0 and x ≠ r̄).
    threshold : float
        Uncorrected two-sided p-value at or below which a test was flagged
        (−1 when none can be).
    count : int
        Number of flagged pixels.
    fraction : float
        ``count`` / number of pixels.
    parameters : Mapping
        alpha, correction, null distribution, degrees of freedom, number of tests.
    """

    significant: np.ndarray
    z: np.ndarray
    threshold: float
    count: int
    fraction: float
    parameters: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", _freeze(self.parameters))
        for key in ("significant", "z"):
            getattr(self, key).setflags(write=False)

    @property
    def p_value(self) -> np.ndarray:
        """Smallest uncorrected two-sided p-value over the channels, per pixel (computed on access)."""
        return _two_sided_p(self.z, self.parameters["degrees_of_freedom"])

    @property
    def explained_by_noise(self) -> bool:
        """True when no pixel differs significantly."""
        return self.count == 0


def _two_sided_p(z: np.ndarray, degrees_of_freedom: int | None) -> np.ndarray:
    from scipy import special

    if degrees_of_freedom is None:
        return 2.0 * special.ndtr(-z)
    return 2.0 * special.stdtr(degrees_of_freedom, -z)


def _critical_z(alpha: float, degrees_of_freedom: int | None) -> float:
    """|z| at which the two-sided p-value equals ``alpha``."""
    from scipy import special

    if degrees_of_freedom is None:
        return float(-special.ndtri(alpha / 2.0))
    return float(-special.stdtrit(degrees_of_freedom, alpha / 2.0))


def _bh_threshold(p: np.ndarray, alpha: float, m: int) -> float:
    """Benjamini–Hochberg over m tests, given (at least) every p-value ≤ α.

    Returns the largest p_(k) with p_(k) ≤ k·α/m, or −1 when there is none.
    Every such p_(k) is ≤ α, and the ranks of the p-values ≤ α among
    themselves are their ranks among all m, so the others are not needed.
    """
    candidates = np.sort(p[p <= alpha])
    if candidates.size == 0:
        return -1.0
    k = np.arange(1, candidates.size + 1)
    ok = np.flatnonzero(candidates <= k * (alpha / m))
    return float(candidates[ok[-1]]) if ok.size else -1.0


def significance_map(reference_passes, test, *, alpha: float = 0.05, correction: str = "fdr_bh",
                     null_distribution: str = "t") -> SignificanceMap:
    """Per-pixel test of |test − reference| against the reference's standard error.

    Parameters
    ----------
    reference_passes : array_like, shape (P, ..., 3)
        P ≥ 2 independent passes of the reference, linear radiance.
    test : array_like, shape (..., 3)
        Deterministic test image, linear radiance.
    alpha : float
        Level of the family of tests (false discovery rate for ``"fdr_bh"``,
        family-wise error rate for ``"sidak"``, per test for ``"none"``), in (0, 1).
    correction : {"fdr_bh", "sidak", "none"}
        Multiple-comparison correction over the 3·N pixel-channel tests;
        default Benjamini–Hochberg.
    null_distribution : {"t", "normal"}
        Distribution of z under "no difference": Student's t with P − 1
        degrees of freedom (default, since s is estimated from the passes) or
        the standard normal (the classic z-test, right for many passes).

    Returns
    -------
    SignificanceMap
    """
    check_choice("null distribution", null_distribution, NULL_DISTRIBUTIONS)
    passes, tst = _check_inputs(reference_passes, test)
    n = passes.shape[0]
    mean = passes.mean(axis=0)
    se = np.sqrt(_variance_of_mean(passes, mean))
    return _significance(mean, se, tst, n - 1 if null_distribution == "t" else None, n, alpha, correction)


def significance_from_standard_error(reference, test, *, standard_error, passes: int | None = None,
                                     alpha: float = 0.05, correction: str = "fdr_bh") -> SignificanceMap:
    """:func:`significance_map` from a reference mean and its standard error (e.g. read back from an EXR).

    Parameters
    ----------
    reference : array_like, shape (..., 3)
        Mean of the reference passes, linear radiance.
    test : array_like, shape (..., 3)
        Deterministic test image, linear radiance.
    standard_error : array_like, shape (..., 3)
        Standard error of ``reference`` per pixel and channel (std / √P), same units, ≥ 0.
    passes : int, optional
        Number of passes P behind ``standard_error``: the null distribution is
        Student's t with P − 1 degrees of freedom; without it, the standard
        normal (a z-test, right when P is large).
    alpha, correction
        As for :func:`significance_map`.

    Returns
    -------
    SignificanceMap
    """
    from ._checks import check_pair

    ref, tst = check_pair(reference, test)
    se = check_channels("standard_error", standard_error)
    if se.shape != ref.shape:
        raise ValueError(f"standard_error must have the shape of reference {ref.shape}, got {se.shape}")
    se = check_values("standard_error", se)
    if passes is not None and (int(passes) != passes or passes < 2):
        raise ValueError(f"passes must be an integer >= 2, got {passes}")
    passes = int(passes) if passes is not None else None
    return _significance(ref, se, tst, passes - 1 if passes is not None else None, passes, alpha, correction)


def _significance(mean: np.ndarray, se: np.ndarray, tst: np.ndarray, dof: int | None, passes: int | None,
                  alpha: float, correction: str) -> SignificanceMap:
    """The test itself: dof None for the normal null, else Student's t with ``dof`` degrees of freedom."""
    check_choice("correction", correction, CORRECTIONS)
    alpha = float(alpha)
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must lie strictly between 0 and 1, got {alpha}")
    diff = np.abs(tst - mean)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(se > 0.0, diff / se, np.where(diff > 0.0, np.inf, 0.0))
    m = z.size
    # Every correction flags only p ≤ α, i.e. z ≥ z_α: p-values are needed only there.
    candidate = z >= _critical_z(alpha, dof)
    p = _two_sided_p(z[candidate], dof)
    if correction == "fdr_bh":
        threshold = _bh_threshold(p, alpha, m)
    elif correction == "sidak":
        threshold = float(-np.expm1(np.log1p(-alpha) / m))
    else:
        threshold = alpha
    flagged = np.zeros(z.shape, dtype=bool)
    flagged[candidate] = p <= threshold
    significant = flagged.any(axis=-1)
    count = int(np.count_nonzero(significant))
    pixels = max(significant.size, 1)
    return SignificanceMap(significant, z.max(axis=-1), threshold, count, count / pixels,
                           {"alpha": alpha, "correction": correction,
                            "null_distribution": "t" if dof is not None else "normal",
                            "degrees_of_freedom": dof, "tests": m, "passes": passes})
