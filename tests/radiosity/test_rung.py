"""Radiosity as a rung of the ladder (compare/radiosity/rung.py): scene keys, the pipeline's layers and components.

Where radiosity and local illumination with shadow rays model the same light
(a lit surface that nothing else can light: no interreflection) they agree at
the same samples to float precision (docs/design.md §6); everything else is
what radiosity recovers.
"""

from __future__ import annotations

import numpy as np
import pytest

from compare.backends import MitsubaBackend, ReferenceRender
from compare.comparison.layers import layer_spec
from compare.errors import SceneError
from compare.metrics.components import COMPONENTS
from compare.pipeline import render_scene
from compare.radiosity import patch_count
from compare.radiosity.rung import RUNG, settings_for
from compare.scene import load_scene, scene_from_dict, with_value
from tests.rounding import gamma, gamma32

from .helpers import CAMERA, load, open_room_scene

RUNG_LAYERS = ("radiosity", "radiosity_gather", "stderr_radiosity_gather", "gap_radiosity_recovers",
               "gap_radiosity_misses", "significance_gap_radiosity_recovers", "significance_gap_radiosity_misses")


def lone_quad(**render) -> dict:
    """A glossy quad under a point light, seen at an angle; nothing else: no light is ever reflected twice."""
    return {"name": "lone-quad",
            "camera": {"origin": [0.0, 1.5, 3.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                       "resolution": [20, 16]},
            "materials": {"m": {"model": "blinn-phong", "k_diffuse": 0.6, "color_diffuse": [0.9, 0.6, 0.3],
                                "k_specular": 0.3, "exponent": 20.0}},
            "objects": [{"name": "q", "shape": "rectangle", "material": "m",
                         "transform": {"rotate": {"axis": [1, 0, 0], "angle": -90}}}],
            "lights": [{"type": "point", "position": [0.3, 1.2, 0.4], "intensity": [4.0, 4.0, 4.0]}],
            "render": {"spp": 4, "passes": 3, "bounces": 1, "patch_size": 0.5, **render}}


@pytest.mark.parametrize("value, words", [(0.0, "out of range"), (-0.1, "out of range"), (float("inf"), "range"),
                                          ("0.1", "number of metres"), (True, "number of metres")])
def test_a_bad_patch_size_names_the_file_and_the_key(tmp_path, value, words):
    path = tmp_path / "room.toml"
    body = repr(value).lower() if not isinstance(value, str) else f'"{value}"'
    body = {"inf": "inf", "true": "true"}.get(body, body)
    path.write_text('name = "room"\n[camera]\norigin = [0, 0, 5]\ntarget = [0, 0, 0]\nresolution = [8, 8]\n'
                    f"[render]\npatch_size = {body}\n")
    with pytest.raises(SceneError) as e:
        load_scene(path)
    text = str(e.value)
    assert f"{path}: render.patch_size:" in text and words in text, text


def test_the_patch_count_and_size_keys_choose_the_patches():
    d = open_room_scene()
    d["render"] = {"radiosity_patches": 500}
    scene = load(d)
    s = settings_for(scene)
    assert patch_count(scene, s.patch_size) >= 500 > patch_count(scene, s.patch_size * 1.05)
    d["render"] = {"radiosity_patches": 500, "patch_size": 0.25}
    assert settings_for(load(d)).patch_size == 0.25
    d["render"] = {"radiosity_patches": 0}
    with pytest.raises(SceneError, match="render.radiosity_patches"):
        load(d)


def test_a_sweep_over_patch_size_gives_one_point_per_size():
    d = open_room_scene()
    d["sweep"] = {"key": "render.patch_size", "values": [0.5, 0.25, 0.125]}
    scene = load(d)
    assert scene.sweep is not None
    sizes = [settings_for(with_value(scene, scene.sweep.key, v)).patch_size for v in scene.sweep.values]
    assert sizes == [0.5, 0.25, 0.125]
    with pytest.raises(SceneError, match="render.patch_size"):
        with_value(scene, "render.patch_size", -1.0)


def test_the_rung_applies_where_there_is_diffuse_light_to_carry():
    assert RUNG.applies(load(lone_quad()))
    dark = lone_quad()
    dark["lights"] = []
    assert not RUNG.applies(load(dark))
    black = lone_quad()
    black["materials"]["m"] = {"k_diffuse": 0.0, "k_specular": 0.3, "exponent": 20.0}
    assert not RUNG.applies(load(black))


def test_without_the_reference_passes_samples_the_rung_declines_saying_why(mi):
    scene = load(lone_quad())
    ref = ReferenceRender(global_passes=np.zeros((2, 16, 20, 3)), direct_passes=np.zeros((2, 16, 20, 3)),
                          bounce_passes=None)
    out = RUNG.render(scene, ref, {})
    assert not out.layers and not out.images and "JIT" in out.metadata["declined"]


def test_a_white_furnace_is_declined_saying_why(mi):
    """An albedo of 1 (the furnace scene's sphere): the system need not have a solution; the point is kept."""
    d = lone_quad()
    d["materials"]["m"] = {"k_diffuse": 1.0, "color_diffuse": [1.0, 1.0, 1.0]}
    result = render_scene(load(d), backend=MitsubaBackend())
    assert "albedo of 1" in result.metadata["rungs"]["radiosity"]["declined"]
    assert not any("radiosity" in k for k in result.layers)


def test_on_a_lone_surface_radiosity_is_local_illumination_with_shadow_rays(mi):
    """No light reaches the quad twice: R = Lv at the same samples (diffuse and specular), to float rounding;
    the rung's layers, its components with intervals and per object, and its metadata are in the result."""
    result = render_scene(load(lone_quad()), backend=MitsubaBackend())
    layers = result.layers
    for name in RUNG_LAYERS:
        assert name in layers, name
        assert layer_spec(name) is not None and layer_spec(name).help
    lv = layers["local_shadowed"].astype(np.float64)
    # the same light at the same samples, in two float32 shaders: each pixel a box filter of spp samples
    # (γ32_spp on either side), the samples' own terms a few roundings apart (γ32_8), the passes' mean rounded
    spp = int(result.metadata["render"]["spp"])
    tol = (2 * gamma32(spp) + gamma32(8) + gamma32(2)) * np.abs(lv).max()
    assert np.abs(layers["radiosity_gather"] - lv).max() <= tol
    # the Gouraud image interpolates the patches' mean radiosity: the same light, but only to the patch size
    lit = lv.sum(-1) > 0
    assert np.array_equal(layers["radiosity"].sum(-1) > 0, lit)
    assert np.abs(layers["gap_radiosity_recovers"]).max() <= tol + gamma32(1) * np.abs(lv).max()
    for name in ("gap.radiosity_recovers", "gap.radiosity_misses"):
        m = result.metrics[name]
        assert m["ci_low"] <= m["value"] <= m["ci_high"]
        assert COMPONENTS[name].layer in layers
    # its energy fraction Σ Y(R − Lv)/Σ Y(G): at most the per-pixel bound over every pixel (Rec. 709 weights sum
    # to 1), over the reference's luminance sum
    y_global = float((layers["global"].astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722])).sum())
    pixels = lv.shape[0] * lv.shape[1]
    assert abs(result.metrics["gap.radiosity_recovers"]["value"]) <= pixels * tol / y_global * (1 + gamma(pixels))
    per_object = {o["name"]: o for o in result.objects}
    for name in ("gap.radiosity_recovers", "gap.radiosity_misses"):
        m = per_object["q"][name]
        assert m["ci_low"] <= m["value"] <= m["ci_high"]
    meta = result.metadata["rungs"]["radiosity"]
    assert meta["converged"] and meta["patch_size"] == 0.5 and meta["energy_imbalance"] <= meta["tolerance"]


