"""Scene validation as a whole (compare.scene.validate): every bad input is a SceneError naming the file and key path."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compare.errors import SceneError
from compare.scene import scene_from_dict

from .helpers import DELETE, assert_rejected, base_scene, malformed_ids


def test_base_scene_is_valid():
    scene = scene_from_dict(base_scene(), source="base.toml")
    assert scene.name == "base"
    assert [o.name for o in scene.objects] == ["ball", "floor"]
    assert scene.objects[0].mesh.face_count == 2 * 16 * 7
    assert scene.camera.resolution == (32, 24)
    assert len(scene.digest) == 64


# (key path to change, new value, key path the error must name, words the message must contain);
# each section's own table is in its test module (test_camera, test_materials, test_lights, ...)
MALFORMED = [
    ("name", "Bad Name!", "name", "valid"),
    ("name", DELETE, "name", "missing"),
    ("objects", {"name": "x"}, "objects", "array of tables"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=malformed_ids(MALFORMED))
def test_malformed_scene_names_key_path(path, value, where, words):
    assert_rejected(path, value, where, words)


def test_an_empty_or_black_scene_is_valid_with_a_warning():
    d = base_scene()
    d["objects"], d["lights"] = [], []
    scene = scene_from_dict(d, source="empty.toml")
    assert [(w.file, w.path) for w in scene.warnings] == [("empty.toml", "lights"), ("empty.toml", "objects")]
    assert scene_from_dict(base_scene()).warnings == ()


def test_every_error_of_a_file_is_reported():
    d = base_scene()
    d["camera"]["fov"] = -1
    d["materials"]["white"]["k_diffuse"] = 2
    d["lights"][0]["intensity"] = -1
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="many.toml")
    assert {"camera.fov", "materials.white.k_diffuse", "lights[0].intensity"} <= set(info.value.paths)


# ----------------------------------------------------------------------------- random mutations

_leaf = st.one_of(
    st.none(), st.booleans(), st.integers(-10**6, 10**6),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.lists(st.integers(-5, 5), max_size=4), st.dictionaries(st.text(max_size=4), st.integers(), max_size=2),
)


def _paths(d, prefix=()):
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out += _paths(v, prefix + (i,))
    return out


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
@pytest.mark.filterwarnings("error::RuntimeWarning")  # validation never computes with overflowing values
def test_random_mutations_raise_only_scene_errors(data):
    d = base_scene()
    for _ in range(data.draw(st.integers(1, 3))):
        paths = _paths(d)
        path = data.draw(st.sampled_from(paths))
        parent = d
        for p in path[:-1]:
            parent = parent[p]
        action = data.draw(st.sampled_from(["replace", "delete", "add"]))
        if action == "delete" and isinstance(parent, dict):
            del parent[path[-1]]
        elif action == "add" and isinstance(parent, dict):
            parent[data.draw(st.text(min_size=1, max_size=6))] = data.draw(_leaf)
        else:
            parent[path[-1]] = data.draw(_leaf)
    try:
        scene = scene_from_dict(d, source="mutated.toml")
    except SceneError as e:
        assert all(i.file == "mutated.toml" for i in e.issues)
    else:
        # a scene without objects or lights is valid since Scene.warnings: it must say so
        warned = {w.path for w in scene.warnings}
        assert (bool(scene.objects) or "objects" in warned) and (bool(scene.lights) or "lights" in warned)
        for o in scene.objects:
            assert np.isfinite(o.mesh.positions).all() and np.isfinite(o.world_from_object).all()


def test_random_mutations_never_crash_the_process(tmp_path):
    """A separate process validates many mutated files; it must exit normally (no segfault, no abort)."""
    code = f"""
import random, copy, json, math, sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from helpers import base_scene
from compare.scene import scene_from_dict
from compare.errors import SceneError
rng = random.Random(1)
values = [None, True, -1, 0, 1e308, -1e-300, math.nan, math.inf, "x", [], [1, 2], [math.nan] * 3, {{}}, [[1]]]
def paths(d, p=()):
    out = [p] if p else []
    if isinstance(d, dict):
        for k, v in d.items(): out += paths(v, p + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d): out += paths(v, p + (i,))
    return out
for n in range(300):
    d = base_scene()
    path = rng.choice(paths(d))
    parent = d
    for k in path[:-1]: parent = parent[k]
    parent[path[-1]] = copy.deepcopy(rng.choice(values))
    try:
        scene_from_dict(d, source="m.toml")
    except SceneError:
        pass
print("survived")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "survived" in r.stdout
