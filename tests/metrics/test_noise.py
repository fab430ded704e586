"""Noise-aware metrics: simulations with a known truth and a noisy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare import metrics


def _noisy_reference(sims, *, size=32, passes=8, sigma=0.3, seed=0):
    truth = sims.smooth_image(size, seed=11)
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((passes,) + truth.shape) * sigma * truth
    return truth, np.abs(truth[None] + noise)


def test_mean_and_standard_error_is_std_over_sqrt_passes():
    passes = np.array([1.0, 2.0, 4.0, 5.0])[:, None, None, None] * np.ones((4, 2, 2, 3))
    mean, se = metrics.mean_and_standard_error(passes)
    np.testing.assert_allclose(mean, 3.0)
    np.testing.assert_allclose(se, np.std([1.0, 2.0, 4.0, 5.0], ddof=1) / 2.0)


def test_noise_corrected_mse_contains_true_mse_and_uncorrected_does_not(sims):
    """E[(x − r̄)²] = true MSE + Var(r̄): with a noisy reference only the corrected MSE's CI holds the truth."""
    truth, passes = _noisy_reference(sims)
    test = 1.05 * truth
    true_mse = float(np.mean((test - truth) ** 2))
    corrected = metrics.noise_corrected_mse(passes, test)
    uncorrected = metrics.compute_with_noise("mse", passes, test, noise_corrected=False)
    assert corrected.ci_low <= true_mse <= corrected.ci_high, (true_mse, corrected)
    assert not uncorrected.ci_low <= true_mse <= uncorrected.ci_high, (true_mse, uncorrected)
    assert uncorrected.value > corrected.value
    assert corrected.parameters["uncorrected_value"] == pytest.approx(uncorrected.value)
    assert corrected.explained_by_noise is False  # a real 5 % error, well above the noise


def _mse_coverage(sims, trials: int, sigma: float, seed: int = 1) -> float:
    """Fraction of ``trials`` noisy references (8 passes, relative noise σ per pass) whose 95 % jackknife
    interval of the noise-corrected MSE holds the true MSE of a test 10 % too bright."""
    truth = sims.smooth_image(16, seed=12)
    test = 1.1 * truth
    true_mse = float(np.mean((test - truth) ** 2))
    rng = np.random.default_rng(seed)
    hits = 0
    for _ in range(trials):
        passes = truth[None] * (1.0 + sigma * rng.standard_normal((8,) + truth.shape))
        r = metrics.noise_corrected_mse(np.abs(passes), test)
        hits += r.ci_low <= true_mse <= r.ci_high
    return hits / trials


def test_noise_corrected_mse_interval_covers_the_truth_at_its_confidence(sims):
    """Two-sided coverage over 700 noisy references at 10 % noise per pass (the noise term s² ≈ 1/8 of the
    MSE: the interval's linear part dominates, so its coverage is the nominal 95 %, taken to lie in
    [0.93, 0.97]).  ±3 binomial sd over 700 trials (0.96 %, 0.64 %): [0.90, 0.99]; an interval twice
    too wide covers ≈ 99.8 %, one twice too narrow ≈ 72 %."""
    rate = _mse_coverage(sims, 700, 0.1)
    assert 0.90 <= rate <= 0.99, rate


@pytest.mark.slow
def test_noise_corrected_mse_interval_at_high_noise_over_covers_only_a_little(sims):
    """At 30 % noise per pass the noise term is as large as the MSE itself: the statistic is then mostly
    quadratic in the noise, and the delete-one jackknife's variance of a quadratic statistic is biased
    upward (Efron–Stein), so the interval over-covers: taken to lie in [0.93, 0.985].  ±3 sd over 3000
    trials (0.47 %, 0.22 %): [0.916, 0.992]."""
    rate = _mse_coverage(sims, 3000, 0.3, seed=2)
    assert 0.916 <= rate <= 0.992, rate