def test_a_scene_without_the_rung_has_no_radiosity_components(mi):
    d = lone_quad()
    d["lights"] = []
    result = render_scene(load(d), backend=MitsubaBackend())
    assert not any("radiosity" in k for k in result.layers)
    assert not any("radiosity" in k for k in result.metrics)


@pytest.mark.slow
def test_a_two_object_scene_recovers_interreflection(mi):
    """A floor and a wall at right angles: light from the wall reaches the floor; R − Lv > 0 where it does."""
    d = lone_quad(passes=3, spp=16)
    d["objects"].append({"name": "wall", "shape": "rectangle", "material": "m",
                         "transform": {"translate": [0, 1, -1]}})
    d["camera"] = dict(CAMERA, origin=[0.0, 1.0, 4.0], target=[0.0, 0.3, 0.0], resolution=[20, 16])
    result = render_scene(scene_from_dict(d), backend=MitsubaBackend())
    m = result.metrics["gap.radiosity_recovers"]
    assert m["ci_low"] > 0


@pytest.mark.slow
def test_on_a_glossy_ball_what_radiosity_misses_shows_on_the_ball(mi):
    """Radiosity carries only the diffuse part: the glossy reflection of the lit floor in the ball is missing
    (G − R > 0 beyond its interval there), and it is a larger share of the ball's light than of the floor's."""
    d = {"name": "glossy-ball",
         "camera": {"origin": [0.0, 1.2, 4.0], "target": [0.0, 0.5, 0.0], "up": [0.0, 1.0, 0.0], "fov": 35.0,
                    "resolution": [32, 32]},
         "materials": {"floor": {"k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]},
                       "ball": {"model": "blinn-phong", "k_diffuse": 0.3, "color_diffuse": [0.9, 0.3, 0.2],
                                "k_specular": 0.6, "exponent": 12.0}},
         "objects": [{"name": "floor", "shape": "rectangle", "material": "floor",
                      "transform": {"scale": 3.0, "rotate": {"axis": [1, 0, 0], "angle": -90}}},
                     {"name": "ball", "shape": "sphere", "material": "ball", "segments": 32, "rings": 16,
                      "transform": {"scale": 0.6, "translate": [0.0, 0.6, 0.0]}}],
         "lights": [{"type": "point", "position": [1.0, 3.0, 1.5], "intensity": [20.0, 20.0, 20.0]}],
         "render": {"spp": 64, "passes": 4, "bounces": 1, "radiosity_patches": 2000}}
    result = render_scene(load(d), backend=MitsubaBackend())
    per_object = {o["name"]: o for o in result.objects}
    ball, floor = per_object["ball"]["gap.radiosity_misses"], per_object["floor"]["gap.radiosity_misses"]
    assert ball["ci_low"] > 0, ball
    assert ball["ci_low"] > floor["ci_high"], (ball, floor)
