"""The reflection-probe rung (docs/design.md §6): Le at the reference passes' own samples, paired with Lv; its
place on the ladder; what it says where it cannot render; the decomposition's split of reflection/refraction."""

from __future__ import annotations

import numpy as np

from compare import metrics
from compare.backends import ReferenceRender
from compare.local.passes import render_local_passes
from compare.local.render import LocalRenderer
from compare.metrics import components as comp
from compare.mitsuba.samples import PassSamples
from compare.probes.passes import render_probe_passes
from compare.probes.rung import RUNG, SHADED_LAYERS
from compare.rungs import BUILTIN
from compare.scene import scene_from_dict
from tests.rounding import gamma32
from tests.scene.helpers import base_scene


def _mirror_ball_scene() -> dict:
    s = base_scene()
    s["materials"]["mirror"] = {"model": "mirror", "reflectance": 0.9}
    s["objects"][0]["material"] = "mirror"
    return s


def test_le_is_lv_pass_by_pass_bit_for_bit_wherever_the_samples_see_no_mirror(jit):
    """And flat (Gouraud) Le the flat (Gouraud) shadowed local frames' means, from the same probes."""
    scene = scene_from_dict(_mirror_ball_scene())
    passes = [PassSamples(seed, 4) for seed in (11, 12)]
    le = render_probe_passes(scene, passes, size=8, share=2, mi=jit,  # shares of 2: the weighting of shares
                             shadings=tuple(SHADED_LAYERS))
    modes = {"lv": ("phong", True), "flat": ("flat", True), "gouraud": ("gouraud", True)}
    local = render_local_passes(scene, passes, modes, paired=("lv",), share=2, mi=jit)
    lv = local["lv"]
    assert le.passes.shape == lv.total_passes.shape == (2, 24, 32, 3)
    np.testing.assert_array_equal(le.total, le.passes.astype(np.float64).mean(axis=0).astype(np.float32))
    plain = np.ones((24, 32), bool)
    for p in passes:
        renderer = LocalRenderer(scene, samples=p, mi=jit)
        faces = renderer.faces_seen()
        plain &= ((faces < 0) | (renderer.vertices.face_object[np.maximum(faces, 0)] == 1)).all(axis=-1)
    assert plain.mean() > 0.5
    np.testing.assert_array_equal(le.passes[:, plain], lv.total_passes[:, plain])
    assert set(le.shaded) == {"flat", "gouraud"}
    for shading, image in le.shaded.items():
        np.testing.assert_array_equal(image[plain], local[shading].total[plain])
        assert (image[~plain] > local[shading].total[~plain]).any() and (image != le.total).any()
    [probe] = le.probes
    assert probe.object_index == 0 and probe.hidden and probe.texels.shape == (6, 8, 8, 3)
    # the ball's bounding-box centre: its float32 vertices (the unit sphere's, scaled by 0.5 and moved to y = 1:
    # a few roundings, γ32_4, of |t| + s = 1.5 each), their extremes halved in float64
    np.testing.assert_allclose(probe.centre, [0.0, 1.0, 0.0], rtol=0, atol=gamma32(4) * 1.5)
    assert (le.passes[:, ~plain] > lv.total_passes[:, ~plain]).any()  # the ball shows the floor and the sky


def test_the_rung_comes_before_whitted_and_applies_where_whitted_does():
    from compare.whitted.rung import RUNG as WHITTED

    assert list(BUILTIN)[:2] == ["probes", "whitted"] and RUNG.name == "probes"
    unused, glass, mirror = base_scene(), base_scene(), _mirror_ball_scene()
    for s in (unused, glass):
        s["materials"]["glass"] = {"model": "dielectric"}
    glass["objects"][1]["material"] = "glass"
    for data, expected in ((base_scene(), False), (unused, False), (glass, True), (mirror, True)):
        scene = scene_from_dict(data)  # a material no object uses does not count
        assert RUNG.applies(scene) is WHITTED.applies(scene) is expected


def test_without_the_reference_passes_samples_the_rung_renders_nothing_and_says_why():
    g = np.zeros((2, 24, 32, 3), np.float32)
    out = RUNG.render(scene_from_dict(_mirror_ball_scene()),
                      ReferenceRender(global_passes=g, direct_passes=g, bounce_passes=None), {})
    assert out.layers == {} and out.images == {} and "Le = Lv" in out.metadata["skipped"]


def test_probe_reflection_and_probe_error_split_reflection_exactly():
    rng = np.random.default_rng(3)
    images = {name: rng.uniform(0.0, 2.0, (6, 5, 3)) for name in comp.IMAGES if name != "ambient_reflectance"}
    got = {c.name: c.evaluate(images) for c in metrics.components_for(0) if c.name.startswith("gap.")}
    # three float64 images of magnitude ≤ 2 added in two orders: within a few units of roundoff of 6
    np.testing.assert_allclose(got["gap.probe_reflection"] + got["gap.probe_error"], got["gap.reflection"],
                               rtol=0, atol=4 * np.finfo(np.float64).eps * 6)
    assert not comp.COMPONENTS["gap.probe_reflection"].additive and not comp.COMPONENTS["gap.probe_error"].additive
    # the probe rung not rendered: Le is Lv, so the probes capture nothing and their error is all of W − Lv
    without = {c.name: c for c in metrics.components_for(0, images=set(comp.IMAGES) - {"local_probe"})}
    assert without["gap.probe_error"].coefficients == {"whitted": 1.0, "local_shadowed": -1.0}
    assert without["gap.probe_reflection"].coefficients == {"whitted_emitted": -1.0}
    # neither Le nor W (no mirror or glass): both vanish
    plain = {c.name: c for c in metrics.components_for(0, images=("local", "local_shadowed", "direct", "global"))}
    assert plain["gap.probe_error"].terms == () and plain["gap.probe_reflection"].terms == ()
