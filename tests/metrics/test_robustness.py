"""Bad input is refused with a clear message; n-dimensional and low-precision input works."""

from __future__ import annotations

import numpy as np
import pytest

from compare import metrics
from compare.metrics import ImageValueError

PIXEL_METRICS = ("mse", "rmse", "mae", "relmse", "mrse", "smape", "energy_ratio", "delta_e_2000", "delta_e_itp")


@pytest.fixture
def pair(sims):
    reference = sims.smooth_image(16, seed=6)
    return reference, 0.7 * reference + 0.02


def test_shape_mismatch_is_refused_before_values(pair):
    reference, test = pair
    bad = test[:8].copy()
    bad[0, 0, 0] = np.nan  # the shape is reported, not the NaN
    with pytest.raises(ImageValueError, match=r"same shape.*\(16, 16, 3\).*\(8, 16, 3\)"):
        metrics.mse(reference, bad)


def test_wrong_channel_count_is_refused(pair):
    reference, _ = pair
    with pytest.raises(ImageValueError, match="3 RGB channels"):
        metrics.mse(reference[..., :2], reference[..., :2])


@pytest.mark.parametrize("bad_value, what", [(np.nan, "NaN or infinite"), (np.inf, "NaN or infinite"),
                                             (-np.inf, "NaN or infinite"), (-0.5, "negative radiance")])
@pytest.mark.parametrize("argument", ["reference", "test"])
def test_nan_inf_and_negative_radiance_name_count_and_first_pixel(pair, bad_value, what, argument):
    reference, test = (a.copy() for a in pair)
    target = reference if argument == "reference" else test
    target[3, 7, 1] = bad_value
    target[9, 2, 0] = bad_value
    target[9, 2, 2] = bad_value  # same pixel: counted once
    for name in ("mse", "ssim", "flip_hdr"):
        with pytest.raises(ImageValueError) as info:
            metrics.compute(name, reference, test)
        message = str(info.value)
        assert message.startswith(f"{argument} has 2 pixels with {what}"), message
        assert "(3, 7)" in message


def test_non_float_input_is_refused(pair):
    reference, _ = pair
    with pytest.raises(TypeError, match="floating-point"):
        metrics.mse(reference.astype(np.int32), reference.astype(np.int32))


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64])
def test_low_precision_inputs_are_computed_in_float64(pair, dtype):
    reference, test = (a.astype(dtype) for a in pair)
    results = metrics.compute_all(reference, test, peak=2.0)
    exact = metrics.compute_all(reference.astype(np.float64), test.astype(np.float64), peak=2.0)
    for name, result in results.items():
        assert isinstance(result.value, float)
        assert result.value == exact[name].value, name  # same values once widened: computed in float64
        if result.map is not None:
            assert result.map.dtype == np.float64


def test_n_dimensional_inputs_work(pair):
    """(N, 3), (H, W, 3) and (B, H, W, 3) give the same pixel-wise values; maps keep the pixel shape."""
    reference, test = pair
    flat_r, flat_t = reference.reshape(-1, 3), test.reshape(-1, 3)
    stack_r, stack_t = np.stack([reference, reference]), np.stack([test, test])
    for name in PIXEL_METRICS:
        image = metrics.compute(name, reference, test)
        flat = metrics.compute(name, flat_r, flat_t)
        stack = metrics.compute(name, stack_r, stack_t)
        # the same terms in another layout: ≤ 2γ_N ≈ 2e-13 relative (3·16² or twice as many terms of one sign)
        assert flat.value == pytest.approx(image.value, rel=1e-12), name
        assert stack.value == pytest.approx(image.value, rel=1e-12), name
        if image.map is not None:
            assert flat.map.shape == (256,) and stack.map.shape == (2, 16, 16)
    for name in ("ssim", "flip_hdr", "flip_ldr"):
        image = metrics.compute(name, reference, test)
        stack = metrics.compute(name, stack_r, stack_t)
        # each image of the stack gets the same per-pixel map (the filters do not cross images); the mean of
        # twice the values in float64 then differs by ≤ 2γ_N ≈ 2e-13: rel 1e-12 as above
        assert stack.value == pytest.approx(image.value, rel=1e-12), name
        assert stack.map.shape == (2, 16, 16)
        with pytest.raises(ImageValueError, match=r"\(\.\.\., H, W, 3\)"):
            metrics.compute(name, flat_r, flat_t)


def test_inputs_are_not_modified(pair):
    reference, test = pair
    before = reference.copy(), test.copy()
    metrics.compute_all(reference, test, peak=1.0)
    np.testing.assert_array_equal(reference, before[0])
    np.testing.assert_array_equal(test, before[1])


def test_black_reference_gives_undefined_energy_ratio():
    black = np.zeros((4, 4, 3))
    assert np.isnan(metrics.energy_ratio(black, black).value)
    assert metrics.energy_ratio(black, black + 1.0).value == np.inf


def test_empty_images_are_refused():
    empty = np.zeros((0, 4, 3))
    with pytest.raises(ImageValueError, match="no pixels"):
        metrics.mse(empty, empty)
