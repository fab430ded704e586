"""The Whitted rung (docs/design.md §6): W at the reference passes' own samples, paired with Lv; We; when it
applies; what it says where it cannot render."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_against_mitsuba import _scene  # noqa: E402

from compare.backends import ReferenceRender  # noqa: E402
from compare.local.passes import render_local_passes  # noqa: E402
from compare.local.render import LocalRenderer  # noqa: E402
from compare.mitsuba.samples import PassSamples  # noqa: E402
from compare.scene import scene_from_dict  # noqa: E402
from compare.whitted import WhittedRenderer  # noqa: E402
from compare.whitted.passes import render_whitted_passes  # noqa: E402
from compare.whitted.rung import RUNG, SHADED_LAYERS  # noqa: E402
from tests.scene.helpers import base_scene  # noqa: E402

EPS32 = float(np.finfo(np.float32).eps)


def test_w_is_lv_pass_by_pass_wherever_the_samples_see_no_mirror_or_glass(jit):
    scene = scene_from_dict(_scene())
    passes = [PassSamples(seed, 4) for seed in (11, 12)]
    w = render_whitted_passes(scene, passes, share=2, mi=jit,  # shares of 2 samples: the weighting of shares
                              shadings=tuple(SHADED_LAYERS))
    local = render_local_passes(scene, passes, {"lv": ("phong", True), "flat": ("flat", True)}, paired=("lv",),
                                mi=jit)
    lv = local["lv"]
    assert w.passes.shape == lv.total_passes.shape == (2, 36, 48, 3)
    np.testing.assert_array_equal(w.total, w.passes.astype(np.float64).mean(axis=0).astype(np.float32))
    # pixels all of whose samples see the floor or the Phong ball (object ids 1 and 4), in every pass: the
    # same shader on the same fragment; the two kernels sum a pixel's 4 samples in different orders (float32)
    ids = {}
    for p in passes:
        renderer = LocalRenderer(scene, samples=p, mi=jit)
        faces = renderer.faces_seen()
        ids[p.seed] = np.where(faces >= 0, renderer.vertices.face_object[np.maximum(faces, 0)] + 1, 0)
    plain = np.all([np.isin(o, (1, 4)).all(axis=-1) for o in ids.values()], axis=0)
    assert plain.mean() > 0.1
    scale = float(np.abs(lv.total_passes).max())
    np.testing.assert_allclose(w.passes[:, plain], lv.total_passes[:, plain], rtol=0, atol=8 * EPS32 * scale)
    # flat W there: the flat shadowed local frame (its means, as the layers)
    assert set(w.shaded) == {"flat"}
    np.testing.assert_allclose(w.shaded["flat"][plain], local["flat"].total[plain], rtol=0, atol=8 * EPS32 * scale)
    # where the samples see the mirror or the glass, Lv is black (no Phong terms) and W shows what they show
    delta = np.all([np.isin(o, (2, 3)).all(axis=-1) for o in ids.values()], axis=0)
    assert delta.mean() > 0.05 and not lv.total_passes[:, delta].any()
    assert (w.passes[:, delta] >= 0).all() and (w.passes[:, delta].max(axis=-1) > 0).mean() > 0.25
    assert (w.shaded["flat"][delta] >= 0).all() and (w.shaded["flat"][delta] != w.total[delta]).any()


def test_we_is_the_emitter_a_mirror_shows_and_nothing_else(jit):
    # a mirror facing an emissive quad (radiance 2) and, lower down, a lit diffuse quad: W on the mirror is
    # R·2 where it shows the emitter, R·(the diffuse quad) where it shows that; We only the former
    s = {
        "name": "we",
        "camera": {"origin": [1.5, 0.0, 0.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "resolution": [16, 24]},
        "materials": {"mirror": {"model": "mirror", "reflectance": 0.5},
                      "lamp": {"k_diffuse": 0.0, "emission": 2.0},
                      "white": {"k_diffuse": 0.8, "color_diffuse": 1.0}},
        "objects": [
            {"name": "mirror", "shape": "rectangle", "material": "mirror",
             "transform": {"rotate": [{"axis": [0, 1, 0], "angle": 90.0}]}},
            {"name": "lamp", "shape": "rectangle", "material": "lamp",
             "transform": {"scale": [3.0, 1.5, 1.0], "rotate": [{"axis": [0, 1, 0], "angle": -90.0}],
                           "translate": [3.0, 1.5, 0.0]}},
            {"name": "quad", "shape": "rectangle", "material": "white",
             "transform": {"scale": [3.0, 1.5, 1.0], "rotate": [{"axis": [0, 1, 0], "angle": -90.0}],
                           "translate": [3.0, -1.5, 0.0]}},
        ],
        # lighting the quad at 45° from below (the mirror's shadow falls on the lamp)
        "lights": [{"type": "directional", "direction": [1.0, 1.0, 0.0], "irradiance": 3.0}],
        "render": {"local_spp": 1},
    }
    scene = scene_from_dict(s)
    w, we = WhittedRenderer(scene, spp=1, mi=jit).render_images()
    top, bottom = w[: 12 - 1], w[12 + 1:]  # the rows showing the lamp, the quad (the seam at the middle row)
    np.testing.assert_allclose(top, 0.5 * 2.0, rtol=4 * EPS32)
    np.testing.assert_array_equal(we[: 12 - 1], w[: 12 - 1])
    np.testing.assert_allclose(bottom, 0.5 * 0.8 / np.pi * 3.0 / np.sqrt(2.0), rtol=16 * EPS32)
    assert not we[12 + 1:].any()


def test_the_rung_applies_to_scenes_with_a_mirror_or_glass_only():
    plain = scene_from_dict(base_scene())
    assert not RUNG.applies(plain)
    s = base_scene()
    s["materials"]["glass"] = {"model": "dielectric"}
    assert not RUNG.applies(scene_from_dict(s))  # a material no object uses
    s["objects"][0]["material"] = "glass"
    assert RUNG.applies(scene_from_dict(s))


def test_without_the_reference_passes_samples_the_rung_renders_nothing_and_says_why():
    s = base_scene()
    s["materials"]["shiny"] = {"model": "mirror"}
    g = np.zeros((2, 24, 32, 3), np.float32)
    out = RUNG.render(scene_from_dict(s), ReferenceRender(global_passes=g, direct_passes=g, bounce_passes=None), {})
    assert out.layers == {} and out.images == {} and "W = Lv" in out.metadata["skipped"]


@pytest.mark.parametrize("depth", [-1])
def test_a_negative_depth_is_refused(jit, depth):
    from compare.local.options import LocalRenderError

    with pytest.raises(LocalRenderError, match="depth"):
        WhittedRenderer(scene_from_dict(base_scene()), spp=1, depth=depth, mi=jit)


def test_gouraud_w_is_declined_with_its_reason_and_an_unknown_shading_refused(jit):
    from compare.local.options import LocalRenderError

    renderer = WhittedRenderer(scene_from_dict(_scene()), spp=1, mi=jit)
    with pytest.raises(LocalRenderError, match="camera as viewer"):
        renderer.render(shading="gouraud")
    with pytest.raises(LocalRenderError, match="unknown shading"):
        render_whitted_passes(scene_from_dict(_scene()), [PassSamples(1, 1)], shadings=("toon",), mi=jit)
