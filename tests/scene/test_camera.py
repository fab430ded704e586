"""The [camera] table (compare.scene.camera): every bad value named by its key path; the float32 bounds."""

from __future__ import annotations

import math

import pytest

from compare.errors import SceneError
from compare.scene import PIXEL_FOOTPRINT_MIN, pixel_footprint, scene_from_dict

from .helpers import assert_rejected, base_scene, malformed_ids

# (key path to change, new value, key path the error must name, words the message must contain)
MALFORMED = [
    ("camera.fov", 0.0, "camera.fov", "range"),
    ("camera.fov", 180.0, "camera.fov", "range"),
    ("camera.fov", "wide", "camera.fov", "number"),
    ("camera.up", [0.0, 0.0, 0.0], "camera.up", "zero length"),
    ("camera.up", [0.0, -0.5, -6.0], "camera.up", "parallel"),
    ("camera.target", [0.0, 1.0, 6.0], "camera.target", "origin"),
    ("camera.resolution", [32], "camera.resolution", "width, height"),
    ("camera.fov_axis", "z", "camera.fov_axis", "one of"),
    ("camera.origin", [0.0, math.nan, 1.0], "camera.origin[1]", "finite"),
    ("camera.origin", [1e300, 0.0, 1.0], "camera.origin[0]", "32-bit floats"),
    ("camera.zoom", 2.0, "camera.zoom", "unknown key"),
    ("camera.near_clip", 1e-30, "camera.near_clip", "range"),
    ("camera.near_clip", 0.0, "camera.near_clip", "range"),
    ("camera.far_clip", 1e300, "camera.far_clip", "range"),
    ("camera.far_clip", 1e39, "camera.far_clip", "range"),
    ("camera.fov", 1e-300, "camera.fov", "same ray"),
    ("camera.fov", 0.001, "camera.fov", "expected fov in ["),
    ("camera.fov", 179.9999, "camera.fov", "same ray"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=malformed_ids(MALFORMED))
def test_malformed_camera_names_key_path(path, value, where, words):
    assert_rejected(path, value, where, words)


def test_camera_bounds_keep_what_renders():
    """The edges of the bounds still validate: near 1e-12 with far 1e15, a narrow and a wide fov at 32 px."""
    d = base_scene()
    d["camera"].update(near_clip=1e-12, far_clip=1e15)
    scene_from_dict(d)
    for fov in (0.05, 179.9):
        d = base_scene()
        d["camera"]["fov"] = fov
        scene_from_dict(d)


def test_fov_bound_depends_on_the_resolution():
    d = base_scene()
    d["camera"].update(fov=5.0, resolution=[16384, 16384])
    with pytest.raises(SceneError) as info:
        scene_from_dict(d)
    assert "camera.fov" in info.value.paths
    assert pixel_footprint(5.0, "x", (16384, 16384)) < PIXEL_FOOTPRINT_MIN <= pixel_footprint(5.0, "x", (256, 256))
