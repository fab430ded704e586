"""The glTF scenes of scenes/: written by tools/make_gltf_scenes.py, read directly, and each showing what it says.

``gltf-room.glb`` is a textured interior under KHR_lights_punctual lights (a closed room: the indirect light
dominates the gap); ``gltf-normal-matrix.glb`` an ellipsoid made by a rotated node above a non-uniformly scaled
one (its normals need the normal matrix; local illumination is exact there, so local with shadow rays is the
reference's direct light).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from compare import metrics
from compare.pipeline import render_scene
from compare.presets import RenderOptions
from compare.scene import expand_scene_paths, load_scene, with_value

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"


def _tool():
    spec = importlib.util.spec_from_file_location("make_gltf_scenes", ROOT / "tools" / "make_gltf_scenes.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_committed_scenes_are_what_the_tool_writes(tmp_path):
    tool = _tool()
    written = tool.write_all(tmp_path)
    assert sorted(p.name for p in SCENES.glob("*.gl*")) == sorted(p.name for p in written)
    for path in written:
        assert (SCENES / path.name).read_bytes() == path.read_bytes(), \
            f"scenes/{path.name} is not what tools/make_gltf_scenes.py writes: run it again"


def test_the_default_batch_reads_them_without_warnings():
    files, issues = expand_scene_paths([SCENES])
    assert issues == [] and {"gltf-room.glb", "gltf-normal-matrix.glb"} <= {f.name for f in files}
    for name in ("gltf-room", "gltf-normal-matrix"):
        scene = load_scene(SCENES / f"{name}.glb")
        assert scene.name == name and scene.warnings == ()
        assert scene.description.startswith(("A textured interior", "The normal matrix"))  # its extras.lightgap


def test_the_room_is_textured_and_lit_by_punctual_lights_in_photometric_units():
    scene = load_scene(SCENES / "gltf-room.glb")
    assert sorted(light.type for light in scene.lights) == ["point", "spot"]
    textured = {o.name for o in scene.objects if scene.materials[o.material].is_textured}
    assert textured == {"floor", "painting"}
    # 6 W/sr of the bulb: 683·6 cd in the file, times the default 1/683 W/lm
    bulb = next(light for light in scene.lights if light.type == "point")
    assert np.allclose(bulb.intensity, np.array([1.0, 0.92, 0.8]) * 6.0)
    # an interior: the camera stands inside the box of the walls
    lo = np.min([o.world_mesh().positions.min(axis=0) for o in scene.objects], axis=0)
    hi = np.max([o.world_mesh().positions.max(axis=0) for o in scene.objects], axis=0)
    assert (lo < scene.camera.origin).all() and (scene.camera.origin < hi).all()


def test_the_ellipsoids_normals_are_the_surface_normals_only_through_the_normal_matrix():
    scene = load_scene(SCENES / "gltf-normal-matrix.glb")
    (obj,) = scene.objects
    m = obj.world_from_object[:3, :3]
    singular = np.linalg.svd(m, compute_uv=False)
    assert singular.max() / singular.min() > 3  # a non-uniform scale reaches the mesh
    world = obj.world_mesh()
    # the ellipsoid M·(unit sphere) is |M⁻¹x| = 1: its normal at x is ∝ M⁻ᵀ·M⁻¹·x
    c = world.positions - obj.world_from_object[:3, 3]
    exact = c @ np.linalg.inv(m @ m.T).T
    exact /= np.linalg.norm(exact, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", world.normals, exact), -1, 1)))
    assert angle.max() < 0.1  # the sphere's normals are its positions, to the file's float32
    carried_by_m = obj.mesh.normals @ m.T
    carried_by_m /= np.linalg.norm(carried_by_m, axis=1, keepdims=True)
    wrong = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", carried_by_m, exact), -1, 1)))
    assert wrong.max() > 30


def _small(name: str, width: int, spp: int, bounces: int):
    scene = load_scene(SCENES / f"{name}.glb")
    scene = with_value(scene, "camera.resolution", [width, width * 3 // 4])
    scene = with_value(scene, "render", {"spp": spp, "passes": 3, "bounces": bounces, "local_spp": 4})
    return render_scene(scene, RenderOptions(quality="final"))


def test_under_its_point_light_the_ellipsoid_is_local_illuminations_exact_case(mi):
    r = _small("gltf-normal-matrix", 24, 4, 1)
    lit = metrics.luminance(r.layers["direct"]) > 0
    assert lit.mean() > 0.2
    assert metrics.relmse(r.layers["direct"], r.layers["local_shadowed"]).value <= 1e-3
    assert abs(r.metrics["gap.total"]["value"]) < 1e-3  # convex: nothing for the light to bounce off either


@pytest.mark.slow
def test_in_the_closed_room_the_indirect_light_dominates_the_gap(mi):
    r = _small("gltf-room", 32, 8, 2)
    components = ("gap.shadowing", "gap.ambient", "gap.sky_occlusion", "gap.light_shape", "gap.indirect")
    values = {k: r.metrics[k]["value"] for k in components}
    assert max(values, key=lambda k: abs(values[k])) == "gap.indirect", values
    assert r.metrics["gap.indirect"]["ci_low"] > 0.2  # most of the light on the walls arrives after a bounce
    assert r.metrics["gap.shadowing"]["ci_high"] < 0  # the table and the ball shadow the floor