def test_unoccluded_truth_is_explained_by_noise(sims):
    """test == truth, reference = truth + noise: every correctable metric's CI includes 'no difference'."""
    truth, passes = _noisy_reference(sims, seed=3)
    results = metrics.compute_all_with_noise(passes, truth, peak=2.0)
    for name in metrics.NOISE_CORRECTABLE:
        assert results[name].explained_by_noise is True, (name, results[name])
    assert results["psnr"].ci_high == np.inf
    # MAE and SMAPE are biased by the noise and have no unbiased correction: no verdict.
    assert results["mae"].explained_by_noise is None and results["mae"].value > 0


def test_linear_intervals_contain_their_values(sims):
    truth, passes = _noisy_reference(sims, seed=4)
    for resampling in ("jackknife", "bootstrap"):
        results = metrics.compute_all_with_noise(passes, 0.9 * truth, resampling=resampling, resamples=50)
        for name, r in results.items():
            assert r.ci_low <= r.ci_high, name
            if resampling == "jackknife":
                assert r.ci_low <= r.value <= r.ci_high, name
            assert r.parameters["resampling"] == resampling


def test_bootstrap_is_seeded(sims):
    truth, passes = _noisy_reference(sims, size=12, seed=5)
    a = metrics.compute_with_noise("relmse", passes, truth, resampling="bootstrap", resamples=30, rng_seed=7)
    b = metrics.compute_with_noise("relmse", passes, truth, resampling="bootstrap", resamples=30, rng_seed=7)
    c = metrics.compute_with_noise("relmse", passes, truth, resampling="bootstrap", resamples=30, rng_seed=8)
    assert (a.ci_low, a.ci_high) == (b.ci_low, b.ci_high)
    assert (a.ci_low, a.ci_high) != (c.ci_low, c.ci_high)


def test_jackknife_of_corrected_metric_needs_three_passes(sims):
    truth, passes = _noisy_reference(sims, size=8, passes=2)
    with pytest.raises(ValueError, match="at least 3 passes"):
        metrics.noise_corrected_mse(passes, truth)
    assert metrics.compute_with_noise("mse", passes, truth, noise_corrected=False).ci_low is not None


def test_display_metrics_get_intervals_from_recomputing_every_replicate(sims):
    """SSIM, FLIP, ΔE are not linear in the reference: each jackknife replicate is the metric of the
    leave-one-out mean; their spread grows with the reference's noise, and there is no verdict."""
    truth, passes = _noisy_reference(sims, size=24, sigma=0.1, seed=9)
    test = truth * 1.2
    names = ["ssim", "flip_ldr", "delta_e_2000"]
    results = metrics.compute_all_with_noise(passes, test, names=names)
    P = passes.shape[0]
    for name in names:
        reps = np.array([metrics.compute(name, np.delete(passes, q, axis=0).mean(axis=0), test).value
                         for q in range(P)])
        expected = np.sqrt((P - 1) / P * np.sum((reps - reps.mean()) ** 2))
        r = results[name]
        # the library's leave-one-out means (a tensordot) differ from np.delete's by a few ε₆₄; the metrics by
        # that times their condition (≲ 10), the standard error (4e-4 … 8e-3 of the values) by ≲ 1e4 times more
        # relative: ≲ 1e-11 (measured ≤ 6e-14); 1e-9 is headroom.  The full-sample value: the same mean, ≲ 1e-15.
        assert r.parameters["standard_error"] == pytest.approx(expected, rel=1e-9), name
        assert r.value == pytest.approx(metrics.compute(name, passes.mean(axis=0), test).value, rel=1e-12)
        assert r.ci_low < r.value < r.ci_high and r.explained_by_noise is None
    quieter = metrics.compute_all_with_noise(truth[None] + 0.5 * (passes - truth[None]), test, names=["delta_e_2000"])
    ratio = results["delta_e_2000"].parameters["standard_error"] / quieter["delta_e_2000"].parameters["standard_error"]
    # To first order the spread is proportional to the noise (2×); ΔE's kink where a pixel's difference
    # vanishes (|·| of a colour difference) makes it grow somewhat faster.
    assert 1.6 < ratio < 3.5, ratio
    exact = metrics.compute_all_with_noise(np.broadcast_to(truth, passes.shape), test, names=["ssim"])["ssim"]
    assert exact.ci_low == exact.value == exact.ci_high  # identical passes: nothing to be unsure of


