"""The registry of metrics and its dispatcher."""

from __future__ import annotations

import numpy as np
import pytest

from compare import metrics


@pytest.fixture
def pair(sims):
    reference = sims.smooth_image(16, seed=5)
    return reference, reference * 1.1 + 0.01


def test_registry_metadata_is_complete_and_read_only():
    assert {"mse", "rmse", "mae", "relmse", "mrse", "smape", "psnr", "energy_ratio", "ssim", "flip_hdr",
            "flip_ldr", "delta_e_2000", "delta_e_itp"} <= set(metrics.METRICS)
    for name, spec in metrics.METRICS.items():
        assert spec.name == name
        assert spec.domain in ("linear", "display")
        assert isinstance(spec.has_map, bool) and isinstance(spec.lower_is_better, bool)
    assert metrics.METRICS["ssim"].lower_is_better is False
    assert metrics.METRICS["psnr"].required_options == ("peak",)
    with pytest.raises(TypeError):
        metrics.METRICS["new"] = metrics.METRICS["mse"]  # type: ignore[index]


def test_compute_unknown_metric_names_the_valid_ones(pair):
    with pytest.raises(ValueError) as info:
        metrics.compute("CIE 2000", *pair)
    message = str(info.value)
    assert "'CIE 2000'" in message
    for name in metrics.METRICS:
        assert name in message


def test_compute_metric_names_are_case_insensitive(pair):
    assert metrics.compute("MSE", *pair).name == "mse"
    assert metrics.compute("Flip_HDR", *pair).name == "flip_hdr"


def test_compute_unknown_option_names_the_valid_ones(pair):
    with pytest.raises(TypeError, match="epsilon"):
        metrics.compute("relmse", *pair, epsilom=1.0)
    with pytest.raises(TypeError, match="peak"):
        metrics.compute("psnr", *pair)


def test_compute_matches_the_functions(pair):
    for name, spec in metrics.METRICS.items():
        options = {"peak": 3.0} if name == "psnr" else {}
        via_registry = metrics.compute(name, *pair, **options)
        direct = spec.function(*pair, **options)
        assert via_registry.name == direct.name == name
        assert via_registry.value == direct.value, name
        assert (via_registry.map is None) == (not spec.has_map), name


def test_compute_all_shares_options_and_skips_psnr_without_peak(pair):
    results = metrics.compute_all(*pair, epsilon=0.5)
    assert "psnr" not in results
    assert results["relmse"].parameters["epsilon"] == 0.5
    assert results["smape"].parameters["epsilon"] == 0.5
    assert "psnr" in metrics.compute_all(*pair, peak=1.0)
    with pytest.raises(TypeError, match="peak"):
        metrics.compute_all(*pair, names=["psnr"])
    with pytest.raises(TypeError, match="no selected metric takes option 'epsilon'"):
        metrics.compute_all(*pair, names=["mse"], epsilon=1.0)


def test_compute_all_equals_separate_computation(pair):
    together = metrics.compute_all(*pair, peak=2.0)
    for name, result in together.items():
        alone = metrics.compute(name, *pair, **({"peak": 2.0} if name == "psnr" else {}))
        # the same per-pixel terms, summed in other groupings: 2γ_N ≈ 2e-13 relative for 3·16² terms of one sign
        # (every error here is > 0: test = 1.1·r + 0.01); the maps' entries by a few u of the largest one
        assert result.value == pytest.approx(alone.value, rel=1e-12, abs=0), name
        if result.map is not None:
            floor = 8 * np.finfo(np.float64).eps * float(np.abs(alone.map).max())
            np.testing.assert_allclose(result.map, alone.map, rtol=1e-12, atol=floor)
