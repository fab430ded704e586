"""The [[lights]] tables (compare.scene.lights): every bad value named by its key path; area lights."""

from __future__ import annotations

import pytest

from compare.errors import SceneError
from compare.scene import AreaLight, scene_from_dict

from .helpers import DELETE, assert_rejected, base_scene, malformed_ids

# (key path to change, new value, key path the error must name, words the message must contain)
MALFORMED = [
    ("lights[0].position", [0.0, -2e16, 1.0], "lights[0].position[1]", "too large"),
    ("lights[0].intensity", -1.0, "lights[0].intensity", "negative"),
    ("lights[0].intensity", 1e39, "lights[0].intensity", "32-bit floats"),
    ("lights[0].intensity", [1.0, float("nan"), 1.0], "lights[0].intensity[1]", "finite"),
    ("lights[0].type", "laser", "lights[0].type", "one of"),
    ("lights[0].position", DELETE, "lights[0].position", "missing"),
    ("lights[0].colour", 1.0, "lights[0].colour", "unknown key"),
    ("lights[1].radiance", -0.5, "lights[1].radiance", "negative"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=malformed_ids(MALFORMED))
def test_malformed_light_names_key_path(path, value, where, words):
    assert_rejected(path, value, where, words)


def test_spot_beam_wider_than_cutoff_is_rejected():
    d = base_scene()
    d["lights"][0] = {"type": "spot", "position": [0, 3, 0], "target": [0, 0, 0], "intensity": 5,
                      "cutoff_angle": 20, "beam_width": 30}
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="spot.toml")
    assert "lights[0].beam_width" in info.value.paths


def test_directional_zero_direction_is_rejected():
    d = base_scene()
    d["lights"][0] = {"type": "directional", "direction": [0, 0, 0], "irradiance": 1}
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="dir.toml")
    assert "lights[0].direction" in info.value.paths


def test_an_area_light_with_its_own_shape_adds_its_object_and_material():
    d = base_scene()
    d["lights"].append({"type": "area", "name": "panel", "shape": "disk", "radiance": 4.0,
                        "transform": {"translate": [0.0, 3.0, 0.0]}})
    scene = scene_from_dict(d)
    assert scene.lights[-1] == AreaLight("panel", "panel", (4.0, 4.0, 4.0))
    panel = scene.objects[scene.object_index("panel")]
    assert scene.material_of(panel).emission == (4.0, 4.0, 4.0) and panel.material == "light:panel"


def test_every_emissive_object_is_an_area_light_listed_or_not():
    d = base_scene()
    d["materials"]["lamp"] = {"emission": 3.0}
    d["objects"].append({"name": "lamp", "shape": "disk", "material": "lamp"})
    assert scene_from_dict(d).lights[-1] == AreaLight("emitter:lamp", "lamp", (3.0, 3.0, 3.0))
    d["lights"].append({"type": "area", "object": "lamp", "name": "bulb"})
    assert [light.name for light in scene_from_dict(d).lights if isinstance(light, AreaLight)] == ["bulb"]


@pytest.mark.parametrize("light, where, words", [
    ({"type": "area", "object": "ball"}, "lights[2].object", "no emission"),
    ({"type": "area", "object": "nothing"}, "lights[2].object", "unknown object"),
    ({"type": "area", "name": "ball", "shape": "disk", "radiance": 1.0}, "lights[2].name", "also an object's name"),
    ({"type": "point", "name": "light0", "position": [0, 3, 0], "intensity": 1}, "lights[2].name", "duplicate"),
    ({"type": "area", "name": "also-panel", "object": "panel"}, "lights[2].object", "already the area light at lights[1]"),
])
def test_bad_area_lights_and_names_are_rejected(light, where, words):
    """Each is refused at its key path; an object named by two area lights would be lit twice by the local
    renderer and once by the reference."""
    d = base_scene()
    if light.get("object") == "panel":  # a second light for an object that already is one
        d["lights"][1] = {"type": "area", "name": "panel", "shape": "disk", "radiance": 2.0}
    d["lights"].append(light)
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="s.toml")
    assert any(i.path == where and words in i.message for i in info.value.issues), str(info.value)


def test_an_emissive_object_named_by_two_area_lights_is_rejected():
    d = base_scene()
    d["materials"]["lamp"] = {"emission": 3.0}
    d["objects"].append({"name": "lamp", "shape": "disk", "material": "lamp"})
    d["lights"] += [{"type": "area", "object": "lamp", "name": "a"}, {"type": "area", "object": "lamp", "name": "b"}]
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="s.toml")
    [issue] = info.value.issues
    assert (issue.path, issue.message) == ("lights[3].object", "object 'lamp' is already the area light at lights[2]: "
                                                              "an object emits once")
