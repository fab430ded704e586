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
    Per pixel and channel, z = |x − r̄| / s; two-sided p-values from Student's t
    with P − 1 degrees of freedom (s is itself estimated from P passes; pass
    ``null_distribution="normal"`` for the plain z-test), corrected for the
    3·N tests by Benjamini–Hochberg (default: controls the expected share of
    false discoveries among flagged pixels, and the chance of any false flag
    when nothing differs) or Šidák (controls the chance of any false flag,
    as in Mitsuba's own image tests).  A pixel is flagged when any of its
    channels is.  The standard error is floored at the float32 resolution of
    the values (:data:`ROUNDING_RESOLUTION`), so that noise-free pixels do not
    flag rounding differences between two renderers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

import numpy as np

from . import _parallel
from . import images as _images
from ._checks import ImageValueError, check_channels, check_choice, check_passes, check_values
from ._resampling import Resampling
from .display import LUMINANCE_WEIGHTS, channel_mean
from .registry import METRICS, metric_spec
from .results import MetricResult, _freeze

#: Metrics with an unbiased (or first-order) noise correction, hence a verdict.
NOISE_CORRECTABLE = ("mse", "rmse", "relmse", "mrse", "psnr", "energy_ratio")

#: Multiple-comparison corrections of :func:`significance_map`.
CORRECTIONS = ("fdr_bh", "sidak", "none")

#: Relative resolution below which two images are taken to agree (8 float32 ulp): the significance map's
#: standard error is at least this times |r̄| + |x|.
ROUNDING_RESOLUTION = 8.0 * float(np.finfo(np.float32).eps)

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
    mean, _, se = _difference_standard_error(check_passes("reference_passes", passes, convert=False), None, False)
    return mean, se


def _check_inputs(reference_passes, test, test_passes=None) -> tuple[np.ndarray, np.ndarray, bool]:
    """(reference passes, test image or passes, whether the test is passes), checked; passes keep their dtype."""
    if (test is None) == (test_passes is None):
        raise TypeError("give either test (a deterministic image) or test_passes (passes of a noisy one)")
    if test_passes is None:
        tst = check_channels("test", test)
        passes = check_passes("reference_passes", reference_passes, image_shape=tst.shape, convert=False)
        return passes, check_values("test", tst, convert=False), False
    ref = check_passes("reference_passes", reference_passes, convert=False)
    tst = check_passes("test_passes", test_passes, image_shape=ref.shape[1:], convert=False)
    if tst.shape[0] != ref.shape[0]:
        raise ImageValueError(f"test_passes and reference_passes must hold the same number of passes (pass p "
                              f"of both is left out together), got {tst.shape[0]} and {ref.shape[0]}")
    return ref, tst, True


# --------------------------------------------------------------------------- replicated linear values

#: Pixels per block of the noise-aware sweep.
_BLOCK_PIXELS = 8192

#: Metrics whose per-value term is a smooth function (d² − v)·h(r) of the difference d and the reference r.
_SMOOTH = ("mse", "relmse", "mrse")


def _weights(name: str, r: np.ndarray, epsilon: float):
    """h(r), h'(r), h''(r)/2 of a smooth metric (None for a constant h = 1)."""
    if name == "mse":
        return None
    if name == "relmse":
        h = 1.0 / (r * r + epsilon)
        return h, -2.0 * r * h * h, (3.0 * r * r - epsilon) * h * h * h
    s = 1.0 / (r + epsilon)
    h = s * s
    return h, -2.0 * h * s, 3.0 * h * h


@dataclass
class _Sweep:
    """Everything the noise-aware metrics need, from one blockwise sweep over the passes.

    Values i run over pixels and channels; δr_p, δx_p are the passes' deviations
    from their means, e_p = δx_p − δr_p those of the difference d = x̄ − r̄ (e_p = −δr_p
    for a deterministic test), v = Σ_p e_p² / (P(P − 1)) the variance of d̄.
    """

    reference: np.ndarray          # r̄, (..., 3)
    test: np.ndarray               # x̄ (or x), (..., 3)
    variance: np.ndarray           # v, (..., 3)
    maps: dict                     # metric → per-pixel term (corrected where correctable), (...)
    point: dict                    # key → Σ over values
    linear: dict                   # key → (P,)
    quadratic: dict                # key → (P, P), or (P,) diagonals for the jackknife
    absolute: np.ndarray           # (R, 2) replicate Σ |d'| and Σ |d'|·g (MAE, SMAPE)
    luminance: np.ndarray          # (P, 2) Σ Y of each pass of (reference, test)
    values: int


def _sweep(ref_passes: np.ndarray, test: np.ndarray, test_passes: bool, weights: np.ndarray,
           full: bool, epsilon: float, corrected: bool) -> _Sweep:
    """One pass over blocks of pixels (metric threads); ``weights`` (R, P) the replicates' pass weights."""
    P = ref_passes.shape[0]
    shape = ref_passes.shape[1:]
    n_pix = int(np.prod(shape[:-1], dtype=np.int64))
    refs = ref_passes.reshape(P, n_pix, 3)
    tests = test.reshape((P, n_pix, 3) if test_passes else (n_pix, 3))
    # float32 inputs (what the renderers give) are computed in float32 within a block, and every sum
    # over a block's pixels is added up in float64 (rounding ~1e-6 relative, far below the noise).
    small = (np.float16, np.float32)
    dtype = np.float32 if ref_passes.dtype in small and test.dtype in small else np.float64
    uniform = np.full(P, 1.0 / P, dtype=dtype)
    lum_w = LUMINANCE_WEIGHTS.astype(dtype)
    eps = dtype(epsilon)
    r_mean, x_mean, var = (np.empty((n_pix, 3)) for _ in range(3))
    maps = {n: np.empty(n_pix) for n in ("mse", "relmse", "mrse", "mae", "smape")}

    def gram(a: np.ndarray, b: np.ndarray, h: np.ndarray | None):
        """Σ_i h a_p b_p' over values: (P, P), or its diagonal (P,) for the jackknife."""
        ah = a if h is None else a * h
        return ah @ b.T if full else np.einsum("pn,pn->p", ah, b)

    def block(b: slice) -> dict:
        nb = b.stop - b.start
        r2 = np.asarray(refs[:, b], dtype=dtype).reshape(P, -1)
        r = uniform @ r2
        dr = r2 - r
        # Per-pass sums of Y as Σ Y(mean) (float64, common to every pass) + Σ Y(δ_p): the part that
        # differs between passes, which the intervals are made of, is summed apart from the common part.
        lum = np.empty((P, 2))
        lum[:, 0] = float((np.asarray(r, dtype=np.float64).reshape(nb, 3) @ LUMINANCE_WEIGHTS).sum()) \
            + (dr.reshape(P, nb, 3) @ lum_w).sum(axis=1, dtype=np.float64)
        if test_passes:
            x2 = np.asarray(tests[:, b], dtype=dtype).reshape(P, -1)
            x = uniform @ x2
            dx = x2 - x
            e = dx - dr
            lum[:, 1] = float((np.asarray(x, dtype=np.float64).reshape(nb, 3) @ LUMINANCE_WEIGHTS).sum()) \
                + (dx.reshape(P, nb, 3) @ lum_w).sum(axis=1, dtype=np.float64)
        else:
            x = np.asarray(tests[b], dtype=dtype).ravel()
            e = -dr
            lum[:, 1] = float((x.reshape(nb, 3) @ lum_w).sum(dtype=np.float64))  # the same in every pass
        d = x - r
        v = np.einsum("pn,pn->n", e, e) / dtype(P * (P - 1))
        r_mean[b], x_mean[b], var[b] = r.reshape(nb, 3), x.reshape(nb, 3), v.reshape(nb, 3)
        d2 = d * d
        sq = d2 - v if corrected else d2
        out: dict = {"point": {}, "linear": {}, "quadratic": {}, "luminance": lum}
        for name in _SMOOTH:
            hw = _weights(name, r, eps)
            if hw is None:
                h = None
                out["point"][name] = float(d2.sum())
                out["point"][name + ".v"] = float(v.sum())
                out["linear"][name] = e @ (2.0 * d)
                out["quadratic"][name] = gram(e, e, None)
                out["quadratic"][name + ".v"] = out["quadratic"][name]
                maps[name][b] = channel_mean(sq.reshape(nb, 3))
                continue
            h, h1, h2 = hw
            out["point"][name] = float(d2 @ h)
            out["point"][name + ".v"] = float(v @ h)
            out["linear"][name] = e @ (2.0 * d * h) + dr @ (d2 * h1)
            q_ee = gram(e, e, h)
            out["quadratic"][name + ".v"] = q_ee
            out["quadratic"][name] = q_ee + gram(e, dr, 2.0 * d * h1) + gram(dr, dr, d2 * h2)
            maps[name][b] = channel_mean((sq * h).reshape(nb, 3))
        # MAE and SMAPE: |d| is not smooth at 0, so every replicate's Σ|d'| is exact.
        ad = np.abs(d)
        g = 1 / (x + r + eps)
        out["point"]["mae"], out["point"]["smape"] = float(ad.sum()), float(ad @ g)
        shifted = np.abs(d + weights.astype(dtype) @ e)  # (R, values): |d'| of every replicate
        out["absolute"] = shifted @ np.stack([np.ones_like(g), g], axis=1)
        # SMAPE's denominator moves with the means too (first order): −|d| g² (δx + δr).
        moved = (e + 2.0 * dr) if test_passes else dr
        out["linear"]["smape"] = moved @ (-ad * g * g)
        maps["mae"][b] = channel_mean(ad.reshape(nb, 3))
        maps["smape"][b] = channel_mean((ad * g).reshape(nb, 3))
        # Sums over the block's pixels are added up over blocks in float64.
        for kind in ("linear", "quadratic"):
            out[kind] = {k: np.asarray(v, dtype=np.float64) for k, v in out[kind].items()}
        out["absolute"] = np.asarray(out["absolute"], dtype=np.float64)
        return out

    parts = _parallel.for_blocks(block, n_pix, _BLOCK_PIXELS)

    def total(kind):
        return {k: sum(part[kind][k] for part in parts) for k in parts[0][kind]}

    pixel_shape = shape[:-1]
    return _Sweep(r_mean.reshape(shape), x_mean.reshape(shape), var.reshape(shape),
                  {k: m.reshape(pixel_shape) for k, m in maps.items()},
                  total("point"), total("linear"), total("quadratic"),
                  sum(part["absolute"] for part in parts), sum(part["luminance"] for part in parts),
                  3 * n_pix)


def _replicate_values(sw: _Sweep, names, counts: np.ndarray, full: bool, corrected: bool) -> tuple[dict, dict]:
    """(full-sample values, replicate values (R,)) of the linear metrics from one sweep.

    A replicate re-weights the passes by ω = n / k (pass counts n, k = Σ n): d
    moves by D = Σ_p ω_p e_p, r̄ by Σ_p ω_p δr_p.  The smooth terms are expanded
    to second order in those shifts (exact for MSE, whose term is quadratic);
    the noise correction of a replicate uses the variance of its own mean,
    (Σ_p n_p Σ h e_p² − k ωᵀ(Σ h e eᵀ)ω) / ((k − 1) k).  With the jackknife's
    ω = (1 − e_q)/(P − 1), every ωᵀMω is M_qq/(P − 1)² (M's rows sum to 0).
    """
    P = counts.shape[1]
    k = counts.sum(axis=1).astype(np.float64)
    om = counts / k[:, None]

    def form(q):
        if full:
            return np.einsum("rp,pq,rq->r", om, q, om)
        return q / (P - 1) ** 2  # row r of the jackknife leaves pass r out

    def diag(q):
        return q if not full else np.diag(q)

    n = sw.values
    full_values: dict[str, float] = {}
    reps: dict[str, np.ndarray] = {}
    for name in _SMOOTH:
        point = sw.point[name] - (sw.point[name + ".v"] if corrected else 0.0)
        rep = sw.point[name] + om @ sw.linear[name] + form(sw.quadratic[name])
        if corrected:
            # Σ h v' with v' = (Σ_p n_p (e_p − D)²) / ((k − 1) k) = (Σ_p n_p e_p² − k D²) / ((k − 1) k)
            q_v = sw.quadratic[name + ".v"]
            with np.errstate(divide="ignore", invalid="ignore"):
                rep = rep - (counts @ diag(q_v) - k * form(q_v)) / ((k - 1) * k)
        full_values[name], reps[name] = point / n, rep / n
    full_values["mae"], reps["mae"] = sw.point["mae"] / n, sw.absolute[:, 0] / n
    full_values["smape"] = sw.point["smape"] / n
    reps["smape"] = (sw.absolute[:, 1] + om @ sw.linear["smape"]) / n
    ref_energy, test_energy = sw.luminance.mean(axis=0)
    full_values["energy_ratio"] = _images._energy_ratio_value(float(ref_energy), float(test_energy))
    with np.errstate(divide="ignore", invalid="ignore"):
        reps["energy_ratio"] = (om @ sw.luminance[:, 1]) / (om @ sw.luminance[:, 0])
    return full_values, reps


def compute_all_with_noise(reference_passes, test=None, *, test_passes=None, names: Iterable[str] | None = None,
                           confidence: float = 0.95, resampling: str = "jackknife", resamples: int = 200,
                           rng_seed: int = 0, noise_corrected: bool = True,
                           **options) -> dict[str, MetricResult]:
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
        only when named: their intervals recompute them on every replicate.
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
        ``epsilon`` (relMSE, MRSE, SMAPE), ``peak`` (PSNR), ``display``
        (a :class:`~compare.metrics.DisplayModel`, for the display metrics).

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
    linear = [n for n, s in METRICS.items() if s.domain == "linear"]
    if names is None:
        names = [n for n in linear if n != "psnr" or "peak" in options]
    names = [metric_spec(n).name for n in names]
    display_names = [n for n in names if METRICS[n].domain == "display"]
    unknown = [k for k in options if k not in ("epsilon", "peak", "display")]
    if unknown:
        raise TypeError(f"unknown option {unknown[0]!r}; valid options: epsilon, peak, display")
    if "display" in options and not display_names:
        raise TypeError("option 'display' is for display metrics, and none is selected")
    if "psnr" in names and "peak" not in options:
        raise TypeError("metric 'psnr' needs option 'peak'")
    peak = _images._check_peak(options["peak"]) if "psnr" in names else None
    epsilon = _images._check_epsilon(options.get("epsilon", _images.DEFAULT_EPSILON))
    display = options.get("display", _images.DisplayModel())
    if not isinstance(display, _images.DisplayModel):
        raise TypeError(f"display must be a DisplayModel, got {type(display).__name__}")

    passes, tst, noisy_test = _check_inputs(reference_passes, test, test_passes)
    n_passes = passes.shape[0]
    corrected = bool(noise_corrected)
    linear_names = [n for n in names if n not in display_names]
    if rs.method == "jackknife" and corrected and n_passes < 3 and linear_names:
        raise ValueError("a jackknife interval of a noise-corrected metric needs at least 3 passes "
                         f"(the variance of P − 1 passes), got {n_passes}")
    counts = rs.counts(n_passes).astype(np.float64)
    base_parameters = {"passes": n_passes, "noise_corrected": corrected, "test": "passes" if noisy_test else
                       "deterministic", **rs.to_dict()}
    results = _display_with_noise(passes, tst, noisy_test, display_names, display, rs, counts, base_parameters)
    if linear_names:
        results.update(_linear_with_noise(passes, tst, noisy_test, linear_names, rs, counts, corrected, epsilon,
                                           peak, base_parameters))
    return {n: results[n] for n in names}


def _display_with_noise(passes, tst, noisy_test, names, display, rs: Resampling, counts,
                        base_parameters) -> dict[str, MetricResult]:
    """Display metrics of the pass means, with intervals from the metric recomputed on every replicate.

    SSIM, FLIP and ΔE are not linear in the reference: each replicate (P for
    the jackknife, ``resamples`` for the bootstrap) costs a full evaluation,
    the test image's conversions shared.  No noise correction exists for them
    (noise raises FLIP and ΔE and lowers SSIM), so they carry no verdict.
    """
    if not names:
        return {}
    from .registry import compute_on_pair

    specs = [METRICS[n] for n in names]
    options = {"display": display}

    def mean(weights, stack):
        return np.tensordot(weights, stack, axes=1)

    uniform = np.full(passes.shape[0], 1.0 / passes.shape[0])
    test_mean = mean(uniform, tst) if noisy_test else np.asarray(tst, dtype=np.float64)
    pair = _images.Pair(mean(uniform, passes), test_mean, checked=True)
    full = compute_on_pair(pair, specs, options)
    weights = counts / counts.sum(axis=1, keepdims=True)
    reps: dict[str, list[float]] = {n: [] for n in names}
    for w in weights:
        rep_pair = (_images.Pair(mean(w, passes), mean(w, tst), checked=True) if noisy_test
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


def _linear_with_noise(passes, tst, noisy_test, names, rs: Resampling, counts, corrected, epsilon, peak,
                       base_parameters) -> dict[str, MetricResult]:
    """The linear metrics of :func:`compute_all_with_noise`, every replicate from one sweep."""
    full = rs.method != "jackknife"
    sw = _sweep(passes, tst, noisy_test, counts / counts.sum(axis=1, keepdims=True), full, epsilon, corrected)
    values, reps = _replicate_values(sw, names, counts, full, corrected)
    uncorrected = {n: sw.point[n] / sw.values for n in _SMOOTH}
    results: dict[str, MetricResult] = {}
    bounds = {k: rs.bounds(np.asarray(values[k]), np.asarray(reps[k])) for k in values}
    for name in names:
        spec = METRICS[name]
        params = _images.linear_parameters(name, epsilon=epsilon, peak=peak)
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
                ci = (float(np.sqrt(max(low, 0.0))), float(np.sqrt(max(high, 0.0))))
                plain, map_ = float(np.sqrt(plain_mse)), np.sqrt(np.maximum(sw.maps["mse"], 0.0))
            else:
                value = _images._psnr_from_mse(mse_value, peak)
                ci = (_images._psnr_from_mse(float(high), peak), _images._psnr_from_mse(float(low), peak))
                plain, map_ = _images._psnr_from_mse(plain_mse, peak), None
        else:
            low, high, se = bounds[name]
            value, ci = values[name], (float(low), float(high))
            params["standard_error"] = float(se)
            plain = uncorrected.get(name, value)
            map_ = sw.maps.get(name)
        params["uncorrected_value"] = float(plain)
        verdict = None
        if name == "energy_ratio" and not np.isfinite(value):  # only a black reference makes it so
            params["undefined"] = _images.NO_REFERENCE_ENERGY
        elif correctable or name == "energy_ratio":
            verdict = bool(ci[0] <= spec.identical_value <= ci[1])
        results[name] = MetricResult(name, float(value), map_, params, ci[0], ci[1], verdict)
    return results


def compute_with_noise(name: str, reference_passes, test=None, *, test_passes=None, confidence: float = 0.95,
                       resampling: str = "jackknife", resamples: int = 200, rng_seed: int = 0,
                       noise_corrected: bool = True, **options) -> MetricResult:
    """One linear metric against a noisy reference, with its confidence interval.

    See :func:`compute_all_with_noise` for the parameters; ``name`` is a linear
    metric of :data:`~compare.metrics.METRICS`.
    """
    name = metric_spec(name).name
    return compute_all_with_noise(reference_passes, test, test_passes=test_passes, names=[name],
                                  confidence=confidence, resampling=resampling, resamples=resamples,
                                  rng_seed=rng_seed, noise_corrected=noise_corrected, **options)[name]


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
        Largest |x − r̄| / s over the channels, s never below the rounding
        floor :data:`ROUNDING_RESOLUTION` · (|r̄| + |x|).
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


def _bh_critical_z(z: np.ndarray, alpha: float, m: int, dof: int | None) -> float | None:
    """Benjamini–Hochberg over the m tests of statistics ``z``, without a p-value per test.

    BH flags the k* smallest p-values, k* the largest k with p_(k) ≤ k·α/m.
    Let C_0 = #{p ≤ α} and C_{j+1} = #{p ≤ C_j·α/m}: the C_j decrease, and
    k* ≤ C_j for every j (p_(k*) ≤ k*·α/m ≤ C_j·α/m puts the k* smallest below
    C_j·α/m), while at the fixed point C = #{p ≤ C·α/m} the C-th smallest p is
    ≤ C·α/m, so k* = C.  Each step is one critical value and one count.
    Returns the smallest flagged |z| (None when nothing is flagged).
    """
    count = int(np.count_nonzero(z >= _critical_z(alpha, dof)))
    while count > 0:
        critical = _critical_z(count * alpha / m, dof)
        flagged = z >= critical
        new = int(np.count_nonzero(flagged))
        if new == count:
            return float(z[flagged].min())
        count = new
    return None


def significance_map(reference_passes, test=None, *, test_passes=None, alpha: float = 0.05,
                     correction: str = "fdr_bh", null_distribution: str = "t") -> SignificanceMap:
    """Per-pixel test of |test − reference| against its standard error.

    Parameters
    ----------
    reference_passes : array_like, shape (P, ..., 3)
        P ≥ 2 independent passes of the reference, linear radiance.
    test : array_like, shape (..., 3)
        Deterministic test image, linear radiance.
    test_passes : array_like, shape (P, ..., 3), optional
        Instead of ``test``: P passes of a noisy test image.  The statistic is
        then the paired one: the standard error of x̄ − r̄ from the P paired
        differences x_p − r_p (valid whether the two are correlated or not).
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
    passes, tst, noisy_test = _check_inputs(reference_passes, test, test_passes)
    n = passes.shape[0]
    mean, test_mean, se = _difference_standard_error(passes, tst, noisy_test)
    return _significance(mean, se, test_mean, n - 1 if null_distribution == "t" else None, n, alpha, correction)


def _difference_standard_error(passes: np.ndarray, test: np.ndarray | None, noisy_test: bool):
    """(r̄, x̄, standard error of x̄ − r̄) per pixel and channel, blockwise on the metric threads.

    Without a test (``None``), x̄ is None and the standard error is that of r̄.
    """
    P = passes.shape[0]
    shape = passes.shape[1:]
    n_pix = int(np.prod(shape[:-1], dtype=np.int64))
    refs = passes.reshape(P, n_pix, 3)
    tests = None if test is None else test.reshape((P, n_pix, 3) if noisy_test else (n_pix, 3))
    r_mean, x_mean, se = (np.empty((n_pix, 3)) for _ in range(3))

    def block(b: slice) -> None:
        r = np.asarray(refs[:, b], dtype=np.float64)
        r_mean[b] = m = r.mean(axis=0)
        e = r - m
        if noisy_test:
            x = np.asarray(tests[:, b], dtype=np.float64)
            x_mean[b] = mx = x.mean(axis=0)
            e = (x - mx) - e
        elif tests is not None:
            x_mean[b] = tests[b]
        se[b] = np.sqrt(np.einsum("pnc,pnc->nc", e, e) / (P * (P - 1)))

    _parallel.for_blocks(block, n_pix, _BLOCK_PIXELS)
    return r_mean.reshape(shape), None if test is None else x_mean.reshape(shape), se.reshape(shape)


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
    # The standard error is never taken below the float32 resolution of the values compared: two
    # renderers agree to rounding, not bit for bit, and a pixel without noise (a delta light on a flat
    # floor: every pass the same) would otherwise flag any rounding difference as infinitely significant.
    floor = ROUNDING_RESOLUTION * (np.abs(mean) + np.abs(tst))
    se = np.maximum(se, floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(se > 0.0, diff / se, 0.0)  # se = 0 only where both values are 0
    m = z.size
    # Every correction flags the tests whose p-value is at or below a threshold, i.e. whose z is at or
    # above a critical value: no p-value per test is needed.
    if correction == "fdr_bh":
        critical = _bh_critical_z(z, alpha, m, dof)
        threshold = -1.0 if critical is None else float(_two_sided_p(np.asarray(critical), dof))
    else:
        threshold = float(-np.expm1(np.log1p(-alpha) / m)) if correction == "sidak" else alpha
        critical = _critical_z(threshold, dof)
    flagged = z >= critical if critical is not None else np.zeros(z.shape, dtype=bool)
    significant = flagged.any(axis=-1)
    count = int(np.count_nonzero(significant))
    pixels = max(significant.size, 1)
    return SignificanceMap(significant, z.max(axis=-1), threshold, count, count / pixels,
                           {"alpha": alpha, "correction": correction,
                            "null_distribution": "t" if dof is not None else "normal",
                            "degrees_of_freedom": dof, "tests": m, "passes": passes})
