"""The decomposition with local images given as passes paired with the reference's, and the sky's components.

The pipeline renders pass p of every local image at the film samples of the
reference's pass p (docs/design.md §2): where both model the same light they
are equal sample by sample, and the rest of each pass's difference is
transport and Monte Carlo noise. Simulated here with numpy: a pixel's
"sampling" deviation a_p (which sub-pixel points pass p took) is shared by
every image of pass p; the reference adds its own Monte Carlo noise.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare import metrics
from compare.metrics import components as comp
from compare.metrics._resampling import Resampling
from compare.metrics.display import luminance

from .conftest import replicate_moments
from .test_parallel import gamma

SIZE = 16


def _truth(seed: int = 0) -> dict[str, np.ndarray]:
    """Noise-free images of a point-lit, sky-lit object with a shadow, an area light's soft edge and interreflection.

    E emission (0 here), A the ambient term ρ_a·L_a, X the exact unoccluded sky, V the sky's visibility
    (ambient occlusion), P the point light's term, S the point light's shadow (0 or 1), Q an area light's
    shape (what its soft edge adds beyond a point), I the indirect light.
    """
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:SIZE, 0:SIZE] / (SIZE - 1.0)
    base = np.stack([0.6 + 0.3 * x, 0.5 + 0.2 * y, 0.4 + 0.1 * x * y], axis=-1)
    A = 0.08 * base
    X = 0.1 * base * (1.0 + 0.3 * (x - 0.5))[..., None]  # the lobe's albedo varies with the view angle
    V = (0.55 + 0.45 * y)[..., None] * np.ones(3)
    P = base * (0.5 + x)[..., None]
    S = ((x - 0.6) ** 2 + (y - 0.6) ** 2 > 0.05).astype(float)[..., None] * np.ones(3)
    Q = 0.03 * base * np.exp(-((x - 0.3) ** 2 + (y - 0.3) ** 2) / 0.02)[..., None]
    I = 0.2 * base * (1.0 + 0.2 * rng.uniform(size=(SIZE, SIZE, 1)))
    return {"A": A, "X": X, "V": V, "P": P, "S": S, "Q": Q, "I": I}


def _passes(t: dict[str, np.ndarray], rng: np.random.Generator, passes: int, sampling: float = 0.15,
            noise: float = 0.08) -> dict[str, np.ndarray]:
    """The decomposition's inputs, pass by pass.

    a_p, b_p: the pass's sampling deviations (its film points) of the lit and the sky terms, the same in every
    image of pass p (uniform, standard deviation ``sampling``: bounded, so every image stays positive);
    n_p: the reference's own Monte Carlo noise (independent per image).
    """
    shape = (passes,) + t["P"].shape
    half = math.sqrt(3.0) * sampling
    a = rng.uniform(-half, half, shape)
    b = rng.uniform(-half, half, shape)

    def mc():
        return noise * rng.standard_normal(shape)

    lit = t["P"] * (1.0 + a)
    sky = t["X"] * (1.0 + b)
    L = t["A"] + lit
    Lv = t["A"] + lit * t["S"]
    Lx = Lv - t["A"] + sky
    Ls = sky
    Ds = sky * t["V"] * (1.0 + mc())
    D = lit * t["S"] + Ds + t["Q"] * (1.0 + mc())
    G = D + t["I"] * (1.0 + mc())
    return {"local": L, "local_shadowed": Lv, "local_exact_sky": Lx, "local_sky": Ls, "sky_passes": Ds,
            "direct_passes": D, "global_passes": G}


def _true_fractions(t: dict[str, np.ndarray]) -> dict[str, float]:
    """Each component's energy fraction of the noise-free images (the expectation of every pass)."""
    L = t["A"] + t["P"]
    Lv = t["A"] + t["P"] * t["S"]
    Lx = Lv - t["A"] + t["X"]
    Ds = t["X"] * t["V"]
    D = t["P"] * t["S"] + Ds + t["Q"]
    G = D + t["I"]
    images = {"local": L, "local_shadowed": Lv, "local_exact_sky": Lx, "local_sky": t["X"], "sky_direct": Ds,
              "direct": D, "global": G}
    total = luminance(G).sum()
    return {c.name: float(luminance(c.evaluate(images)).sum() / total)
            for c in metrics.components_for(0, images=images)
            if (c.spec.additive or c.name == comp.TOTAL) and c.terms}  # W − Lv is 0 without Whitted's image


