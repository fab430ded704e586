"""Same samples on both sides: every local frame is rendered at the reference passes' own film samples.

Under delta lights (point, spot, directional) the local model with shadow
rays and Mitsuba's direct illumination describe the same light: at the same
samples they are equal pass by pass, to float precision, whatever the
shading (smooth or flat), the lobe or the side seen (docs/design.md §2). So
the light-shape component of such a scene is 0 to float precision, not
merely within noise, and its interval too.
"""

from __future__ import annotations

import numpy as np
import pytest

from compare import metrics
from compare.backends import MitsubaBackend
from compare.comparison import LOCAL_MODES, PAIRED_MODES
from compare.metrics.display import luminance
from compare.presets import RenderOptions, prepare_scene
from compare.scene import scene_from_dict

LIGHTS = {
    "point": {"type": "point", "name": "lamp", "position": [1.5, 3.0, 2.0], "intensity": [18.0, 16.0, 14.0]},
    "spot": {"type": "spot", "name": "lamp", "position": [0.5, 3.5, 1.5], "target": [0.0, 0.4, 0.0],
             "intensity": [40.0, 40.0, 40.0], "cutoff_angle": 25.0, "beam_width": 15.0},
    "directional": {"type": "directional", "name": "lamp", "direction": [-0.4, -1.0, -0.5],
                    "irradiance": [2.5, 2.5, 2.5]},
}


def _scene(light: dict):
    """A smooth glossy sphere, a flat-shaded Phong ball, a two-sided glossy card seen from its back, a floor."""
    d = {
        "name": "same-samples",
        "camera": {"origin": [0.0, 1.6, 5.0], "target": [0.0, 0.5, 0.0], "fov": 40.0, "resolution": [64, 48]},
        "materials": {
            "floor": {"k_diffuse": 0.7, "color_diffuse": [0.9, 0.9, 0.8]},
            "glossy": {"model": "blinn-phong", "k_diffuse": 0.5, "color_diffuse": [0.8, 0.3, 0.2],
                       "k_specular": 0.4, "exponent": 60.0},
            "faceted": {"model": "phong", "k_diffuse": 0.4, "color_diffuse": [0.2, 0.5, 0.8], "k_specular": 0.5,
                        "exponent": 25.0},
            "card": {"model": "blinn-phong", "k_diffuse": 0.6, "color_diffuse": [0.3, 0.8, 0.3],
                     "k_specular": 0.3, "exponent": 12.0, "two_sided": True},
        },
        "objects": [
            {"name": "floor", "shape": "rectangle", "material": "floor",
             "transform": {"rotate": [{"axis": [1, 0, 0], "angle": -90.0}], "scale": 4.0}},
            {"name": "sphere", "shape": "sphere", "material": "glossy", "segments": 48, "rings": 24,
             "transform": {"translate": [-0.9, 0.6, 0.0], "scale": 0.6}},
            {"name": "ball", "shape": "sphere", "material": "faceted", "segments": 10, "rings": 6, "smooth": False,
             "transform": {"translate": [0.8, 0.5, 0.4], "scale": 0.5}},
            # its front faces away from the camera and the light: both see its back
            {"name": "card", "shape": "rectangle", "material": "card",
             "transform": {"rotate": [{"axis": [0, 1, 0], "angle": 160.0}], "scale": 0.5,
                           "translate": [0.1, 0.9, -1.0]}},
        ],
        "lights": [light],
        "render": {"bounces": 1, "max_depth": 3},
    }
    return prepare_scene(scene_from_dict(d), RenderOptions())


@pytest.fixture(scope="module")
def renders(variant_choice):
    """Per light: the scene, the reference and the local frames at its samples (preview quality)."""
    import mitsuba as mi

    mi.set_variant(variant_choice.name)
    if variant_choice.name.startswith("scalar"):
        pytest.skip("the reference's own samples can be followed in a JIT variant only")
    backend = MitsubaBackend()
    out = {}
    for kind, light in LIGHTS.items():
        scene = _scene(light)
        ref = backend.render_reference(scene, target_error=None)
        local = backend.render_local(scene, LOCAL_MODES, reference=ref, paired=PAIRED_MODES)
        out[kind] = (scene, ref, local)
    return out


@pytest.mark.parametrize("kind", list(LIGHTS))
def test_local_with_shadow_rays_equals_mitsuba_direct_pass_by_pass(renders, kind):
    """relMSE(Lv_p, D_p) ≤ 1e-6 in every pass at preview quality (64 samples per pixel per pass)."""
    scene, ref, local = renders[kind]
    assert scene.render.spp == 64 and ref.spp == 64
    lv = local["local_shadowed"]
    assert lv.samples == "reference passes" and lv.passes is not None and lv.passes.shape == ref.direct_passes.shape
    for p in range(ref.direct_passes.shape[0]):
        value = metrics.compute("relmse", ref.direct_passes[p], lv.passes[p]).value
        assert value <= 1e-6, (kind, p, value)
    # every object is in view, lit, and drawn by both renderers
    ids = local["local"].object_id
    assert set(np.unique(ids)) == {0, 1, 2, 3, 4}
    assert luminance(ref.direct_passes.mean(axis=0)).max() > 0.1


@pytest.mark.parametrize("kind", list(LIGHTS))
def test_light_shape_of_a_delta_lit_scene_is_zero_to_float_precision(renders, kind):
    """D − Lv in every pass: each pixel a box filter of 64 float32 samples on both sides, so each pass's
    difference is within γ_64 of its value (64 float32 roundings) and the energy fraction, its value and both
    ends of its interval, within γ_64 of Σ Y(D) / Σ Y(G) ≤ 1."""
    _, ref, local = renders[kind]
    d = metrics.decompose(local=local["local"].passes, local_shadowed=local["local_shadowed"].passes,
                          direct_passes=ref.direct_passes, global_passes=ref.global_passes)
    eps = float(np.finfo(np.float32).eps)
    bound = 64 * eps / (1 - 64 * eps)
    ls = d.light_shape.energy_fraction
    assert max(abs(ls.value), abs(ls.ci_low), abs(ls.ci_high)) <= bound, (kind, ls, bound)
    # shadowing is what the floor's shadows take away: large and certain
    assert d.shadowing.energy_fraction.ci_high < -0.01


def test_the_local_images_stay_anti_aliased_local_renders(renders):
    """The mean of the passes is what users see: every pixel the mean of P·spp samples, the silhouettes
    anti-aliased (intermediate values between an object and the floor), the same for every shading."""
    _, ref, local = renders["point"]
    for name in LOCAL_MODES:
        img = local[name]
        passes = img.passes if img.passes is not None else None
        if passes is not None:
            # the mean of P non-negative float32 passes, summed in float32 at worst and rounded once to float32:
            # within γ_P + u of the exact mean, relative (u the float32 unit roundoff, Higham §3.1)
            u = float(np.finfo(np.float32).eps) / 2
            p = passes.shape[0]
            rtol = p * u / (1 - p * u) + u
            np.testing.assert_allclose(img.total, passes.mean(axis=0, dtype=np.float64), rtol=rtol, atol=0)
    alpha_like = luminance(local["local"].total)
    assert len(np.unique(np.round(alpha_like, 4))) > 500  # smooth gradations, not a few hard levels
