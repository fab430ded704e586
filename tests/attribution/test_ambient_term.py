"""The ambient term's own error, apart from sky occlusion: a glossy sphere under a uniform sky.

Under a uniform sky of radiance L_a, unoccluded, a convex glossy surface
reflects L_a·(ρ_d + ρ_s·A(θ_v)) toward the eye (A the lobe's directional
albedo, 1.03 near normal view and 0.17 at 69° for Blinn-Phong n = 50), while
the local model's ambient term is ρ_a·L_a. That difference is the ambient
component (Lx − Lv); what an occluder then takes from the sky is sky
occlusion (Ds − Ls); light shape and shadowing stay 0 (docs/design.md §4).
"""

from __future__ import annotations

import numpy as np
import pytest

from compare.pipeline import render_scene
from compare.presets import RenderOptions
from compare.scene import scene_from_dict

L_A = 1.0


def _scene(floor: bool) -> dict:
    objects = [{"name": "ball", "shape": "sphere", "material": "glossy", "segments": 64, "rings": 32}]
    if floor:  # the ball rests on a wide floor: its lower half sees the floor, not the sky
        objects.append({"name": "floor", "shape": "rectangle", "material": "floor",
                        "transform": {"rotate": [{"axis": [1, 0, 0], "angle": -90.0}], "scale": 20.0,
                                      "translate": [0.0, -1.0, 0.0]}})
    return {
        "name": "glossy-sky" + ("-floor" if floor else ""),
        "camera": {"origin": [0.0, 0.8, 4.5], "target": [0.0, 0.0, 0.0], "fov": 36.0, "resolution": [56, 56]},
        "materials": {"glossy": {"model": "blinn-phong", "k_diffuse": 0.5, "k_specular": 0.4, "exponent": 50.0},
                      "floor": {"k_diffuse": 0.5}},
        "objects": objects,
        "lights": [{"type": "ambient", "name": "sky", "radiance": [L_A, L_A, L_A]}],
        "render": {"bounces": 2},
    }


@pytest.fixture(scope="module")
def results(variant_choice):
    import mitsuba as mi

    mi.set_variant(variant_choice.name)
    options = RenderOptions(variant=variant_choice.name)
    return {floor: render_scene(scene_from_dict(_scene(floor)), options) for floor in (False, True)}


def _fraction(result, name, obj=None):
    if obj is None:
        return result.metrics[name]
    return next(o for o in result.objects if o["name"] == obj)[name]


def _contains_zero(entry) -> bool:
    return entry["ci_low"] <= 0.0 <= entry["ci_high"]


def test_the_ambient_component_carries_the_lobes_albedo_and_nothing_else_does(results):
    """Alone under the sky: Mitsuba's direct light equals the exact unoccluded sky within its noise (sky
    occlusion holds 0), nothing is lit by a light (shadowing exactly 0), there is no other emitter (light
    shape 0 to float precision: D − Ds and Lx − Ls are both 0 pass by pass), nothing to interreflect
    (indirect holds 0): the whole gap is the ambient term's own error, and it is far from 0."""
    r = results[False]
    assert r.metadata["render"]["local_samples"] == "reference passes"
    ambient = _fraction(r, "gap.ambient")
    assert ambient["ci_high"] < 0 or ambient["ci_low"] > 0
    assert abs(ambient["value"]) > 0.03
    assert _contains_zero(_fraction(r, "gap.sky_occlusion")), _fraction(r, "gap.sky_occlusion")
    assert _contains_zero(_fraction(r, "gap.indirect"))
    assert _fraction(r, "gap.shadowing")["value"] == 0.0
    eps = float(np.finfo(np.float32).eps)
    light_shape = _fraction(r, "gap.light_shape")
    assert max(abs(light_shape[k]) for k in ("value", "ci_low", "ci_high")) <= 256 * eps, light_shape
    total = _fraction(r, "gap.total")
    assert total["ci_low"] <= ambient["value"] <= total["ci_high"]
    # per object too
    assert _contains_zero(_fraction(r, "gap.sky_occlusion", "ball"))
    # the layer: the lobe reflects more than ρ_a·L_a near normal view and less toward the rim
    gap = r.layers["gap_ambient"][..., 0]
    ids = r.layers["object_id"]
    centre, rim = gap[28, 28], gap[ids == 1].min()
    assert centre > 0 > rim


def test_an_occluder_moves_what_it_takes_from_the_sky_into_sky_occlusion(results):
    """On a floor the ball's lower half sees the floor: its sky occlusion is significantly negative, its
    ambient component the same image as alone (the same surface, view and samples), light shape still 0."""
    alone, on_floor = results[False], results[True]
    ball = _fraction(on_floor, "gap.sky_occlusion", "ball")
    assert ball["ci_high"] < 0, ball
    assert _fraction(on_floor, "gap.sky_occlusion")["ci_high"] < 0
    assert _fraction(on_floor, "gap.shadowing")["value"] == 0.0
    eps = float(np.finfo(np.float32).eps)
    light_shape = _fraction(on_floor, "gap.light_shape")
    assert max(abs(light_shape[k]) for k in ("value", "ci_low", "ci_high")) <= 256 * eps, light_shape
    # pixels that see only the ball in both renders: the same ambient-term error, to float32 rounding
    both = (alone.layers["object_id"] == 1) & (on_floor.layers["object_id"] == 1)
    interior = both & np.roll(both, 1, 0) & np.roll(both, -1, 0) & np.roll(both, 1, 1) & np.roll(both, -1, 1)
    assert interior.sum() > 300
    a, b = alone.layers["gap_ambient"][interior], on_floor.layers["gap_ambient"][interior]
    np.testing.assert_allclose(a, b, rtol=0, atol=8 * eps * L_A)
