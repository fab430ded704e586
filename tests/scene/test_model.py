"""The dataclasses (compare.scene.model): a validated scene is frozen; what the properties derive."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.scene import SpotLight, scene_from_dict

from .helpers import base_scene


def test_scene_is_frozen():
    scene = scene_from_dict(base_scene())
    with pytest.raises(Exception):
        scene.name = "other"
    with pytest.raises(ValueError):
        scene.objects[0].mesh.positions[0, 0] = 1.0
    with pytest.raises(TypeError):
        scene.materials["new"] = None


def test_scene_finds_its_objects_and_their_materials():
    scene = scene_from_dict(base_scene())
    assert scene.object_index("floor") == 1
    assert scene.material_of(scene.objects[0]).name == "shiny"
    with pytest.raises(KeyError):
        scene.object_index("nothing")


def test_camera_half_fov_follows_the_fov_axis():
    d = base_scene()
    d["camera"].update(fov=90.0, fov_axis="y", resolution=[32, 16])
    assert scene_from_dict(d).camera.tan_half_fov_x == pytest.approx(2.0)
    d["camera"]["fov_axis"] = "x"
    assert scene_from_dict(d).camera.tan_half_fov_x == pytest.approx(1.0)


def test_spot_falloff_is_one_inside_the_beam_and_zero_outside_the_cutoff():
    spot = SpotLight("s", (0.0, 1.0, 0.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), cutoff_angle=30.0, beam_width=10.0)
    angles = np.radians([0.0, 10.0, 20.0, 30.0, 45.0])
    assert np.allclose(spot.falloff(np.cos(angles)), [1.0, 1.0, 0.5, 0.0, 0.0])
    assert np.allclose(spot.axis, [0.0, -1.0, 0.0]) and math.isclose(np.linalg.norm(spot.axis), 1.0)