def test_noise_aware_metrics_refuse_bad_options_and_bad_passes(sims):
    truth, passes = _noisy_reference(sims, size=8)
    with pytest.raises(TypeError, match="display"):
        metrics.compute_all_with_noise(passes, truth, names=["mse"], display=metrics.DisplayModel())
    with pytest.raises(ValueError, match="at least 11×11"):
        metrics.compute_with_noise("ssim", passes, truth)
    with pytest.raises(ValueError, match="at least 2 independent passes"):
        metrics.significance_map(passes[:1], truth)
    with pytest.raises(ValueError, match="each pass"):
        metrics.significance_map(passes, truth[:4])


def test_significance_map_flags_few_pixels_when_test_is_truth(sims):
    """Unoccluded case: local == truth; with either correction < 1 % of pixels are flagged."""
    truth, passes = _noisy_reference(sims, size=48, seed=6)
    for correction in ("fdr_bh", "sidak"):
        result = metrics.significance_map(passes, truth, correction=correction)
        assert result.fraction < 0.01, (correction, result.fraction)
        assert result.parameters["correction"] == correction


def test_significance_map_finds_a_real_difference_where_it_is(sims):
    truth, passes = _noisy_reference(sims, size=48, sigma=0.1, seed=7)
    test = truth.copy()
    block = np.zeros(truth.shape[:2], dtype=bool)
    block[10:20, 30:40] = True
    test[block] *= 1.6
    bh = metrics.significance_map(passes, test, correction="fdr_bh")
    sidak = metrics.significance_map(passes, test, correction="sidak")
    assert bh.significant[block].mean() > 0.9
    assert bh.significant[~block].mean() < 0.01
    assert bh.count >= sidak.count > 0  # BH is the more powerful of the two
    assert not bh.explained_by_noise
    assert bh.z[block].min() > bh.z[~block].mean()


def test_significance_per_test_rate_is_alpha_under_t_null(sims):
    """Without correction and with the Student-t null, a test rejects at rate α when nothing differs.

    With P = 4 passes the standard error itself is noisy: the normal null (a plain z-test) rejects far
    too often (P(|t₃| > 1.96) ≈ 0.14), which is why the t null is the default.  A pixel is flagged when
    any of its 3 channels is, so the expected flagged fraction is 1 − (1 − α)³.
    """
    truth = sims.smooth_image(64, seed=13, low=0.5)
    rng = np.random.default_rng(2)
    passes = truth[None] + 0.05 * rng.standard_normal((4,) + truth.shape)
    alpha = 0.05
    t_null = metrics.significance_map(passes, truth, alpha=alpha, correction="none")
    z_null = metrics.significance_map(passes, truth, alpha=alpha, correction="none", null_distribution="normal")
    expected = 1.0 - (1.0 - alpha) ** 3
    assert abs(t_null.fraction - expected) < 0.02, t_null.fraction
    assert z_null.fraction > expected + 0.1, z_null.fraction
    # two double-precision implementations of Student's t tail (relative accuracy ~1e-14): 1e-10 is headroom
    np.testing.assert_allclose(t_null.p_value, 2.0 * _t_sf(t_null.z, 3), rtol=1e-10)


def _t_sf(z, dof):
    from scipy import stats

    return stats.t.sf(z, dof)


