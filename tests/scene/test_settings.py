"""The [render] table (compare.scene.settings): every bad value named by its key path."""

from __future__ import annotations

import pytest

from compare.scene import RenderSettings, scene_from_dict

from .helpers import assert_rejected, base_scene, malformed_ids

# (key path to change, new value, key path the error must name, words the message must contain)
MALFORMED = [
    ("render.max_depth", 0, "render.max_depth", "unbounded"),
    ("render.local_spp", 5, "render.local_spp", "perfect square"),
    ("render.spp", 0, "render.spp", "range"),
    ("render.passes", 1.5, "render.passes", "integer"),
    ("render.seed", -1, "render.seed", "range"),
    ("render.bounces", 0, "render.bounces", "range"),
    ("render.passes", 1, "render.passes", "range"),
    ("render.max_depth", -2, "render.max_depth", "range"),
    ("render.local_spp", 4096, "render.local_spp", "range"),
    ("render.samples", 4, "render.samples", "unknown key"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=malformed_ids(MALFORMED))
def test_malformed_render_setting_names_key_path(path, value, where, words):
    assert_rejected(path, value, where, words)


def test_render_settings_default_to_the_limits_table():
    d = base_scene()
    del d["render"]
    assert scene_from_dict(d).render == RenderSettings()