def test_every_component_is_what_its_name_says_when_the_sides_share_their_samples():
    """The components recover the simulated causes: the ambient term's own error Σ Y(X − A), the sky's
    occlusion Σ Y(X·V − X), the area light's shape Σ Y(Q), the point light's shadow, the indirect light; the
    additive ones sum to the total exactly, image by image."""
    t = _truth()
    d = metrics.decompose(**_passes(t, np.random.default_rng(5), 8))
    truth = _true_fractions(t)
    for c in d.components():
        if c.name in truth:
            assert c.energy_fraction.contains(truth[c.name]), (c.name, c.energy_fraction, truth[c.name])
    G = luminance(t["A"] + t["P"] * t["S"] - t["A"] + t["X"] * t["V"] + t["Q"] + t["I"]).sum()
    assert truth["gap.ambient"] == pytest.approx(luminance(t["X"] - t["A"]).sum() / G, rel=1e-12)
    assert truth["gap.sky_occlusion"] == pytest.approx(luminance(t["X"] * (t["V"] - 1)).sum() / G, rel=1e-12)
    assert truth["gap.light_shape"] == pytest.approx(luminance(t["Q"]).sum() / G, rel=1e-12)
    parts = sum(c.image for c in d.components() if c.spec.additive)
    images = [np.abs(x).max() for x in _passes(t, np.random.default_rng(5), 8).values()]
    np.testing.assert_allclose(parts, d.total.image, rtol=0, atol=16 * np.finfo(float).eps * max(images))


def test_what_the_samples_share_cancels_pass_by_pass():
    """Without an area light (Q = 0) the direct light beyond the sky is the local model's, sample by sample:
    light shape is 0 in every pass, so its value and its whole interval are 0 to rounding, however noisy the
    sampling; the ambient term (deterministic but for the sky's sampling) has an interval that excludes 0."""
    t = _truth()
    t["Q"] = np.zeros_like(t["Q"])
    given = _passes(t, np.random.default_rng(6), 8, sampling=0.4)
    d = metrics.decompose(**given)
    ls = d.light_shape.energy_fraction
    # per pass, (D − Ds) − (Lx − Ls) adds and subtracts values ≤ M: a few ε of M per pixel, over Σ Y(G)
    m = max(float(np.abs(x).max()) for x in given.values())
    bound = 8 * np.finfo(float).eps * m * 3 * SIZE * SIZE / float(luminance(given["global_passes"].mean(0)).sum())
    assert abs(ls.value) <= bound and abs(ls.ci_low) <= bound and abs(ls.ci_high) <= bound, (ls, bound)
    assert not d.ambient.energy_fraction.explained_by_noise


def test_without_the_skys_images_light_shape_is_D_minus_Lv_and_the_sky_components_vanish():
    t = _truth()
    given = _passes(t, np.random.default_rng(7), 6)
    lean = {k: v for k, v in given.items() if k not in ("local_exact_sky", "local_sky", "sky_passes")}
    d = metrics.decompose(**lean)
    assert d.ambient.energy_fraction.value == 0.0 and d.sky_occlusion.energy_fraction.value == 0.0
    assert not d.ambient.image.any() and d.ambient.relmse_share == 0.0
    expected = lean["direct_passes"].mean(axis=0) - lean["local_shadowed"].mean(axis=0)
    np.testing.assert_allclose(d.light_shape.image, expected, rtol=0, atol=8 * np.finfo(float).eps)


def _coverage(trials: int, seed: int) -> dict[str, float]:
    t = _truth()
    truth = _true_fractions(t)
    rng = np.random.default_rng(seed)
    hits = dict.fromkeys(truth, 0)
    for _ in range(trials):
        d = metrics.decompose(**_passes(t, rng, 8))
        for c in d.components():
            if c.name in hits:
                hits[c.name] += c.energy_fraction.contains(truth[c.name])
    return {name: h / trials for name, h in hits.items()}