def test_significance_from_standard_error_matches_the_passes_version(sims):
    """A reference mean and standard error read back from a file give the same map as the passes."""
    truth, passes = _noisy_reference(sims, size=24, sigma=0.1, seed=8)
    test = truth * 1.3
    mean, se = metrics.mean_and_standard_error(passes)
    from_passes = metrics.significance_map(passes, test)
    from_error = metrics.significance_from_standard_error(mean, test, standard_error=se, passes=passes.shape[0])
    np.testing.assert_array_equal(from_passes.significant, from_error.significant)
    assert from_error.parameters["degrees_of_freedom"] == passes.shape[0] - 1
    z_test = metrics.significance_from_standard_error(mean, test, standard_error=se)
    assert z_test.parameters["null_distribution"] == "normal" and z_test.count >= from_error.count
    with pytest.raises(ValueError, match="standard_error"):
        metrics.significance_from_standard_error(mean, test, standard_error=se[:3])


def _exact_jackknife(passes, test, name, epsilon=1e-2):
    """Leave-one-out values of a noise-corrected metric, every image recomputed (the definition)."""
    P = passes.shape[0]
    out = []
    for q in range(P):
        rest = np.delete(passes, q, axis=0)
        r = rest.mean(axis=0)
        v = rest.var(axis=0, ddof=1) / (P - 1)
        d = test - r
        term = {"mse": d * d - v, "relmse": (d * d - v) / (r * r + epsilon),
                "mrse": (d * d - v) / (r + epsilon) ** 2, "mae": np.abs(d),
                "smape": np.abs(d) / (test + r + epsilon)}
        out.append(term[name].mean() if name in term else
                   (test @ metrics.LUMINANCE_WEIGHTS).sum() / (r @ metrics.LUMINANCE_WEIGHTS).sum())
    out = np.array(out)
    return np.sqrt((P - 1) / P * np.sum((out - out.mean()) ** 2))


@pytest.mark.parametrize("name, rel", [("mse", 1e-9), ("mae", 1e-9), ("energy_ratio", 1e-9),
                                       ("relmse", 0.02), ("mrse", 0.02), ("smape", 0.02)])
def test_jackknife_from_one_sweep_matches_recomputing_every_replicate(sims, name, rel):
    """The replicates come from per-pass sums of one sweep: exact for MSE (quadratic), |d| and the energy ratio;
    the denominators of relMSE, MRSE and SMAPE are expanded in the shift of the mean (second order)."""
    truth, passes = _noisy_reference(sims, size=24, sigma=0.1, seed=21)
    test = truth * 0.9 + 0.02
    result = metrics.compute_with_noise(name, passes, test)
    key = "mse_standard_error" if name == "mse" else "standard_error"
    assert result.parameters[key] == pytest.approx(_exact_jackknife(passes, test, name), rel=rel)


def test_a_test_given_as_noiseless_passes_is_the_deterministic_test(sims):
    truth, passes = _noisy_reference(sims, size=16, seed=22)
    test = truth * 1.1
    same = np.broadcast_to(test, passes.shape)
    a = metrics.compute_all_with_noise(passes, test, peak=2.0)
    b = metrics.compute_all_with_noise(passes, test_passes=same, peak=2.0)
    # the paths differ in x̄ = mean of P equal values (≤ P·u₆₄ relative) and in deviations of x of that size:
    # through d = x̄ − r̄ (condition |x|/|d| = 11 here) a few 1e-14 relative on the values, and the standard
    # error's spread ~1e4 times smaller than the values multiplies that for the bounds; no value is near 0
    for name in a:
        assert b[name].value == pytest.approx(a[name].value, rel=1e-12, abs=0), name
        assert b[name].ci_low == pytest.approx(a[name].ci_low, rel=1e-9, abs=0), name
    assert b["mse"].parameters["test"] == "passes" and a["mse"].parameters["test"] == "deterministic"
    sa, sb = metrics.significance_map(passes, test), metrics.significance_map(passes, test_passes=same)
    np.testing.assert_array_equal(sa.significant, sb.significant)


