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


def test_registry_carries_what_the_pipeline_and_report_need():
    """The pipeline's and report's tables, now derived from the registry (the values they had)."""
    assert metrics.pipeline_metrics("linear") == ("mse", "relmse", "smape", "energy_ratio")
    assert metrics.pipeline_metrics("display") == ("ssim", "flip_hdr", "flip_ldr", "delta_e_2000", "delta_e_itp")
    assert metrics.map_ranges() == {"ssim": (1.0, 0.0), "flip_hdr": (0.0, 1.0), "flip_ldr": (0.0, 1.0),
                                    "delta_e_2000": (0.0, 10.0), "delta_e_itp": (0.0, 20.0)}
    assert [n for n, s in metrics.METRICS.items() if s.key] == ["relmse", "energy_ratio", "flip_hdr"]
    assert {n: metrics.METRICS[n].title for n in ("relmse", "flip_hdr", "energy_ratio")} == {
        "relmse": "relMSE", "flip_hdr": "HDR-FLIP", "energy_ratio": "energy ratio"}
    for spec in metrics.METRICS.values():
        direction = "higher is better" if not spec.lower_is_better else "lower is better"
        assert direction in spec.help or spec.name == "energy_ratio", spec.name
        assert spec.terms if spec.domain == "linear" else not spec.terms


def _max_abs_kernel(pair, *, scale: float = 1.0):
    from compare.metrics import MetricResult

    d = np.abs(pair.test - pair.reference).max(axis=-1) * scale
    return MetricResult("max_abs", float(d.max()), d, {"domain": "linear", "scale": scale})


def _max_abs(reference, test, *, scale: float = 1.0):
    from compare.metrics.pair import Pair

    return _max_abs_kernel(Pair(reference, test), scale=scale)


def _encoded_mean_kernel(pair, *, display=metrics.DisplayModel()):
    from compare.metrics import MetricResult

    ref, test = pair.display(display)
    d = np.abs(test.encoded - ref.encoded).mean(axis=-1)
    return MetricResult("encoded_difference", float(d.mean()), d, {"domain": "display", "display": display.to_dict()})


@pytest.fixture
def new_metrics():
    specs = [
        metrics.MetricSpec("max_abs", _max_abs, _max_abs_kernel, "linear", True, True, 0.0, "radiance",
                           "largest absolute difference", title="max |x − r|",
                           help="largest channel difference [radiance]; lower is better", key_rank=65,
                           in_pipeline=True),
        metrics.MetricSpec("encoded_difference", _encoded_mean_kernel, _encoded_mean_kernel, "display", True, True,
                           0.0, "1", "mean encoded difference", title="encoded Δ",
                           help="mean |Δ| of the encoded display values [1]; lower is better",
                           map_range=(0.0, 0.5), in_pipeline=True, layers=("encoded",)),
    ]
    for spec in specs:
        metrics.register_metric(spec)
    try:
        yield specs
    finally:
        for spec in specs:
            metrics.unregister_metric(spec.name)


def test_a_registered_metric_is_computed_everywhere_without_editing_another_file(new_metrics, pair, sims):
    reference, test = pair
    assert metrics.compute("MAX_ABS", reference, test).value == pytest.approx(np.abs(test - reference).max())
    together = metrics.compute_all(reference, test)
    assert list(together)[-2:] == ["max_abs", "encoded_difference"]
    assert together["encoded_difference"].value == pytest.approx(
        metrics.compute("encoded_difference", reference, test).value, rel=1e-15)
    assert metrics.compute_all(reference, test, names=["max_abs", "mse"], scale=2.0)["max_abs"].parameters["scale"] == 2
    # against passes: no one-sweep formula, so the interval comes from recomputing it on every replicate
    passes = sims.noisy_passes(reference, 0.1, 4, np.random.default_rng(2))
    noisy = metrics.compute_all_with_noise(passes, test)
    assert "max_abs" in noisy and "encoded_difference" not in noisy  # display metrics only when named
    r = noisy["max_abs"]
    assert r.ci_low <= r.value <= r.ci_high and r.explained_by_noise is None
    assert r.parameters["passes"] == 4 and r.parameters["noise_corrected"] is False
    named = metrics.compute_all_with_noise(passes, test, names=["encoded_difference", "relmse"])
    assert list(named) == ["encoded_difference", "relmse"]
    # what the pipeline and the report read
    assert metrics.pipeline_metrics("linear")[-1] == "max_abs"
    assert metrics.map_ranges()["encoded_difference"] == (0.0, 0.5)
    assert metrics.key_names()[-4:] == ("relmse", "max_abs", "flip_hdr", "energy_ratio")  # by key_rank
    assert metrics.titles()["max_abs"] == "max |x − r|"


def test_register_metric_refuses_an_inconsistent_entry():
    base = dict(name="new_metric", function=_max_abs, kernel=_max_abs_kernel, domain="linear", has_map=True,
                lower_is_better=True, identical_value=0.0, unit="1", description="d", help="h")
    for change, message in [({"name": "mse"}, "already registered"), ({"name": "New"}, "lower case"),
                            ({"domain": "hdr"}, "unknown domain"), ({"help": ""}, "one line"),
                            ({"map_range": (0.0, 0.0)}, "distinct"), ({"has_map": False, "map_range": (0, 1)}, "map"),
                            ({"terms": ("cube",)}, "terms"), ({"layers": ("encoded",)}, "layers"),
                            ({"kernel": None}, "callable")]:
        with pytest.raises((ValueError, TypeError), match=message):
            metrics.register_metric(metrics.MetricSpec(**{**base, **change}))
    assert "new_metric" not in metrics.METRICS
    with pytest.raises(ValueError, match="built in"):
        metrics.unregister_metric("mse")
