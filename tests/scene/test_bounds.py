"""The bounds (compare.scene.bounds): the [render] limits table, the pixel footprint and the fov range it gives."""

from __future__ import annotations

import pytest

from compare.errors import SceneError
from compare.scene import (
    PIXEL_FOOTPRINT_MIN, RENDER_LIMITS, RenderSettings, check_render_setting, fov_range, pixel_footprint, scene_from_dict,
)

from .helpers import base_scene


def test_render_limits_table_is_what_validation_and_defaults_use():
    defaults = RenderSettings()
    for key, r in RENDER_LIMITS.items():
        assert getattr(defaults, key) == r.default
        assert check_render_setting(key, r.default) is None
        assert check_render_setting(key, r.lo) is None
        assert "out of range" in check_render_setting(key, r.hi + 1)
        assert "out of range" in check_render_setting(key, r.lo - 1)
        assert "integer" in check_render_setting(key, 2.0)
        assert "integer" in check_render_setting(key, True)
        d = base_scene()
        d["render"][key] = r.hi + 1
        with pytest.raises(SceneError) as info:
            scene_from_dict(d)
        assert info.value.issues[0].message == check_render_setting(key, r.hi + 1)
    assert check_render_setting("spp", -5) == "-5 is out of range; expected [1, 1048576]"
    assert "renders nothing" in check_render_setting("max_depth", 0)
    assert "perfect square" in check_render_setting("local_spp", 8)
    with pytest.raises(KeyError, match="spp"):
        check_render_setting("samples", 4)


@pytest.mark.parametrize("fov_axis, resolution", [("x", (32, 24)), ("y", (256, 4096)), ("x", (16384, 16384))])
def test_fov_range_is_where_the_pixel_footprint_is_enough(fov_axis, resolution):
    lo, hi = fov_range(fov_axis, resolution)
    assert 0 < lo < hi < 180
    for fov in (lo, (lo + hi) / 2, hi):
        assert pixel_footprint(fov, fov_axis, resolution) >= PIXEL_FOOTPRINT_MIN
    for fov in (lo * 0.99, hi + (180 - hi) * 0.01):
        assert pixel_footprint(fov, fov_axis, resolution) < PIXEL_FOOTPRINT_MIN
