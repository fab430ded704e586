"""Image metrics: closed forms, published values and the behaviour of identical images."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from compare import metrics
from compare.metrics import DisplayModel
from compare.metrics.display import srgb_encode

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour


@pytest.fixture
def pair(sims):
    reference = sims.smooth_image(24, seed=1)
    return reference, 0.8 * reference


def test_identical_images_give_zero_errors(sims):
    """Two identical images: every error is 0, SSIM is 1, PSNR is inf, FLIP is 0, ΔE is 0."""
    image = sims.smooth_image(24, seed=2)
    results = metrics.compute_all(image, image.copy(), peak=2.0)
    assert set(results) == set(metrics.METRICS)
    for name, result in results.items():
        spec = metrics.METRICS[name]
        assert result.value == spec.identical_value, name
        if result.map is not None:
            expected = 1.0 if name == "ssim" else 0.0
            np.testing.assert_allclose(result.map, expected, atol=1e-12, err_msg=name)  # 0 or 1 but for a few ε₆₄


def test_scaled_test_image_gives_energy_ratio_and_closed_form_relmse(pair):
    """test = 0.8 · reference: energy ratio 0.8 and relMSE = mean(0.04 r² / (r² + ε)) in closed form."""
    reference, test = pair
    eps = 1e-2
    # float64 means of N = 3·24² positive terms, here and in numpy: each within γ_N ≈ 2e-13 (and a few u per
    # term): rel 1e-12 on every closed form below
    assert metrics.energy_ratio(reference, test).value == pytest.approx(0.8, rel=1e-12)
    expected = np.mean(0.04 * reference ** 2 / (reference ** 2 + eps))
    assert metrics.relmse(reference, test, epsilon=eps).value == pytest.approx(expected, rel=1e-12)
    expected_pbrt = np.mean(0.04 * reference ** 2 / (reference + eps) ** 2)
    assert metrics.mrse(reference, test, epsilon=eps).value == pytest.approx(expected_pbrt, rel=1e-12)
    # |x − r| / (x + r + ε) = 0.2 r / (1.8 r + ε)
    assert metrics.smape(reference, test).value == pytest.approx(
        np.mean(0.2 * reference / (1.8 * reference + 1e-2)), rel=1e-12)
    assert metrics.mae(reference, test).value == pytest.approx(np.mean(0.2 * reference), rel=1e-12)
    assert metrics.mse(reference, test).value == pytest.approx(np.mean(0.04 * reference ** 2), rel=1e-12)
    assert metrics.rmse(reference, test).value == pytest.approx(np.sqrt(np.mean(0.04 * reference ** 2)), rel=1e-12)


def test_relmse_epsilon_is_recorded_and_changes_value(pair):
    reference, test = pair
    small, large = metrics.relmse(reference, test, epsilon=1e-4), metrics.relmse(reference, test, epsilon=1.0)
    assert small.parameters["epsilon"] == 1e-4 and large.parameters["epsilon"] == 1.0
    assert small.value > large.value


def test_psnr_of_constant_offset_is_closed_form(sims):
    """test = reference + δ everywhere: MSE = δ², PSNR = 10 log10(peak² / δ²) = 20 log10(peak / δ)."""
    reference = sims.smooth_image(16, seed=3)
    result = metrics.psnr(reference, reference + 0.1, peak=4.0)
    assert result.value == pytest.approx(20.0 * np.log10(4.0 / 0.1), rel=1e-12)
    assert result.parameters["peak"] == 4.0


def test_psnr_requires_explicit_peak(pair):
    reference, test = pair
    with pytest.raises(TypeError):
        metrics.psnr(reference, test)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="peak"):
        metrics.psnr(reference, test, peak=0.0)


def test_energy_ratio_uses_rec709_luminance():
    """A pure-green test against a pure-red reference of equal radiance: ratio 0.7152 / 0.2126."""
    reference = np.zeros((4, 4, 3))
    reference[..., 0] = 1.0
    test = np.zeros((4, 4, 3))
    test[..., 1] = 1.0
    assert metrics.energy_ratio(reference, test).value == pytest.approx(0.7152 / 0.2126, rel=1e-12)


def test_delta_e_2000_matches_sharma_2005_pairs():
    """CIEDE2000 of the pairs of Sharma, Wu and Dalal (2005), "The CIEDE2000 color-difference formula:
    implementation notes, supplementary test data, and mathematical observations", Color Res. Appl.
    30(1), Table 1 (as in colour-science's test_delta_E_CIE2000_Sharma2004).

    The L*a*b* pairs are turned into display-linear sRGB through XYZ (D65), shown with the ``clip``
    display model at exposure 0 (display-linear = radiance), and only pairs inside the sRGB gamut are
    kept; the metric's per-pixel map must give back the published ΔE₀₀.
    """
    pairs = [  # (Lab 1, Lab 2, ΔE00) from Table 1
        ((50.0000, 0.0000, 0.0000), (50.0000, -1.0000, 2.0000), 2.3669),
        ((50.0000, -1.0000, 2.0000), (50.0000, 0.0000, 0.0000), 2.3669),
        ((50.0000, 2.4900, -0.0010), (50.0000, -2.4900, 0.0009), 7.1792),
        ((50.0000, 2.4900, -0.0010), (50.0000, -2.4900, 0.0012), 7.2195),
        ((50.0000, -0.0010, 2.4900), (50.0000, 0.0009, -2.4900), 4.8045),
        ((50.0000, 2.5000, 0.0000), (50.0000, 0.0000, -2.5000), 4.3065),
        ((50.0000, 2.5000, 0.0000), (73.0000, 25.0000, -18.0000), 27.1492),
        ((50.0000, 2.5000, 0.0000), (61.0000, -5.0000, 29.0000), 22.8977),
        ((50.0000, 2.5000, 0.0000), (56.0000, -27.0000, -3.0000), 31.9030),
        ((50.0000, 2.5000, 0.0000), (58.0000, 24.0000, 15.0000), 19.4535),
        ((50.0000, 2.5000, 0.0000), (50.0000, 3.1736, 0.5854), 1.0000),
        ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
        ((63.0109, -31.0961, -5.8663), (62.8187, -29.7946, -4.0864), 1.2630),
        ((61.2901, 3.7196, -5.3901), (61.4292, 2.2480, -4.9620), 1.8731),
        ((35.0831, -44.1164, 3.7933), (35.0232, -40.0716, 1.5901), 1.8645),
        ((90.8027, -2.0831, 1.4410), (91.1528, -1.6435, 0.0447), 1.4441),
        ((90.9257, -0.5406, -0.9208), (88.6381, -0.8985, -0.7239), 1.5381),
        ((6.7747, -0.2908, -2.4247), (5.8714, -0.0985, -2.2286), 0.6377),
    ]
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    # The exact inverse of the RGB → XYZ matrix the metric uses, so that the round trip is exact.
    xyz_to_rgb = np.linalg.inv(srgb.matrix_RGB_to_XYZ)

    def to_rgb(lab):
        return xyz_to_rgb @ colour.Lab_to_XYZ(np.array(lab), srgb.whitepoint)

    kept = [(to_rgb(a), to_rgb(b), d) for a, b, d in pairs]
    kept = [(a, b, d) for a, b, d in kept if np.all((a >= 0) & (a <= 1) & (b >= 0) & (b <= 1))]
    assert len(kept) >= 8  # enough of the table lies in the sRGB gamut to be a real check
    reference = np.stack([a for a, _, _ in kept])
    test = np.stack([b for _, b, _ in kept])
    result = metrics.delta_e_2000(reference, test, display=DisplayModel(tone_mapper="clip"))
    np.testing.assert_allclose(result.map, [d for _, _, d in kept], atol=1e-4)


def test_delta_e_itp_is_zero_for_identical_and_grows_with_paper_white(pair):
    """ΔE ITP works on absolute luminance: the same relative difference is larger on a brighter display."""
    reference, test = pair
    dim = metrics.delta_e_itp(reference, test, display=DisplayModel(paper_white=80.0))
    bright = metrics.delta_e_itp(reference, test, display=DisplayModel(paper_white=400.0))
    assert metrics.delta_e_itp(reference, reference).value == 0.0
    assert 0.0 < dim.value < bright.value
    assert bright.parameters["display"]["paper_white"] == 400.0


def test_display_metrics_record_the_display_model(pair):
    reference, test = pair
    model = DisplayModel(exposure=-1.5, tone_mapper="reinhard", paper_white=203.0)
    results = metrics.compute_all(reference, test, display=model)
    for name, result in results.items():
        if metrics.METRICS[name].domain == "display":
            assert result.parameters["display"] == model.to_dict(), name
    assert results["ssim"].parameters["data_range"] == 1.0
    assert results["flip_hdr"].parameters["tone_mapper"] == "Reinhard"
    assert results["flip_hdr"].parameters["num_exposures"] >= 1


def test_display_metrics_grow_with_the_error(sims):
    """Larger errors give larger FLIP and ΔE, and lower SSIM."""
    reference = sims.smooth_image(32, seed=4, high=0.8)
    mild, strong = 0.9 * reference, 0.5 * reference
    for name in ("flip_hdr", "flip_ldr", "delta_e_2000", "delta_e_itp"):
        assert metrics.compute(name, reference, mild).value < metrics.compute(name, reference, strong).value, name
    assert metrics.ssim(reference, mild).value > metrics.ssim(reference, strong).value


def test_tone_mappers_are_monotone_and_bounded():
    x = np.linspace(0.0, 50.0, 2001)[:, None].repeat(3, axis=1)
    for tone_mapper in metrics.TONE_MAPPERS:
        d = DisplayModel(tone_mapper=tone_mapper).tone_map(x)[:, 0]
        assert d[0] == 0.0 and np.all(np.diff(d) >= 0) and d.max() <= 1.0, tone_mapper
    # Reinhard's x / (1 + x) is 1/2 at x = 1; one stop of exposure doubles the input.
    assert DisplayModel(tone_mapper="reinhard").tone_map(np.ones(3))[0] == pytest.approx(0.5)
    assert DisplayModel(tone_mapper="reinhard", exposure=1.0).tone_map(np.full(3, 0.5))[0] == pytest.approx(0.5)
    # Narkowicz's fit on 0.6·x saturates at 1 for bright input.
    assert DisplayModel(tone_mapper="aces").tone_map(np.full(3, 100.0))[0] == 1.0


def test_display_model_rejects_unknown_tone_mapper():
    with pytest.raises(ValueError, match="'clip', 'reinhard', 'aces'"):
        DisplayModel(tone_mapper="filmic")
    with pytest.raises(ValueError, match="paper_white"):
        DisplayModel(paper_white=-1.0)


def test_display_encoding_is_srgb_of_colour_science():
    """The encoded values are IEC 61966-2-1 sRGB: 12.92·x below 0.0031308, 1.055·x^(1/2.4) − 0.055 above."""
    x = np.array([0.001, 0.0031308, 0.2, 1.0])
    encoded = DisplayModel(tone_mapper="clip").encode(np.stack([x] * 3, axis=-1))[:, 0]
    expected = np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(encoded, expected, rtol=1e-6)
    # and colour-science's own sRGB encoding, bit for bit, over [0, 1] and across the knee
    import colour

    x = np.concatenate([np.linspace(0.0, 1.0, 20001), np.random.default_rng(3).uniform(0, 1, 20000),
                        np.nextafter(0.0031308, [0.0, 1.0])])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs = np.asarray(colour.cctf_encoding(x, function="sRGB"), dtype=np.float64)
    np.testing.assert_array_equal(srgb_encode(x).view(np.uint64), theirs.view(np.uint64))


def test_flip_options_are_validated_before_flip_runs(pair):
    """flip_evaluator exits the process on bad options: they must be refused here first."""
    reference, test = pair
    with pytest.raises(ValueError, match="ppd"):
        metrics.flip_hdr(reference, test, ppd=-1.0)
    with pytest.raises(ValueError, match="tone mapper"):
        metrics.flip_hdr(reference, test, tone_mapper="Filmic")
    with pytest.raises(ValueError, match="start_exposure"):
        metrics.flip_hdr(reference, test, start_exposure=1.0)


def test_metric_results_are_frozen_and_serialisable(pair):
    import json

    reference, test = pair
    result = metrics.mse(reference, test)
    with pytest.raises(AttributeError):
        result.value = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        result.map[0, 0] = 1.0
    json.dumps(metrics.compute_all(reference, test)["flip_hdr"].to_dict())


def test_display_colour_spaces_are_colour_sciences(pair):
    """The cached conversions equal colour-science's own functions on the display-linear values."""
    from compare.metrics.display import DisplayImage

    reference, _ = pair
    image = DisplayImage(reference, DisplayModel(tone_mapper="reinhard", paper_white=150.0))
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    np.testing.assert_allclose(image.xyz, colour.RGB_to_XYZ(image.display_linear, srgb), rtol=1e-12)
    np.testing.assert_allclose(image.lab, colour.XYZ_to_Lab(image.xyz, srgb.whitepoint), rtol=1e-12)
    bt2020 = colour.RGB_to_RGB(image.display_linear, srgb, colour.RGB_COLOURSPACES["ITU-R BT.2020"])
    np.testing.assert_allclose(image.ictcp, colour.RGB_to_ICtCp(bt2020 * 150.0, method="ITU-R BT.2100-2 PQ"),
                               rtol=1e-9, atol=1e-12)
