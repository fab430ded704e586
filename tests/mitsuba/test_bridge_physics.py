"""The bridge to Mitsuba, checked against closed forms on every available variant."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.mitsuba import bridge, variants
from compare.scene import scene_from_dict


def _available_variants():
    import mitsuba as mi

    out = []
    for v in ("scalar_rgb", "llvm_ad_rgb", "cuda_ad_rgb"):
        if v not in mi.variants():
            continue
        try:
            variants.choose_variant(v)
        except Exception:
            continue
        out.append(v)
    return out


def _quad_scene(light: dict, rho: float = 0.8, res: int = 9) -> dict:
    return {
        "name": "quad",
        "camera": {"origin": [0.0, 0.0, 5.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": 2.0, "resolution": [res, res]},
        "materials": {"grey": {"k_diffuse": rho, "color_diffuse": [1.0, 1.0, 1.0]}},
        "objects": [{"name": "quad", "shape": "rectangle", "material": "grey", "transform": {"scale": 2.0}}],
        "lights": [light],
    }


def _centre_radiance(mi, scene_dict, spp=64):
    scene = scene_from_dict(scene_dict)
    ms = bridge.load(scene, mi, integrator={"type": "direct"}, spp=spp)
    img = np.asarray(mi.render(ms, spp=spp, seed=1))
    h, w, _ = img.shape
    return img[h // 2, w // 2]


@pytest.fixture(params=_available_variants())
def variant_mi(request, variant_choice):
    import mitsuba as mi

    with mi.variant_context(request.param):
        yield mi


def test_point_light_on_quad_matches_inverse_square(variant_mi):
    """L = ρ/π · I/d² at the foot of the perpendicular (cosθ = 1)."""
    rho, intensity, d = 0.8, 10.0, 2.0
    got = _centre_radiance(variant_mi, _quad_scene({"type": "point", "position": [0.0, 0.0, d], "intensity": intensity}, rho))
    expected = rho / math.pi * intensity / d**2
    np.testing.assert_allclose(got, expected, rtol=0.01)


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0])
def test_directional_light_on_quad_matches_lambert(variant_mi, theta_deg):
    """L = ρ/π · E·cosθ for a directional light travelling at θ to the normal."""
    rho, e = 0.8, 3.0
    t = math.radians(theta_deg)
    light = {"type": "directional", "direction": [math.sin(t), 0.0, -math.cos(t)], "irradiance": e}
    got = _centre_radiance(variant_mi, _quad_scene(light, rho))
    np.testing.assert_allclose(got, rho / math.pi * e * math.cos(t), rtol=0.01)


def test_bridge_keeps_objects_separate_and_named(mi):
    """optimize=False keeps one Mitsuba shape per object, with the object's name as id."""
    d = _quad_scene({"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 1.0})
    d["objects"].append({"name": "ball", "shape": "sphere", "material": "grey",
                         "transform": {"translate": [0.0, 0.0, 1.0], "scale": 0.2}})
    scene = scene_from_dict(d)
    ms = bridge.load(scene, mi)
    assert sorted(s.id() for s in ms.shapes()) == ["ball", "quad"]
    tri = {s.id(): s.face_count() for s in ms.shapes()}
    assert tri == {o.name: o.mesh.face_count for o in scene.objects}


def test_bridge_sends_identical_triangles(mi):
    """Mitsuba's vertex positions are the scene's world-space positions in float32."""
    d = _quad_scene({"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 1.0})
    d["objects"][0]["transform"] = {"scale": [2.0, 0.5, 1.0], "rotate": {"axis": [0, 0, 1], "angle": 30},
                                    "translate": [0.1, 0.2, 0.3]}
    scene = scene_from_dict(d)
    ms = bridge.load(scene, mi)
    params = mi.traverse(ms.shapes()[0])
    got = np.asarray(params["vertex_positions"]).reshape(-1, 3)
    np.testing.assert_array_equal(got, scene.objects[0].world_mesh().positions.astype(np.float32))


def test_dark_lights_are_left_out_of_the_mitsuba_scene(mi):
    """A light of zero power emits nothing; Mitsuba would still spend emitter samples on it."""
    d = _quad_scene({"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 1.0})
    d["lights"].append({"type": "ambient", "radiance": 0.0})
    ms = bridge.load(scene_from_dict(d), mi)
    assert len(ms.emitters()) == 1
    assert not ms.emitters()[0].is_environment()


def test_analytic_shapes_only_on_request(mi):
    """analytic=True swaps the tessellation for Mitsuba's own shapes; a flat quad renders the same."""
    d = _quad_scene({"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 10.0})
    scene = scene_from_dict(d)
    meshes = bridge.load(scene, mi, integrator={"type": "direct"}, spp=16)
    analytic = bridge.load(scene, mi, integrator={"type": "direct"}, spp=16, analytic=True)
    assert str(meshes.shapes()[0]).startswith("Mesh[") and str(analytic.shapes()[0]).startswith("Rectangle[")
    a = np.asarray(mi.render(meshes, spp=16, seed=3))
    b = np.asarray(mi.render(analytic, spp=16, seed=3))
    np.testing.assert_allclose(a, b, rtol=1e-4, atol=1e-6)


def test_analytic_sphere_refuses_non_uniform_scale(mi):
    d = _quad_scene({"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 1.0})
    d["objects"][0] = {"name": "egg", "shape": "sphere", "material": "grey", "transform": {"scale": [1.0, 0.3, 1.0]}}
    with pytest.raises(ValueError, match="non-uniform scale"):
        bridge.to_mitsuba_dict(scene_from_dict(d), mi, analytic=True)
