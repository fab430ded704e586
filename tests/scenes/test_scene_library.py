"""The scene library: every scene renders, and each one's measured gap agrees with its description.

The scenes are rendered small (tests must stay fast on two cores); every claim is
checked against the confidence intervals the reference's own passes give.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from compare import metrics
from compare.pipeline import render_scene
from compare.presets import RenderOptions
from compare.scene import load_scene, scene_files, scene_from_dict, set_key_path, sweep_points

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"


def _small(scene, long_side: int, **render):
    """The scene with its resolution scaled so the long side is ``long_side`` pixels, and render settings."""
    w, h = scene.camera.resolution
    s = long_side / max(w, h)
    data = {k: v for k, v in scene.raw.items() if k != "sweep"}
    data = set_key_path(data, "camera.resolution", [max(4, round(w * s)), max(4, round(h * s))])
    for key, value in render.items():
        data = set_key_path(data, f"render.{key}", value)
    return scene_from_dict(data, source=scene.source, base_dir=scene.base_dir)


@lru_cache(maxsize=None)
def _result(name: str, point: int = 0, long_side: int = 64, spp: int = 32, passes: int = 4, bounces: int = 3):
    scene = load_scene(SCENES / f"{name}.toml")
    label, point_scene = sweep_points(scene)[point]
    small = _small(point_scene, long_side, spp=spp, passes=passes, bounces=bounces, local_spp=4)
    return render_scene(small, RenderOptions(quality="final"), label=label)


def _value(result, key):
    return result.metrics[key]["value"]


COMPONENTS = ("gap.shadowing", "gap.ambient", "gap.sky_occlusion", "gap.light_shape", "gap.reflection",
              "gap.indirect")


def _largest(result) -> str:
    return max(COMPONENTS, key=lambda k: abs(_value(result, k)))


def _points():
    out = []
    for f in scene_files(SCENES):
        scene = load_scene(f)
        out += [(scene.name, i) for i in range(len(sweep_points(scene)))]
    return out


@pytest.mark.parametrize("name, point", _points(), ids=[f"{n}[{p}]" for n, p in _points()])
def test_every_scene_point_renders(name, point, mi):
    result = _result(name, point, long_side=24, spp=8, passes=3, bounces=2)
    for layer in ("local", "local_flat", "local_gouraud", "local_shadowed", "direct", "global", "gap_total"):
        assert np.isfinite(result.layers[layer]).all(), layer
    assert result.layers["global"].max() > 0, "the reference image is black"
    for key in ("gap.total",) + COMPONENTS:
        m = result.metrics[key]
        assert m["ci_low"] <= m["value"] <= m["ci_high"], key


def test_shadows_shadowing_is_the_largest_component(mi):
    r = _result("shadows")
    assert _largest(r) == "gap.shadowing", {k: _value(r, k) for k in COMPONENTS}
    # located in the shadow region: where the shadow rays remove light, on the floor
    shadow = r.layers["gap_shadowing"].sum(-1) < 0
    floor_id = 1 + [o.name for o in load_scene(SCENES / "shadows.toml").objects].index("floor")
    on_floor = r.layers["object_id"] == floor_id
    assert (shadow & on_floor).sum() > 0.8 * shadow.sum()


@pytest.mark.parametrize("name", ["cornell", "color-bleeding"])
def test_interreflection_scenes_indirect_is_the_largest(name, mi):
    r = _result(name)
    assert _largest(r) == "gap.indirect", {k: _value(r, k) for k in COMPONENTS}
    assert r.metrics["gap.indirect"]["ci_low"] > 0


def test_sky_missing_light_sits_where_objects_occlude_the_sky(mi):
    """On the ground, the light the local model adds in excess is near the objects, not in the open."""
    r = _result("sky", long_side=96)
    scene = load_scene(SCENES / "sky.toml")
    ids = r.layers["object_id"]
    ground = ids == 1 + [o.name for o in scene.objects].index("ground")
    objects = (ids > 0) & ~ground
    distance = ndimage.distance_transform_edt(~objects)  # pixels to the nearest object pixel
    # the sky the objects hide from the ground: D − L (no other light: sky occlusion and the ambient term's own
    # error, which is 0 on the diffuse ground)
    missing = metrics.luminance(r.layers["direct"] - r.layers["local"]) / metrics.luminance(r.layers["local"])
    near = ground & (distance <= 3)
    far = ground & (distance >= 25)
    assert near.sum() > 20 and far.sum() > 20
    assert missing[near].mean() < -0.10, "the ground next to the objects should lose >10 % of its sky"
    assert missing[far].mean() > missing[near].mean() / 3
    assert r.metrics["gap.sky_occlusion"]["ci_high"] < 0
    occluded = r.layers["gap_sky_occlusion"]
    assert metrics.luminance(occluded)[near].mean() < metrics.luminance(occluded)[far].mean()


def test_integrating_sphere_indirect_fraction_equals_albedo(mi):
    """Global = direct/(1−ρ) inside a closed sphere, so the indirect share of the energy is ρ = 0.5.

    The sphere is tessellated (96 × 48 flat facets with smooth normals): the form factors
    differ from a true sphere's by far less than the 0.5 % allowed on top of the interval.
    """
    r = _result("integrating-sphere", long_side=48, bounces=4)
    rho = load_scene(SCENES / "integrating-sphere.toml").materials["inside"].rho_d[0]
    m = r.metrics["gap.indirect"]
    assert m["ci_low"] - 0.005 <= rho <= m["ci_high"] + 0.005, m


def test_furnace_reference_equals_the_emitter_radiance(mi):
    """ρ = 1 under a uniform emitter of radiance 1: the reference is 1 everywhere, within its noise."""
    from scipy import stats

    passes = 8
    r = _result("furnace", long_side=32, spp=32, passes=passes)
    g, se = r.layers["global"].astype(np.float64), r.layers["stderr_global"].astype(np.float64)
    z = (g.mean() - 1.0) / np.sqrt((se**2).sum() / se.size**2)
    assert abs(z) < 4, (g.mean(), z)
    # per pixel: Student's t with P − 1 degrees of freedom (the standard error comes from P passes);
    # two-sided 0.1 % quantile, so about 0.1 % of pixels exceed it by chance
    inside = se > 0
    t = np.abs(g[inside] - 1.0) / se[inside]
    frac_outliers = (t > stats.t.ppf(1 - 0.0005, passes - 1)).mean()
    assert frac_outliers < 0.01, frac_outliers


def test_shading_models_phong_beats_gouraud_beats_flat(mi):
    """Against the reference's direct light (Mitsuba shades with the interpolated normals too)."""
    r = _result("shading-models", long_side=96, spp=64)
    direct = r.layers["direct"]
    err = {name: metrics.relmse(direct, r.layers[name]).value for name in ("local", "local_gouraud", "local_flat")}
    assert err["local"] < err["local_gouraud"] < err["local_flat"], err


