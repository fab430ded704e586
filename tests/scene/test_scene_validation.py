"""Scene validation: every bad input is a SceneError naming the file and the key path."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compare.errors import SceneError
from compare.scene import load_scene, scene_from_dict, scene_files

from .helpers import base_scene

ROOT = Path(__file__).resolve().parents[2]


def test_base_scene_is_valid():
    scene = scene_from_dict(base_scene(), source="base.toml")
    assert scene.name == "base"
    assert [o.name for o in scene.objects] == ["ball", "floor"]
    assert scene.objects[0].mesh.face_count == 2 * 16 * 7
    assert scene.camera.resolution == (32, 24)
    assert len(scene.digest) == 64


def test_bundled_scenes_all_validate():
    files = scene_files(ROOT / "scenes")
    assert files, "scenes/ has no scene files"
    for f in files:
        load_scene(f)  # raises SceneError with every problem if one is invalid


def _set(d, path, value):
    """Set d[path] where path is like 'objects[0].transform.scale'; value=DELETE removes the key."""
    parts = []
    for token in path.replace("]", "").split("."):
        name, *indices = token.split("[")
        parts.append(name)
        parts.extend(int(i) for i in indices)
    target = d
    for p in parts[:-1]:
        target = target[p]
    if value is DELETE:
        del target[parts[-1]]
    else:
        target[parts[-1]] = value


DELETE = object()

# (key path to change, new value, key path the error must name, words the message must contain)
MALFORMED = [
    ("name", "Bad Name!", "name", "valid"),
    ("name", DELETE, "name", "missing"),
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
    ("lights[0].position", [0.0, -2e16, 1.0], "lights[0].position[1]", "too large"),
    ("camera.zoom", 2.0, "camera.zoom", "unknown key"),
    ("materials.white.k_diffuse", -0.1, "materials.white.k_diffuse", "range"),
    ("materials.white.color_diffuse", [1.2, 0.5, 0.5], "materials.white.color_diffuse[0]", "above 1"),
    ("materials.white.color_diffuse", [0.5, -0.5, 0.5], "materials.white.color_diffuse[1]", "negative"),
    ("materials.shiny.exponent", 0.0, "materials.shiny.exponent", "range"),
    ("materials.shiny.exponent", -3.0, "materials.shiny.exponent", "range"),
    ("materials.shiny.k_specular", 0.7, "materials.shiny.k_specular", "more than it receives"),
    ("materials.shiny.model", "cook-torrance", "materials.shiny.model", "one of"),
    ("materials.shiny.glossiness", 3, "materials.shiny.glossiness", "unknown key"),
    ("materials.white.emission", [1.0, math.inf, 0.0], "materials.white.emission[1]", "finite"),
    ("materials.white.two_sided", "yes", "materials.white.two_sided", "true or false"),
    ("objects[0].material", "gold", "objects[0].material", "unknown material"),
    ("objects[0].shape", "teapot", "objects[0].shape", "one of"),
    ("objects[0].transform.scale", 0.0, "objects[0].transform.scale", "degenerate"),
    ("objects[0].transform.scale", [1.0, 0.0, 1.0], "objects[0].transform.scale", "degenerate"),
    ("objects[0].transform.scale", [1.0, 2.0], "objects[0].transform.scale", "3 numbers"),
    ("objects[0].transform.scale", -1e300, "objects[0].transform.scale", "32-bit floats"),
    ("objects[0].transform.rotate", [{"axis": [0.0, 0.0, 0.0], "angle": 10.0}], "objects[0].transform.rotate[0].axis", "zero length"),
    ("objects[0].transform.rotate", [{"axis": [0.0, 1.0, 0.0]}], "objects[0].transform.rotate[0].angle", "missing"),
    ("objects[0].transform.shear", 1.0, "objects[0].transform.shear", "unknown key"),
    ("objects[0].segments", 2, "objects[0].segments", "range"),
    ("objects[1].name", "ball", "objects[1].name", "duplicate"),
    ("objects[1].shape", "mesh", "objects[1].file", "missing"),
    ("lights[0].intensity", -1.0, "lights[0].intensity", "negative"),
    ("lights[0].intensity", 1e39, "lights[0].intensity", "32-bit floats"),
    ("lights[0].intensity", [1.0, math.nan, 1.0], "lights[0].intensity[1]", "finite"),
    ("lights[0].type", "laser", "lights[0].type", "one of"),
    ("lights[0].position", DELETE, "lights[0].position", "missing"),
    ("lights[0].colour", 1.0, "lights[0].colour", "unknown key"),
    ("lights[1].radiance", -0.5, "lights[1].radiance", "negative"),
    ("render.max_depth", 0, "render.max_depth", "unbounded"),
    ("render.local_spp", 5, "render.local_spp", "perfect square"),
    ("render.spp", 0, "render.spp", "range"),
    ("render.passes", 1.5, "render.passes", "integer"),
    ("objects", {"name": "x"}, "objects", "array of tables"),
    ("camera.near_clip", 1e-30, "camera.near_clip", "range"),
    ("camera.near_clip", 0.0, "camera.near_clip", "range"),
    ("camera.far_clip", 1e300, "camera.far_clip", "range"),
    ("camera.far_clip", 1e39, "camera.far_clip", "range"),
    ("camera.fov", 1e-300, "camera.fov", "same ray"),
    ("camera.fov", 0.001, "camera.fov", "expected fov in ["),
    ("camera.fov", 179.9999, "camera.fov", "same ray"),
    ("render.seed", -1, "render.seed", "range"),
    ("render.bounces", 0, "render.bounces", "range"),
    ("render.passes", 1, "render.passes", "range"),
    ("render.max_depth", -2, "render.max_depth", "range"),
    ("render.local_spp", 4096, "render.local_spp", "range"),
    ("sweep", {"key": "camera.fov", "values": [40.0] * 5000}, "sweep.values", "at most 4096"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=[f"{m[0]}={m[1]!r}"[:60] for m in MALFORMED])
def test_malformed_scene_names_key_path(path, value, where, words):
    d = base_scene()
    _set(d, path, value)
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="bad.toml")
    text = str(info.value)
    matching = [i for i in info.value.issues if i.path == where]
    assert matching, f"no issue at {where!r}; got:\n{text}"
    assert any(words.lower() in i.message.lower() for i in matching), text
    assert all(i.file == "bad.toml" for i in info.value.issues)


def test_malformed_scene_count_at_least_25():
    assert len(MALFORMED) >= 25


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


def test_every_error_of_a_file_is_reported():
    d = base_scene()
    d["camera"]["fov"] = -1
    d["materials"]["white"]["k_diffuse"] = 2
    d["lights"][0]["intensity"] = -1
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="many.toml")
    assert {"camera.fov", "materials.white.k_diffuse", "lights[0].intensity"} <= set(info.value.paths)


def test_toml_syntax_error_names_line(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text('name = "x"\n[camera\norigin = [0, 0, 1]\n')
    with pytest.raises(SceneError) as info:
        load_scene(f)
    assert str(f) in str(info.value)
    assert "line 2" in str(info.value)


def test_missing_scene_file_is_a_scene_error(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        load_scene(tmp_path / "nope.toml")


def _write_scene(tmp_path, d):
    import tomli_w

    f = tmp_path / "scene.toml"
    f.write_bytes(tomli_w.dumps(d).encode())
    return f


def _mesh_scene(tmp_path, file):
    d = base_scene()
    d["objects"][0] = {"name": "ball", "shape": "mesh", "file": file, "material": "white"}
    return _write_scene(tmp_path, d)


@pytest.mark.parametrize("content, words", [
    (None, "not found"),
    ("# nothing here\nv 0 0 0\nv 1 0 0\n", "no faces"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n", "out of range"),
    ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "NaN"),
    ("v 0 0 0\nv 1 0 x\nv 0 1 0\nf 1 2 3\n", "line 2"),
])
def test_bad_obj_mesh_is_rejected(tmp_path, content, words):
    if content is not None:
        (tmp_path / "m.obj").write_text(content)
    f = _mesh_scene(tmp_path, "m.obj")
    with pytest.raises(SceneError) as info:
        load_scene(f)
    issue = [i for i in info.value.issues if i.path == "objects[0].file"]
    assert issue and words.lower() in issue[0].message.lower(), str(info.value)


def test_unsupported_mesh_format_is_rejected(tmp_path):
    (tmp_path / "m.stl").write_text("solid x\n")
    with pytest.raises(SceneError, match=r"objects\[0\]\.file.*\.obj or \.ply"):
        load_scene(_mesh_scene(tmp_path, "m.stl"))


def test_bad_ply_mesh_is_rejected(tmp_path):
    (tmp_path / "m.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n0\n1\n")
    with pytest.raises(SceneError) as info:
        load_scene(_mesh_scene(tmp_path, "m.ply"))
    assert "objects[0].file" in info.value.paths


def test_mesh_file_changes_the_digest(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    f = _mesh_scene(tmp_path, "m.obj")
    a = load_scene(f).digest
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    assert load_scene(f).digest != a


def test_scene_is_frozen():
    scene = scene_from_dict(base_scene())
    with pytest.raises(Exception):
        scene.name = "other"
    with pytest.raises(ValueError):
        scene.objects[0].mesh.positions[0, 0] = 1.0
    with pytest.raises(TypeError):
        scene.materials["new"] = None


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
        assert scene.objects and scene.lights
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


# ----------------------------------------------------------------------------- bounds derived from float32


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
    from compare.scene import PIXEL_FOOTPRINT_MIN, pixel_footprint

    d = base_scene()
    d["camera"].update(fov=5.0, resolution=[16384, 16384])
    with pytest.raises(SceneError) as info:
        scene_from_dict(d)
    assert "camera.fov" in info.value.paths
    assert pixel_footprint(5.0, "x", (16384, 16384)) < PIXEL_FOOTPRINT_MIN <= pixel_footprint(5.0, "x", (256, 256))


def test_render_limits_table_is_what_validation_and_defaults_use():
    from compare.scene import RENDER_LIMITS, RenderSettings, check_render_setting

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
