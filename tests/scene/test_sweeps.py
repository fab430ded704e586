"""Key paths and sweeps (compare.scene.sweeps, with_value): every point of a sweep is a validated scene."""

from __future__ import annotations

import datetime

import pytest

from compare.errors import SceneError
from compare.scene import parse_key_path, scene_from_dict, set_key_path, sweep_label, sweep_points, with_value

from .helpers import assert_rejected, base_scene


def test_sweep_points_replace_the_swept_value():
    d = base_scene()
    d["sweep"] = {"key": "materials.shiny.exponent", "values": [1.0, 8.0, 64.0]}
    scene = scene_from_dict(d, source="s.toml")
    points = sweep_points(scene)
    assert [label for label, _ in points] == ["exponent=1.0", "exponent=8.0", "exponent=64.0"]
    assert [p.materials["shiny"].exponent for _, p in points] == [1.0, 8.0, 64.0]
    assert len({p.digest for _, p in points}) == 3


def test_sweep_can_replace_whole_tables():
    d = base_scene()
    d["sweep"] = {"key": "lights[0]", "labels": ["point", "sun"], "values": [
        {"type": "point", "position": [0, 3, 0], "intensity": 5},
        {"type": "directional", "direction": [0, -1, 0], "irradiance": 2},
    ]}
    points = sweep_points(scene_from_dict(d))
    assert [type(p.lights[0]).__name__ for _, p in points] == ["PointLight", "DirectionalLight"]


def test_sweep_point_that_breaks_the_scene_is_reported():
    d = base_scene()
    d["sweep"] = {"key": "materials.shiny.exponent", "values": [4.0, -1.0]}
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="s.toml")
    [issue] = info.value.issues
    assert issue.path == "sweep.values[1]"
    assert "materials.shiny.exponent" in issue.message


@pytest.mark.parametrize("sweep, where", [
    ({"key": "lights[0]..x", "values": [1]}, "sweep.key"),
    ({"key": "name", "values": ["a"]}, "sweep.key"),
    ({"key": "render.spp", "values": []}, "sweep.values"),
    ({"key": "render.spp", "values": [1, 2], "labels": ["one"]}, "sweep.labels"),
    ({"key": "render.spp", "values": [1, 2], "steps": 3}, "sweep.steps"),
    ({"key": "objects[9].material", "values": ["white"]}, "sweep.values[0]"),
])
def test_malformed_sweep_is_rejected(sweep, where):
    d = base_scene()
    d["sweep"] = sweep
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="s.toml")
    assert where in info.value.paths, str(info.value)


def test_key_paths_parse_and_set():
    assert parse_key_path("lights[0].position") == ["lights", 0, "position"]
    d = {"a": [{"b": 1}]}
    assert set_key_path(d, "a[0].b", 2) == {"a": [{"b": 2}]}
    assert d == {"a": [{"b": 1}]}, "the original is not modified"
    with pytest.raises(KeyError):
        set_key_path(d, "a[3].b", 2)


def test_a_sweep_may_have_at_most_4096_points():
    assert_rejected("sweep", {"key": "camera.fov", "values": [40.0] * 5000}, "sweep.values", "at most 4096")


def test_a_sweep_without_labels_gets_the_default_labels():
    d = base_scene()
    values = [[0, 3, 0], [1.25, 3.5, 0.125], [10.0625, 30.03125, 0.0078125]]
    d["sweep"] = {"key": "lights[0].position", "values": values}
    labels = [label for label, _ in sweep_points(scene_from_dict(d))]
    assert labels == [sweep_label("lights[0].position", v) for v in values]
    assert labels[:2] == ["position=[0,3,0]", "position=[1.25,3.5,0.125]"] and labels[2].startswith("position=#")


def test_default_labels_name_the_last_part_of_the_key_path():
    assert sweep_label("materials.shiny.exponent", 16) == "exponent=16"
    assert sweep_label("materials.shiny.model", "phong") == "model=phong"
    assert sweep_label("lights[0].position", [0, 3, 0]) == "position=[0,3,0]"
    long_value = {"type": "point", "position": [0, 3, 0], "intensity": 5}
    assert sweep_label("lights[0]", long_value) == "0=#8f464c"  # a text longer than 24 characters: its hash
    assert sweep_label("lights[0]", long_value) == sweep_label("lights[0]", dict(long_value))
    assert sweep_label("lights[0]", long_value) != sweep_label("lights[0]", dict(long_value, intensity=6))


def test_with_value_names_a_key_path_it_cannot_set():
    scene = scene_from_dict(base_scene(), source="s.toml")
    with pytest.raises(SceneError) as info:
        with_value(scene, "objects[7].material", "white")
    assert info.value.issues[0].path == "sweep.key"
    assert info.value.issues[0].message == "objects[7]: no such array element"
    with pytest.raises(SceneError) as info:
        with_value(scene, "camera..fov", 30.0)
    assert info.value.issues[0].message == "malformed key path 'camera..fov'; expected e.g. 'lights[0].position'"
    assert with_value(scene, "camera.fov", 30.0).camera.fov == 30.0


@pytest.mark.parametrize("labels", [None, ["a", "b"]])
def test_a_toml_date_in_a_sweep_is_a_scene_error(tmp_path, labels):
    """A date is no scene key's value: the sweep point is invalid, named as in a file (it used to raise TypeError)."""
    d = base_scene()
    d["sweep"] = {"key": "camera.fov", "values": [datetime.date(1979, 5, 27), 30.0]}
    if labels:
        d["sweep"]["labels"] = labels
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="s.toml")
    [issue] = info.value.issues
    assert issue.path == "sweep.values[0]"
    assert issue.message == ("makes the scene invalid: camera.fov: expected a number, "
                             "found datetime.date(1979, 5, 27) (date)")
    assert sweep_label("camera.fov", datetime.time(7, 30)) == 'fov="07:30:00"'


def test_set_key_path_copies_tables_and_arrays():
    data = {"a": [{"b": (1, 2)}], "when": datetime.date(2000, 1, 1)}
    out = set_key_path(data, "a[0].c", {"d": [3]})
    assert out == {"a": [{"b": [1, 2], "c": {"d": [3]}}], "when": datetime.date(2000, 1, 1)}
    assert out["a"] is not data["a"] and out["a"][0] is not data["a"][0]