@pytest.mark.parametrize("name, point", [("shadows", 0), ("light-types", 0), ("light-types", 1), ("light-types", 2)])
def test_under_delta_lights_local_with_shadow_rays_is_mitsubas_direct_light(name, point, mi):
    """Point, spot and directional lights have no shape: at the same samples D − Lv is 0 in every pass up to
    float32 rounding (each pixel a box filter of N float32 samples on both sides: γ_N of its value), so no
    pixel is significant, not even on silhouettes, while the total gap is significant over much of the image."""
    r = _result(name, point)
    assert r.metadata["render"]["local_samples"] == "reference passes"
    assert r.metrics["significance.gap_light_shape"]["value"] == 0.0, r.metrics["significance.gap_light_shape"]
    assert r.metrics["significance.gap_total"]["value"] > 0.05
    n, u = r.metadata["render"]["spp"], float(np.finfo(np.float32).eps) / 2
    bound = 2 * n * u / (1 - n * u)  # D and Lv, each within γ_N, over Σ Y(G) ≥ Σ Y(D)
    ls = r.metrics["gap.light_shape"]
    assert max(abs(ls[k]) for k in ("value", "ci_low", "ci_high")) <= bound, (ls, bound)


def test_under_the_sky_sky_occlusion_is_significant_where_the_sphere_occludes_it(mi):
    """The ambient light is a uniform sky: the local model adds it unoccluded, while Mitsuba's direct light
    is occluded — by the sphere on the floor around it, by the floor on the sphere's underside.  Ds − Ls is
    then significant on both objects, and negative wherever it is; light shape (no other light) is 0."""
    r = _result("light-types", 3)
    assert r.metrics["significance.gap_sky_occlusion"]["value"] > 0.05
    assert r.metrics["gap.sky_occlusion"]["ci_high"] < 0
    assert r.metrics["significance.gap_light_shape"]["value"] == 0.0
    sig, ids = r.layers["significance_gap_sky_occlusion"], r.layers["object_id"]
    assert (sig < 0).sum() > 0.95 * (sig != 0).sum()
    names = [o.name for o in load_scene(SCENES / "light-types.toml").objects]
    for name in ("floor", "sphere"):
        assert (sig[ids == 1 + names.index(name)] < 0).mean() > 0.1, name
