"""The gap decomposition on simulated scenes with known answers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from compare import metrics
from compare.metrics import ImageValueError

from .conftest import replicate_moments
from .test_parallel import decomposition_magnitudes, gamma


@pytest.mark.parametrize("albedo", [0.3, 0.5, 0.8])
def test_integrating_sphere_indirect_fraction_is_albedo(sims, albedo):
    """Inside a closed diffuse sphere lit from its centre G = D / (1 − ρ) everywhere, so the indirect
    fraction of the reference's energy, (G − D) / G, is exactly ρ; local illumination is exact for the
    direct light (no occlusion), so the total gap is ρ too and the shadowing is 0."""
    d = metrics.decompose(**sims.integrating_sphere(albedo=albedo))
    indirect = d.indirect.energy_fraction
    assert indirect.contains(albedo), (albedo, indirect)
    assert indirect.ci_high - indirect.ci_low < 0.05
    assert d.total.energy_fraction.contains(albedo)
    assert d.shadowing.energy_fraction.value == 0.0
    assert d.light_shape.energy_fraction.explained_by_noise
    assert not d.indirect.energy_fraction.explained_by_noise


def test_integrating_sphere_interval_covers_albedo_at_its_confidence(sims):
    """Two-sided coverage over 700 independent simulations: the 95 % interval of the indirect fraction (a
    ratio of sums linear in the passes: the jackknife-t interval's coverage taken to lie in [0.93, 0.97])
    holds ρ in [0.90, 0.99] of them (±3 binomial sd: 0.96 %, 0.64 %); an interval twice too wide covers
    ≈ 99.8 %."""
    albedo, trials = 0.6, 700
    hits = sum(
        metrics.decompose(**sims.integrating_sphere(albedo=albedo, size=4, sigma=0.3, seed=s))
        .indirect.energy_fraction.contains(albedo)
        for s in range(trials))
    assert 0.90 * trials <= hits <= 0.99 * trials, hits / trials


def test_integrating_sphere_bounces_add_powers_of_albedo(sims):
    """G_k = D (1 + ρ + … + ρ^(k−1)): bounce k + 1 adds D ρ^k, i.e. a fraction ρ^k (1 − ρ) of G; beyond K
    bounces remains ρ^K."""
    albedo, K = 0.5, 4
    d = metrics.decompose(**sims.integrating_sphere(albedo=albedo, bounces=K, sigma=0.1))
    assert [b.bounce for b in d.bounces] == [2, 3, 4]
    for b in d.bounces:
        k = b.bounce - 1
        assert b.energy_fraction.contains(albedo ** k * (1 - albedo)), (b.bounce, b.energy_fraction)
    assert d.bounces_beyond.energy_fraction.contains(albedo ** K)


def test_total_gap_is_the_sum_of_its_components(sims):
    scene = sims.sphere_above_plane()
    scene.pop("shadow")
    d = metrics.decompose(**scene)
    # float64 images: (Lv − L) + (D − Lv) + (G − D) against G − L, 6 roundings of values ≤ the largest input
    images = (d.reference, scene["direct_passes"].mean(axis=0), scene["local"], scene["local_shadowed"])
    atol = 8 * np.finfo(np.float64).eps * max(float(np.abs(x).max()) for x in images)
    np.testing.assert_allclose(d.total.image, d.shadowing.image + d.light_shape.image + d.indirect.image,
                               rtol=0, atol=atol)
    # every fraction and share: sums of N = 3·48² float64 terms, each within 2γ_N of its terms' magnitude M
    # (tests/metrics/test_parallel.py: decomposition_magnitudes), and three of them summed
    bound = 2 * gamma(3 * 48 * 48)
    m = decomposition_magnitudes(scene, d)
    parts = sum(c.energy_fraction.value for c in (d.shadowing, d.light_shape, d.indirect))
    assert parts == pytest.approx(d.total.energy_fraction.value, abs=4 * bound * m["gap.total"]["energy"])
    shares = sum(c.relmse_share for c in (d.shadowing, d.light_shape, d.indirect))
    share_m = sum(m[c.name]["share"] for c in (d.shadowing, d.light_shape, d.indirect))
    assert shares == pytest.approx(1.0, abs=2 * bound * share_m)
    assert d.total.relmse_share == 1.0  # the same noise-corrected sum divided by itself


def test_unoccluded_scene_total_gap_is_not_significant(sims):
    """Local == truth and the reference passes are truth + noise: the total gap's interval includes 0
    and the significance map flags < 1 % of pixels."""
    truth = sims.smooth_image(40, seed=21)
    rng = np.random.default_rng(22)
    d = metrics.decompose(local=truth, local_shadowed=truth,
                          direct_passes=np.abs(sims.noisy_passes(truth, 0.2, 8, rng)),
                          global_passes=np.abs(sims.noisy_passes(truth, 0.2, 8, rng)))
    assert d.total.energy_fraction.explained_by_noise, d.total.energy_fraction
    assert d.to_dict()["gap.total"]["explained_by_noise"] is True
    significance = metrics.significance_map(np.abs(sims.noisy_passes(truth, 0.2, 8, rng)), truth)
    assert significance.fraction < 0.01


def test_sphere_shadow_is_the_largest_component_and_lies_in_the_shadow(sims):
    """Local illumination lights the sphere's shadow on the plane: shadowing (Lv − L ≤ 0) is the largest
    component in energy and in error share, it lies inside the shadow disc, and it belongs to the plane."""
    scene = sims.sphere_above_plane()
    shadow = scene.pop("shadow")
    d = metrics.decompose(**scene)
    magnitudes = {c.name: abs(c.energy_fraction.value) for c in (d.shadowing, d.light_shape, d.indirect)}
    assert max(magnitudes, key=magnitudes.get) == "gap.shadowing", magnitudes
    assert d.shadowing.energy_fraction.ci_high < 0  # light removed, significantly
    assert d.shadowing.relmse_share == max(c.relmse_share for c in (d.shadowing, d.light_shape, d.indirect))
    y = np.abs(metrics.luminance(d.shadowing.image))
    assert y[shadow].sum() / y.sum() > 0.99
    assert d.shadowing.per_object["plane"].ci_high < 0
    assert d.shadowing.per_object["sphere"].value == 0.0
    assert d.objects["plane"].pixels == int((scene["object_id"] == 1).sum())


def test_ambient_fit_recovers_a_constant_ambient(sims):
    """If the reference is the local image plus a constant ambient c·ρ_a, the fit finds c within its
    interval and leaves (almost) no error.  (99 % intervals: all three channels must hold c.)"""
    scene = sims.sphere_above_plane(sigma=0.05)
    scene.pop("shadow")
    rho = np.where((scene["object_id"] > 0)[..., None], np.array([0.5, 0.4, 0.3]), 0.0)
    c = np.array([0.2, 0.1, 0.05])
    truth = scene["local"] + c * rho
    rng = np.random.default_rng(3)
    scene["global_passes"] = np.abs(sims.noisy_passes(truth, 0.05, 8, rng))
    d = metrics.decompose(**scene, ambient_reflectance=rho, confidence=0.99)
    fit = d.ambient_fit
    assert np.all(fit.radiance_ci_low <= c) and np.all(c <= fit.radiance_ci_high), fit
    # With ρ constant per channel on its support, the least-squares fit makes Σ ρ·R = 0, hence
    # Σ Y(R) = 0: the residual's energy fraction vanishes to rounding in every replicate.
    # 0 up to the rounding of its sums: 2γ_N times their terms' magnitude (tests/metrics/test_parallel.py)
    zero = 2 * gamma(scene["local"].size) * decomposition_magnitudes(scene, d, rho)["ambient_fit.residual"]["energy"]
    assert abs(fit.residual.energy_fraction.value) <= zero, (fit.residual.energy_fraction.value, zero)
    # What is left is noise: its noise-corrected share of the relMSE is 0 within its interval.
    assert fit.residual.relmse_share_interval.contains(0.0), fit.residual.relmse_share_interval
    assert fit.error_remaining < 0.05
    assert fit.relmse_after < fit.relmse_before
    # …whereas for the shadowed scene no constant ambient can put the shadow back.
    scene = sims.sphere_above_plane()
    scene.pop("shadow")
    rho = np.where((scene["object_id"] > 0)[..., None], 0.5, 0.0) * np.ones(3)
    assert metrics.decompose(**scene, ambient_reflectance=rho).ambient_fit.error_remaining > 0.5


def test_per_object_fractions_follow_each_objects_albedo(sims):
    """Two integrating-sphere halves of albedo 0.3 and 0.7: each object's indirect fraction is its own ρ."""
    size = 16
    ids = np.ones((size, size), dtype=np.int64)
    ids[:, size // 2:] = 2
    albedo = np.where(ids == 1, 0.3, 0.7)[..., None] * np.ones(3)
    D = np.ones((size, size, 3))
    G = D / (1 - albedo)
    rng = np.random.default_rng(4)
    d = metrics.decompose(local=D, local_shadowed=D,
                          direct_passes=np.abs(sims.noisy_passes(D, 0.1, 8, rng)),
                          global_passes=np.abs(sims.noisy_passes(G, 0.1, 8, rng)),
                          object_id=ids, object_names={1: "grey", 2: "white"})
    assert d.indirect.per_object["grey"].contains(0.3)
    assert d.indirect.per_object["white"].contains(0.7)
    # the image's fraction is the energy-weighted mix: (ΣG − ΣD) / ΣG
    expected = 1 - D.sum() / G.sum()
    assert d.indirect.energy_fraction.contains(expected)
    assert d.objects["white"].energy_share > d.objects["grey"].energy_share


def test_to_dict_gives_the_report_interface_in_plain_values(sims):
    scene = sims.sphere_above_plane(size=24)
    scene.pop("shadow")
    K = 3
    scene["bounce_passes"] = np.stack([scene["global_passes"] * (0.9 + 0.05 * k) for k in range(K)])
    rho = np.full(scene["local"].shape, 0.5)
    out = metrics.decompose(**scene, ambient_reflectance=rho).to_dict()
    for key in ("gap.total", "gap.shadowing", "gap.light_shape", "gap.indirect"):
        assert set(out[key]) >= {"value", "ci_low", "ci_high", "relmse_share"}
        assert all(type(out[key][k]) is float for k in ("value", "ci_low", "ci_high"))
    assert len(out["gap.bounces"]) == K - 1 and out["gap.bounces"][0]["bounce"] == 2
    assert set(out["ambient_fit"]) >= {"radiance", "residual", "relmse_before", "relmse_after"}
    assert set(out["per_object"]) == {"plane", "sphere"}
    assert set(out["per_object"]["plane"]["gap.total"]) >= {"value", "ci_low", "ci_high"}
    text = json.dumps(out)
    assert json.loads(text)["gap.total"]["value"] == out["gap.total"]["value"]


def test_decompose_without_options_has_no_bounces_ambient_or_objects(sims):
    scene = sims.integrating_sphere()
    out = metrics.decompose(**scene).to_dict()
    assert out["gap.bounces"] == [] and out["ambient_fit"] is None and out["per_object"] == {}


def test_decompose_refuses_inconsistent_inputs(sims):
    scene = sims.integrating_sphere(size=8)
    with pytest.raises(ImageValueError, match="same number of passes"):
        metrics.decompose(**{**scene, "direct_passes": scene["direct_passes"][:5]})
    with pytest.raises(ImageValueError, match="local_shadowed"):
        metrics.decompose(**{**scene, "local_shadowed": scene["local"][:4]})
    bad = scene["global_passes"].copy()
    bad[2, 1, 3, 0] = np.nan
    with pytest.raises(ImageValueError, match=r"global_passes has 1 pixel with NaN.*\(2, 1, 3\)"):
        metrics.decompose(**{**scene, "global_passes": bad})
    with pytest.raises(ImageValueError, match="bounce_passes"):
        metrics.decompose(**scene, bounce_passes=scene["global_passes"])
    ids = np.zeros((8, 8), dtype=int)
    ids[0, 0] = 3
    with pytest.raises(ValueError, match="no name for object id 3"):
        metrics.decompose(**scene, object_id=ids, object_names=["background", "a"])
    with pytest.raises(TypeError, match="integer"):
        metrics.decompose(**scene, object_id=ids.astype(float))


@pytest.mark.parametrize("threads", [1, 2])
def test_bad_values_are_reported_for_the_first_bad_input_in_argument_order(sims, monkeypatch, threads):
    """Values are checked inside the blockwise sweep; whichever block fails first, the error names the
    first bad input in argument order, with its count and index, as a check before the sweep would."""
    from compare.metrics import _gap_sweep

    monkeypatch.setattr(_gap_sweep, "_BLOCK_PIXELS", 16)  # 8×8 pixels: 4 blocks
    monkeypatch.setenv("LIGHTGAP_THREADS", str(threads))
    scene = sims.integrating_sphere(size=8)
    rho = np.full_like(scene["local"], 0.5)
    local = scene["local"].copy()
    local[7, 7, 1] = np.inf  # last block
    passes = scene["global_passes"].copy()
    passes[0, 0, 0, 2] = -1.0  # first block
    with pytest.raises(ImageValueError, match=r"local has 1 pixel with NaN or infinite values.*\(7, 7\)"):
        metrics.decompose(**{**scene, "local": local, "global_passes": passes}, ambient_reflectance=rho)
    rho[5, 2, 0] = -0.1
    with pytest.raises(ImageValueError, match=r"ambient_reflectance has 1 pixel with negative.*\(5, 2\)"):
        metrics.decompose(**{**scene, "global_passes": passes}, ambient_reflectance=rho)
    with pytest.raises(ImageValueError, match=r"global_passes has 1 pixel with negative.*\(0, 0, 0\)"):
        metrics.decompose(**{**scene, "global_passes": passes})


def test_decompose_accepts_float32_passes_and_bootstrap(sims):
    scene = {k: v.astype(np.float32) for k, v in sims.integrating_sphere(albedo=0.5).items()}
    jack = metrics.decompose(**scene)
    # the images keep the passes' precision; Ḡ and its standard error are float64
    assert all(c.image.dtype == np.float32 for c in jack.components())
    assert jack.reference_standard_error.dtype == np.float64
    boot = metrics.decompose(**scene, resampling="bootstrap", resamples=300, rng_seed=1)
    assert jack.indirect.energy_fraction.value == boot.indirect.energy_fraction.value
    assert boot.indirect.energy_fraction.contains(0.5)
    assert boot.parameters["resampling"] == "bootstrap" and boot.parameters["rng_seed"] == 1
    assert jack.reference.dtype == np.float64


def test_component_diverging_map_is_symmetric_and_recorded(sims):
    scene = sims.sphere_above_plane(size=24)
    shadow = scene.pop("shadow")
    d = metrics.decompose(**scene)
    picture = d.shadowing.diverging_map()
    assert picture.image.shape == (24, 24, 3) and picture.image.dtype == np.uint8
    assert picture.vmin == -picture.vmax
    assert picture.vmax == pytest.approx(np.abs(metrics.luminance(d.shadowing.image)).max())
    # shadowing is negative: blue in the shadow, white elsewhere
    inside = picture.image[shadow].astype(int)
    assert np.all(inside[:, 2] > inside[:, 0])
    assert np.all(picture.image[~shadow] == 255)
    assert math.isfinite(d.relmse)


def _scene_with_bounces_and_ambient(sims, *, size, passes, seed):
    """The sphere above a plane with two bounce counts and an ambient reflectance everywhere."""
    scene = sims.sphere_above_plane(size=size, passes=passes)
    scene.pop("shadow")
    rng = np.random.default_rng(seed)
    G = scene["global_passes"]
    scene["bounce_passes"] = np.stack([np.abs(G * f + 0.01 * rng.standard_normal(G.shape)) for f in (0.9, 0.97)])
    rho = np.where((scene["object_id"] > 0)[..., None], np.array([0.5, 0.4, 0.3]), 0.1)
    return scene, rho


def _brute_force_shares(scene, rho, counts, epsilon=metrics.images.DEFAULT_EPSILON):
    """Every replicate's relMSE shares recomputed from its own re-weighted passes (w held at the full Ḡ).

    The noise correction of Σ w c T is Σ w Cov'(c̄, T̄), the covariance of the replicate's means from the
    paired passes: Σ_p n_p (c_p − c')(T_p − T') / ((k − 1) k) (c_p, T_p: pass p's images).
    """
    G, D, B = scene["global_passes"], scene["direct_passes"], scene["bounce_passes"]
    L, Lv = scene["local"], scene["local_shadowed"]
    w = 1.0 / (G.mean(axis=0) ** 2 + epsilon)
    T_p = G - L
    per_pass = {"gap.total": T_p, "gap.shadowing": None, "gap.ambient": None, "gap.sky_occlusion": None,
                "gap.light_shape": D - Lv, "gap.reflection": None,
                "gap.probe_reflection": None, "gap.probe_error": None, "gap.indirect": G - D, "gap.bounce": B[1] - B[0],
                "gap.bounces_beyond": G - B[-1], "ambient_fit.residual": T_p}
    out = []
    for n in counts:
        mean, cov = replicate_moments(w, n)
        t = mean(T_p)
        c = np.sum(rho * t, axis=(0, 1)) / np.sum(rho * rho, axis=(0, 1))
        den = np.sum(w * t * t) - cov(T_p, T_p)
        images = {name: (mean(x) if x is not None else Lv - L if name == "gap.shadowing" else np.zeros_like(L))
                  for name, x in per_pass.items()}
        images["ambient_fit.residual"] = t - c * rho
        out.append({name: (np.sum(w * images[name] * t) - (cov(x, T_p) if x is not None else 0.0)) / den
                    for name, x in per_pass.items()})
    return out


@pytest.mark.parametrize("resampling", ["jackknife", "bootstrap"])
def test_share_intervals_equal_brute_force_replicates(sims, resampling):
    """The shares' replicates, from per-pass sums of one sweep, are those of re-weighting the passes
    and recomputing every image: the standard errors agree to rounding."""
    scene, rho = _scene_with_bounces_and_ambient(sims, size=20, passes=5, seed=7)
    d = metrics.decompose(**scene, ambient_reflectance=rho, resampling=resampling, resamples=50, rng_seed=3)
    from compare.metrics._resampling import Resampling

    counts = Resampling(resampling, 0.95, 50, 3).counts(5)
    reps = _brute_force_shares(scene, rho, counts)
    # the same replicates by other float64 sums: each within 2γ_N·M of the other (N = 3·20², M its terms'
    # magnitude), their standard errors within 2√(r − 1) (jackknife) or 2√(R/(R − 1)) (bootstrap) times that
    r = len(counts)
    amp = 2 * math.sqrt(r - 1) if resampling == "jackknife" else 2 * math.sqrt(r / (r - 1))
    magnitude = decomposition_magnitudes(scene, d, rho)
    for c in d.components():
        name = c.name
        values = np.array([r[name] for r in reps])
        if resampling == "jackknife":
            expected = np.sqrt((len(values) - 1) / len(values) * np.sum((values - values.mean()) ** 2))
        else:
            expected = np.std(values, ddof=1)
        bound = 2 * 2 * gamma(3 * 20 * 20) * magnitude[name]["share"] * amp  # both sides' rounding
        assert abs(c.relmse_share_interval.standard_error - expected) <= bound, (
            name, c.relmse_share_interval.standard_error, expected, bound)
        assert c.relmse_share_interval.value == c.relmse_share


def test_share_interval_is_nan_when_the_jackknife_has_two_passes(sims):
    scene = sims.sphere_above_plane(size=16, passes=2)
    scene.pop("shadow")
    d = metrics.decompose(**scene)
    assert math.isfinite(d.total.relmse_share)
    assert math.isnan(d.indirect.relmse_share_interval.ci_low)
    assert math.isfinite(d.indirect.energy_fraction.ci_low)


def test_float32_passes_are_reduced_to_the_float64_results_within_rounding(sims):
    """float32 passes (the renderers' output) are reduced in float32 block by block, the sums then in float64:
    every value and interval agrees with the float64 computation far below the noise."""
    scene, rho = _scene_with_bounces_and_ambient(sims, size=64, passes=6, seed=11)
    single = {k: (v.astype(np.float32) if isinstance(v, np.ndarray) and v.dtype == np.float64 else v)
              for k, v in scene.items()}
    d64 = metrics.decompose(**{k: (v.astype(np.float32).astype(np.float64)
                                   if isinstance(v, np.ndarray) and v.dtype == np.float64 else v)
                               for k, v in scene.items()}, ambient_reflectance=rho)
    d32 = metrics.decompose(**single, ambient_reflectance=rho)
    # Not rounding-level: float32 blocks against float64, the same float32 inputs.  The energy sums take float32
    # luminance terms (≤ 4 half-ulps each) summed in float64: ≤ 4u·M ≈ 7e-7 with M ≈ 3 (abs 1e-6); the
    # share sums are float32 BLAS dots of 3·64² terms (rel 1e-4 ≈ 1.7·√N·u), the standard errors spreads
    # of those (rel 1e-3, 1e-2 for the shares' second-order replicates); the images' float32 means of 6
    # passes (≤ 7 half-ulps of |G|, rtol 1e-5) and their differences near 0 (atol 1e-6 ≈ 8u·max|G|).
    for a, b in zip(d64.components(), d32.components()):
        assert b.energy_fraction.value == pytest.approx(a.energy_fraction.value, abs=1e-6), a.name
        assert b.energy_fraction.standard_error == pytest.approx(a.energy_fraction.standard_error, rel=1e-3,
                                                                 abs=1e-9), a.name
        assert b.relmse_share == pytest.approx(a.relmse_share, rel=1e-4, abs=1e-6), a.name
        assert b.relmse_share_interval.standard_error == pytest.approx(a.relmse_share_interval.standard_error,
                                                                       rel=1e-2, abs=1e-7), a.name
        np.testing.assert_allclose(b.image, a.image, rtol=1e-5, atol=1e-6)
    assert d32.relmse == pytest.approx(d64.relmse, rel=1e-4)


# --------------------------------------------------------------------------- against noise.py

U64 = float(np.finfo(np.float64).eps) / 2.0


def _gamma(n: int) -> float:
    """γ_n = n·u/(1 − n·u): the relative rounding bound of a float64 sum of n terms, in any order."""
    return n * U64 / (1.0 - n * U64)


def test_relmse_and_shares_equal_the_noise_modules_independent_estimates(sims):
    """The decomposition's noise-corrected relMSE is the one :mod:`compare.metrics.noise` computes for L
    against the global passes, and every share is its component's noise-corrected Σ w c T over it: minus
    Σ w Cov(c̄, T̄), the covariance of the means from the paired passes (Var(Ḡ) = s² from
    :func:`noise.mean_and_standard_error` for the total: std with ddof = 1, over √P), w = 1/(Ḡ² + ε).

    Both sides sum the same 3N float64 terms (in other orders, after a few float64 products each), so they
    agree within 2·γ_{3N+8} times the magnitude of the terms summed, over the result (Higham §4.2);
    a wrong noise correction (Var(Ḡ) over P² instead of P(P − 1): 1/P of it, here ~1e-4 of the relMSE) is
    far outside."""
    from compare.metrics.images import DEFAULT_EPSILON

    scene = sims.sphere_above_plane(size=32, passes=8, sigma=0.2)
    scene.pop("shadow")
    L, Lv, Gp, Dp = scene["local"], scene["local_shadowed"], scene["global_passes"], scene["direct_passes"]
    d = metrics.decompose(**scene)
    G, s = metrics.mean_and_standard_error(Gp)
    n = G.size
    tol = 2.0 * _gamma(n + 8)
    np.testing.assert_allclose(d.reference, G, rtol=tol)
    np.testing.assert_allclose(d.reference_standard_error, s, rtol=tol)

    corrected = metrics.compute_all_with_noise(Gp, L, names=["relmse"])["relmse"].value
    raw = metrics.compute_all_with_noise(Gp, L, names=["relmse"], noise_corrected=False)["relmse"].value
    magnitude = raw + abs(raw - corrected)  # Σ w T² and Σ w s² over n: the terms the relMSE adds
    assert abs(d.relmse - corrected) <= tol * magnitude, (d.relmse, corrected, tol * magnitude)
    assert raw - corrected > 1e3 * tol * magnitude  # the correction itself is far above the rounding

    w = 1.0 / (G * G + DEFAULT_EPSILON)
    T, P = G - L, Gp.shape[0]
    D = Dp.mean(axis=0)

    def covariance(x):  # Σ w Cov(x̄, T̄) from the paired passes, and the magnitude of its terms
        products = w * ((x - x.mean(axis=0)) * (Gp - G)).sum(axis=0) / (P * (P - 1))
        return float(products.sum()), float(np.abs(products).sum())

    assert abs(covariance(Gp)[0] - float(np.sum(w * s * s))) <= tol * covariance(Gp)[1]
    for c, image, passes in ((d.total, T, Gp - L), (d.shadowing, Lv - L, None), (d.light_shape, D - Lv, Dp - Lv),
                             (d.indirect, G - D, Gp - Dp)):
        cov, cov_terms = covariance(passes) if passes is not None else (0.0, 0.0)
        expected = (float(np.sum(w * image * T)) - cov) / n / corrected
        terms = (float(np.sum(w * np.abs(image * T))) + cov_terms) / n / corrected + abs(expected) * magnitude / corrected
        assert abs(c.relmse_share - expected) <= tol * terms, (c.name, c.relmse_share, expected, tol * terms)
    assert d.total.relmse_share == 1.0 or abs(d.total.relmse_share - 1.0) <= tol * (1 + magnitude / corrected)


def _share_coverage(trials: int, seed: int) -> dict[str, float]:
    """Fraction of ``trials`` simulations whose 95 % share interval holds the true share, per component.

    The sphere above a plane with a soft shadow (D = Lv + 0.3 (L − Lv): light reaches into the
    shadow) and 5 % interreflection; the true shares are Σ w c T / Σ w T² of the noise-free images,
    w = 1/(G² + ε) at the true G; every trial draws 8 new passes of D and G (10 % noise per pass).
    """
    from compare.metrics.images import DEFAULT_EPSILON

    base = sims_module().sphere_above_plane(size=16, passes=8)
    L, Lv, shadow = base["local"], base["local_shadowed"], base["shadow"]
    D = Lv + 0.3 * (L - Lv)
    G = D + 0.05 * L + np.where(shadow[..., None], 0.02, 0.0)
    w, T = 1.0 / (G * G + DEFAULT_EPSILON), G - L
    truth = {name: float(np.sum(w * c * T) / np.sum(w * T * T))
             for name, c in (("gap.shadowing", Lv - L), ("gap.light_shape", D - Lv), ("gap.indirect", G - D))}
    assert min(abs(v) for v in truth.values()) > 0.05  # no share is 0: the intervals' linear part dominates
    rng = np.random.default_rng(seed)
    hits = dict.fromkeys(truth, 0)
    noisy = sims_module().noisy_passes
    for _ in range(trials):
        d = metrics.decompose(local=L, local_shadowed=Lv, direct_passes=np.abs(noisy(D, 0.1, 8, rng)),
                              global_passes=np.abs(noisy(G, 0.1, 8, rng)))
        for c in (d.shadowing, d.light_shape, d.indirect):
            interval = c.relmse_share_interval
            hits[c.name] += interval.ci_low <= truth[c.name] <= interval.ci_high
    return {name: h / trials for name, h in hits.items()}


def sims_module():
    from . import conftest

    return conftest


def test_share_intervals_cover_the_true_shares_at_their_confidence():
    """Two-sided coverage of the 95 % share intervals over 600 seeded simulations.

    The jackknife-t interval (w held at Ḡ) is approximate: its coverage is taken to lie in [0.93, 0.97].
    Over 600 trials the observed rate then lies within ±3 binomial standard deviations of that
    (√(0.93·0.07/600) = 1.0 %, √(0.97·0.03/600) = 0.7 %): [0.90, 0.99].  An interval twice too narrow
    covers ~72 %, one twice too wide ~99.8 % (Student's t, 7 degrees of freedom)."""
    coverage = _share_coverage(600, seed=1)
    for name, rate in coverage.items():
        assert 0.90 <= rate <= 0.99, (name, rate)


@pytest.mark.slow
def test_share_intervals_cover_the_true_shares_at_their_confidence_closely():
    """As above with 6000 trials: the rate within ±3 sd (0.32 %, 0.24 %) of [0.935, 0.965], i.e. [0.925, 0.972];
    an interval 1.5× too wide (99.1 %) fails here."""
    coverage = _share_coverage(6000, seed=2)
    for name, rate in coverage.items():
        assert 0.925 <= rate <= 0.972, (name, rate)
