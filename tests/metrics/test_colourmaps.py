"""False-colour and diverging pictures for the report."""

from __future__ import annotations

import numpy as np
import pytest

from compare import metrics


def test_false_colour_endpoints_are_magmas_ends():
    """matplotlib's magma starts at (0.001462, 0.000466, 0.013866) and ends at (0.987053, 0.991438,
    0.749504) (Smith & van der Walt 2015, _cm_listed.py)."""
    picture = metrics.false_colour(np.array([[2.0, 5.0, 8.0]]))
    assert picture.image.dtype == np.uint8 and picture.image.shape == (1, 3, 3)
    np.testing.assert_array_equal(picture.image[0, 0], np.rint(np.array([0.001462, 0.000466, 0.013866]) * 255))
    np.testing.assert_array_equal(picture.image[0, 2], np.rint(np.array([0.987053, 0.991438, 0.749504]) * 255))
    assert (picture.vmin, picture.vmax) == (2.0, 8.0)


def test_false_colour_lightness_increases_with_value():
    values = np.linspace(0.0, 1.0, 64)[None]
    rgb = metrics.false_colour(values).image[0].astype(float)
    y = rgb @ metrics.LUMINANCE_WEIGHTS
    assert np.all(np.diff(y) >= -1.0)  # monotone up to rounding to 8 bits
    assert y[-1] > 200 > 5 > y[0]


def test_false_colour_range_is_explicit_and_clamped():
    picture = metrics.false_colour(np.array([-1.0, 0.5, 3.0]), vmin=0.0, vmax=1.0)
    assert picture.to_dict() == {"vmin": 0.0, "vmax": 1.0, "colourmap": "magma", "scale": "linear"}
    low = metrics.false_colour(np.array([0.0]), vmin=0.0, vmax=1.0).image[0]
    np.testing.assert_array_equal(picture.image[0], low)
    log = metrics.false_colour(np.array([0.01, 0.1, 1.0]), log=True)
    assert log.scale == "log" and log.vmin == 0.01
    middle = metrics.false_colour(np.array([0.5]), vmin=0.0, vmax=1.0).image[0]
    np.testing.assert_array_equal(log.image[1], middle)  # 0.1 is halfway between 0.01 and 1 in log


def test_diverging_map_is_white_at_zero_blue_below_red_above():
    picture = metrics.diverging(np.array([-2.0, -1.0, 0.0, 1.0, 2.0]))
    rgb = picture.image.astype(int)
    assert (picture.vmin, picture.vmax) == (-2.0, 2.0)
    np.testing.assert_array_equal(rgb[2], [255, 255, 255])
    assert rgb[0, 2] > rgb[0, 0] and rgb[1, 2] > rgb[1, 0]
    assert rgb[4, 0] > rgb[4, 2] and rgb[3, 0] > rgb[3, 2]
    # symmetric: ±v are equally far from white
    assert abs(rgb[1].sum() - rgb[3].sum()) < 60


def test_diverging_map_with_explicit_limit_and_all_zero():
    assert metrics.diverging(np.zeros((2, 2))).vmax == 1.0
    picture = metrics.diverging(np.array([0.5, 10.0]), limit=1.0)
    assert picture.vmax == 1.0
    np.testing.assert_array_equal(picture.image[1], metrics.diverging(np.array([1.0]), limit=1.0).image[0])


def test_colour_maps_refuse_non_finite_values_and_unknown_maps():
    with pytest.raises(ValueError, match="1 NaN or infinite"):
        metrics.false_colour(np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match="'magma', 'rdbu'"):
        metrics.false_colour(np.array([0.0]), colourmap="jet")
    with pytest.raises(ValueError, match="limit"):
        metrics.diverging(np.array([1.0]), limit=0.0)