def _noisy_test_trials(sims, trials: int, sigma: float, seed: int = 5) -> tuple[float, float, np.ndarray, np.ndarray]:
    """Both images noisy (8 passes each, relative noise σ): the fraction of trials whose 95 % interval of
    the noise-corrected MSE holds the true MSE, the fraction whose uncorrected MSE exceeds it, and the
    last trial's reference passes and truth."""
    truth = sims.smooth_image(16, seed=23)
    other = truth * 0.85
    true_mse = float(np.mean((other - truth) ** 2))
    rng = np.random.default_rng(seed)
    hits, biased = 0, 0
    for _ in range(trials):
        ref = np.abs(truth[None] * (1.0 + sigma * rng.standard_normal((8,) + truth.shape)))
        tst = np.abs(other[None] * (1.0 + sigma * rng.standard_normal((8,) + truth.shape)))
        r = metrics.compute_with_noise("mse", ref, test_passes=tst)
        hits += r.ci_low <= true_mse <= r.ci_high
        biased += r.parameters["uncorrected_value"] > true_mse
    return hits / trials, biased / trials, ref, truth


def test_noisy_test_corrected_mse_covers_the_true_mse(sims):
    """Both images noisy (e.g. direct against global illumination): subtracting the variance of x̄ − r̄ from
    the paired passes makes the MSE unbiased; at 10 % noise per pass (the linear regime, coverage taken to
    lie in [0.93, 0.97]) its 95 % interval holds the truth in [0.90, 0.99] of 700 trials (±3 binomial sd)."""
    rate, _, _, _ = _noisy_test_trials(sims, 700, 0.1)
    assert 0.90 <= rate <= 0.99, rate


def test_noisy_test_uncorrected_mse_is_biased_and_equal_images_are_not_flagged(sims):
    """At 30 % noise per pass both noises add ≈ 0.9 of the true MSE to the uncorrected one, far beyond its
    spread: it exceeds the truth in nearly every trial (> 95 of 100); the significance map of two noisy
    images of the same truth flags < 1 % of the pixels."""
    _, biased, ref, truth = _noisy_test_trials(sims, 100, 0.3)
    assert biased > 0.95, biased  # without the correction both noises add to the error
    rng = np.random.default_rng(6)
    same = metrics.significance_map(ref, test_passes=np.abs(truth[None] * (1.0 + 0.3 * rng.standard_normal(ref.shape))))
    assert same.fraction < 0.01


@pytest.mark.slow
def test_noisy_test_corrected_mse_at_high_noise_over_covers_only_a_little(sims):
    """At 30 % noise the statistic is mostly quadratic in the noise and the jackknife over-covers
    (Efron–Stein): taken to lie in [0.93, 0.985]; ±3 sd over 3000 trials: [0.916, 0.992]."""
    rate, _, _, _ = _noisy_test_trials(sims, 3000, 0.3, seed=7)
    assert 0.916 <= rate <= 0.992, rate


def test_noisy_test_needs_the_same_number_of_passes(sims):
    truth, passes = _noisy_reference(sims, size=8)
    with pytest.raises(ValueError, match="same number of passes"):
        metrics.compute_all_with_noise(passes, test_passes=passes[:5])
    with pytest.raises(TypeError, match="either test"):
        metrics.compute_all_with_noise(passes, truth, test_passes=passes)


def _benjamini_hochberg(p, alpha):
    """Textbook step-up procedure: flag the k smallest p-values, k the largest with p_(k) ≤ k·α/m."""
    order = np.argsort(p, kind="stable")
    m = p.size
    ok = np.flatnonzero(p[order] <= alpha * np.arange(1, m + 1) / m)
    flagged = np.zeros(m, dtype=bool)
    if ok.size:
        flagged[order[: ok[-1] + 1]] = True
    return flagged


