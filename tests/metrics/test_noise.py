"""Noise-aware metrics: simulations with a known truth and a noisy reference."""

from __future__ import annotations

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


def test_noise_corrected_mse_interval_covers_the_truth_at_its_confidence(sims):
    """Over 120 independent noisy references the 95 % jackknife interval holds the true MSE ~95 % of the time."""
    truth = sims.smooth_image(16, seed=12)
    test = 1.1 * truth
    true_mse = float(np.mean((test - truth) ** 2))
    rng = np.random.default_rng(1)
    hits = 0
    trials = 120
    for _ in range(trials):
        passes = truth[None] * (1.0 + 0.3 * rng.standard_normal((8,) + truth.shape))
        r = metrics.noise_corrected_mse(np.abs(passes), test)
        hits += r.ci_low <= true_mse <= r.ci_high
    # binomial(120, 0.95): mean 114, sd 2.4
    assert 0.87 * trials <= hits <= trials, hits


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


def test_noise_aware_metrics_refuse_display_metrics_and_bad_passes(sims):
    truth, passes = _noisy_reference(sims, size=8)
    with pytest.raises(ValueError, match="display metric"):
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
