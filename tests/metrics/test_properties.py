"""Properties that hold for any input (hypothesis, few examples to stay fast)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from compare import metrics

from .test_parallel import decomposition_magnitudes, gamma

seeds = st.integers(min_value=0, max_value=2**32 - 1)


def _images(seed: int, shape=(6, 5, 3)):
    rng = np.random.default_rng(seed)
    return tuple(rng.uniform(0.0, 3.0, shape) * rng.uniform(0.0, 1.0, (1, 1, 3)) for _ in range(2))


@settings(max_examples=25, deadline=None)
@given(seed=seeds, scale=st.floats(min_value=0.05, max_value=20.0))
def test_linear_metrics_scale_as_their_units(seed, scale):
    """Scaling both images by s: MSE × s², MAE × s, energy ratio and SMAPE (ε → s·ε) unchanged."""
    reference, test = _images(seed)
    base = metrics.compute_all(reference, test, names=["mse", "mae", "energy_ratio"])
    scaled = metrics.compute_all(scale * reference, scale * test, names=["mse", "mae", "energy_ratio"])
    # float64: scaling rounds each term by a few u·(|x| + |r|)/|x − r|, ≲ 1e-14 summed over these images
    assert scaled["mse"].value == pytest.approx(scale ** 2 * base["mse"].value, rel=1e-9)
    assert scaled["mae"].value == pytest.approx(scale * base["mae"].value, rel=1e-9)
    assert scaled["energy_ratio"].value == pytest.approx(base["energy_ratio"].value, rel=1e-9)
    assert metrics.smape(scale * reference, scale * test, epsilon=scale * 1e-2).value == pytest.approx(
        metrics.smape(reference, test).value, rel=1e-9)


@settings(max_examples=25, deadline=None)
@given(seed=seeds)
def test_smape_is_symmetric_and_bounded(seed):
    reference, test = _images(seed)
    a, b = metrics.smape(reference, test).value, metrics.smape(test, reference).value
    assert a == pytest.approx(b, rel=1e-12) and 0.0 <= a < 1.0


@settings(max_examples=15, deadline=None)
@given(seed=seeds, passes=st.integers(min_value=2, max_value=6))
def test_gap_components_always_add_up(seed, passes):
    """For any local, shadowed, direct and global images: total = shadowing + light shape + indirect,
    for the images, the energy fractions, and (when the error is positive) the error shares."""
    rng = np.random.default_rng(seed)
    shape = (5, 7, 3)
    local, shadowed = rng.uniform(0, 2, shape), rng.uniform(0, 2, shape)
    direct = rng.uniform(0, 2, (passes,) + shape)
    d = metrics.decompose(local=local, local_shadowed=shadowed, direct_passes=direct,
                          global_passes=rng.uniform(0, 3, (passes,) + shape),
                          object_id=rng.integers(0, 3, shape[:2]))
    # float64 throughout: the images within 6 roundings of values ≤ 3; the fractions and shares within 2γ_N of
    # their terms' magnitudes (tests/metrics/test_parallel.py), which grow as the noise-corrected error → 0
    np.testing.assert_allclose(d.total.image, d.shadowing.image + d.light_shape.image + d.indirect.image,
                               rtol=0, atol=8 * np.finfo(np.float64).eps * 3.0)
    parts = (d.shadowing, d.light_shape, d.indirect)
    scene = {"local": local, "local_shadowed": shadowed, "direct_passes": direct}
    m = decomposition_magnitudes(scene, d)
    bound = 2 * gamma(int(np.prod(shape)))
    assert sum(c.energy_fraction.value for c in parts) == pytest.approx(
        d.total.energy_fraction.value, abs=4 * bound * m["gap.total"]["energy"])
    if d.relmse > 0:
        assert sum(c.relmse_share for c in parts) == pytest.approx(1.0, abs=2 * bound * sum(m[c.name]["share"] for c in parts))
    for c in d.components():
        assert c.energy_fraction.ci_low <= c.energy_fraction.value <= c.energy_fraction.ci_high