@pytest.mark.parametrize("seed, effect", [(0, 0.0), (1, 2.0), (2, 3.5), (3, 6.0)])
def test_benjamini_hochberg_without_p_values_equals_the_textbook_procedure(sims, seed, effect):
    from scipy import stats

    rng = np.random.default_rng(seed)
    shape = (40, 40, 3)
    se = np.full(shape, 0.1)
    mean = np.ones(shape)
    test = mean + se * rng.standard_normal(shape)
    test[:10] += effect * se[:10] * rng.random(shape)[:10]  # a region with effects of every size
    result = metrics.significance_from_standard_error(mean, test, standard_error=se, passes=5)
    p = 2.0 * stats.t.sf(np.abs(test - mean) / se, 4)
    expected = _benjamini_hochberg(p.ravel(), 0.05).reshape(shape).any(axis=-1)
    np.testing.assert_array_equal(result.significant, expected)
    if expected.any():
        # the same p-value from two double-precision t tails (scipy's and the library's): ~1e-14 relative
        assert result.threshold == pytest.approx(p.ravel()[_benjamini_hochberg(p.ravel(), 0.05)].max(), rel=1e-9)
    else:
        assert result.threshold == -1.0


def test_float32_inputs_give_the_float64_values_within_rounding(sims):
    truth, passes = _noisy_reference(sims, size=64, seed=31)
    test = truth * 0.95
    p32, t32 = passes.astype(np.float32), test.astype(np.float32)
    a = metrics.compute_all_with_noise(p32.astype(np.float64), t32.astype(np.float64), peak=2.0)
    b = metrics.compute_all_with_noise(p32, t32, peak=2.0)
    raw = metrics.compute_all_with_noise(p32.astype(np.float64), t32.astype(np.float64), peak=2.0,
                                         noise_corrected=False)
    # The same float32 inputs; b computes each block in float32.  Each term rounds by ≤ 6u (u = ε₃₂/2: the
    # difference, its square, the weight and the product), and a float32 sum of N terms, in whatever order a
    # BLAS kernel takes them, by λ√N·u·Σ|terms| but with probability < 2·exp(−λ²/2) (Higham & Mary 2019,
    # probabilistic rounding error analysis; λ = 6: < 3e-8).  Relative to the value, times its condition
    # κ = (|uncorrected| + |correction|)/|value| (the noise correction subtracts a term up to 30× the value).
    u, n_terms = float(np.finfo(np.float32).eps) / 2, 3 * test.shape[0] * test.shape[1]
    for name in a:
        kappa = max(2.0, (abs(raw[name].value) + abs(raw[name].value - a[name].value)) / abs(a[name].value))  # ratios: 2
        rtol = (6 + 6 * math.sqrt(n_terms)) * u * kappa
        assert b[name].value == pytest.approx(a[name].value, rel=rtol), (name, b[name].value, a[name].value, rtol)
        for bound in ("ci_low", "ci_high"):  # the interval's half-widths themselves agree
            wa, wb = getattr(a[name], bound) - a[name].value, getattr(b[name], bound) - b[name].value
            if np.isfinite(wa):
                # the standard error comes from sums of signed deviations, whose partial sums grow as √N:
                # their rounding is ~λ·3√N·u relative to them (≈ 1.2e-4 for λ = 6); 1e-3 is that times 8
                assert wb == pytest.approx(wa, rel=1e-3), (name, bound)
    np.testing.assert_array_equal(metrics.significance_map(p32, t32).significant,
                                  metrics.significance_map(p32.astype(np.float64), t32.astype(np.float64)).significant)


def test_noise_free_pixels_do_not_flag_rounding_differences(sims):
    """A delta light on a flat floor gives every pass the same value: a rounding-level difference between two
    renderers is no discovery, a real one (1e-4 relative, 100× the float32 resolution) still is."""
    truth = sims.smooth_image(32, seed=14, low=0.2)
    passes = np.broadcast_to(truth, (4,) + truth.shape).astype(np.float32)
    rounding = (truth * (1.0 + 3e-7)).astype(np.float32)
    assert metrics.significance_map(passes, rounding).count == 0
    real = (truth * (1.0 + 1e-4)).astype(np.float32)
    assert metrics.significance_map(passes, real).fraction == 1.0
    assert np.isfinite(metrics.significance_map(passes, real).z).all()