def test_component_intervals_cover_their_true_values_at_their_confidence():
    """Two-sided coverage of every component's 95 % interval over 500 simulations with paired passes.

    A ratio of sums linear in the passes, jackknife over 8 passes: its coverage taken to lie in
    [0.93, 0.97]; over 500 trials the observed rate lies within ±3 binomial sd (1.1 %, 0.8 %) of that:
    [0.90, 0.99]. An interval that ignored the pairing (the sampling deviations, here larger than the
    Monte Carlo noise, counted twice or not at all) falls outside on one side or the other.
    """
    coverage = _coverage(500, seed=11)
    for name, rate in coverage.items():
        assert 0.90 <= rate <= 0.99, (name, rate, coverage)


@pytest.mark.slow
def test_component_intervals_cover_their_true_values_closely():
    """As above with 5000 trials: within ±3 sd (0.35 %, 0.24 %) of [0.935, 0.965], i.e. [0.925, 0.972]."""
    coverage = _coverage(5000, seed=12)
    for name, rate in coverage.items():
        assert 0.925 <= rate <= 0.972, (name, rate, coverage)


def _brute_force(given: dict[str, np.ndarray], parts, counts: np.ndarray,
                 epsilon: float = metrics.images.DEFAULT_EPSILON) -> list[dict]:
    """Every replicate's shares from its own re-weighted passes: (Σ w c' T' − Σ w Cov'(c, T)) over the
    total's (Σ w T'² − Σ w Var'(T)), c_p and T_p each pass's images, w held at the full Ḡ."""
    per_pass = {spec.name: given[spec.argument] for spec in comp.IMAGES.values() if spec.argument in given}
    w = 1.0 / (per_pass["global"].mean(axis=0) ** 2 + epsilon)
    total = next(c for c in parts if c.name == comp.TOTAL)
    T_p = total.evaluate(per_pass)
    out = []
    for n in counts:
        mean, cov = replicate_moments(w, n)
        den = np.sum(w * mean(T_p) ** 2) - cov(T_p, T_p)
        shares = {}
        for c in parts:
            c_p = c.evaluate(per_pass)
            shares[c.name] = (np.sum(w * mean(c_p) * mean(T_p)) - cov(c_p, T_p)) / den
        out.append(shares)
    return out


@pytest.mark.parametrize("resampling", ["jackknife", "bootstrap"])
def test_share_replicates_with_paired_local_passes_equal_brute_force(resampling):
    """The shares' replicates from one sweep's per-pass sums, with every local image noisy and paired, equal
    recomputing each replicate from its re-weighted passes: standard errors within rounding."""
    t = _truth()
    given = _passes(t, np.random.default_rng(9), 5)
    d = metrics.decompose(**given, resampling=resampling, resamples=40, rng_seed=2)
    names = [spec.name for spec in comp.IMAGES.values() if spec.argument in given]
    parts = [c for c in metrics.components_for(0, images=names) if c.terms and c.fit is None]
    counts = Resampling(resampling, 0.95, 40, 2).counts(5)
    reps = _brute_force(given, parts, counts)
    full = _brute_force(given, parts, np.ones((1, 5)))[0]
    r = len(counts)
    amp = 2 * math.sqrt(r - 1) if resampling == "jackknife" else 2 * math.sqrt(r / (r - 1))
    for c in d.components():
        if c.name not in reps[0]:
            continue
        values = np.array([x[c.name] for x in reps])
        expected = (np.sqrt((r - 1) / r * np.sum((values - values.mean()) ** 2)) if resampling == "jackknife"
                    else np.std(values, ddof=1))
        # the two computations sum the same ~3N float64 products in other orders (N = 16² pixels), each share's
        # terms of magnitude ≲ 10 (shares of a few units): 2·2γ_N of that, amplified by the interval's spread
        bound = 2 * 2 * gamma(3 * SIZE * SIZE * 8) * 10 * amp
        assert abs(c.relmse_share_interval.standard_error - expected) <= bound, (c.name, expected, bound)
        assert c.relmse_share == pytest.approx(full[c.name], abs=bound)
