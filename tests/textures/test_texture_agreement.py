"""Textured surfaces: local illumination equals Mitsuba's direct illumination at the same samples (docs/design.md §8).

Where local illumination is exact (a lit point that sees its delta lights), the local image must equal the
reference's direct light; with textures that holds only if both renderers filter the same texels at the same
texture coordinates with the same formula. Both see the same samples (compare.mitsuba.samples), so the only
differences left are float32 roundings: of the texture coordinates (the local renderer interpolates them with its
own perspective-correct barycentrics, Mitsuba with its intersection's), which move a bilinear lookup by at most
W·δuv·(largest texel step), and of the shading arithmetic (a few ε). With W = 8 texels and δuv of a few ε, every
pixel must agree to 64·ε of the image's largest value.
"""

from __future__ import annotations

import numpy as np
import pytest

from compare.local import LocalRenderer
from compare.mitsuba import bridge
from compare.mitsuba.samples import PassSamples, sampler_seed

from .helpers import EPS, checker, quad_scene, write_png


def _jit(mi):
    if not mi.variant().startswith(("llvm", "cuda")):
        pytest.skip("a reference pass's samples are reproduced in a JIT variant only")


def _pair(mi, scene, *, seed=7, spp=4, shading="phong"):
    """(local with shadow rays, Mitsuba direct) at the very same sample positions."""
    ms = bridge.load(scene, mi, integrator={"type": "direct"}, spp=spp)
    direct = np.asarray(mi.render(ms, spp=spp, seed=seed), dtype=np.float64)[..., :3]
    local = LocalRenderer(scene, mi=mi, samples=PassSamples(sampler_seed(seed, scene.render.seed), spp))
    return local.render(shading=shading, shadows=True), direct


def _check(local, direct, what):
    err = np.abs(local.total.astype(np.float64) - direct)
    bound = 64 * EPS * direct.max()
    relmse = float(np.mean((local.total - direct) ** 2 / (direct**2 + 1e-2)))
    assert direct.max() > 0.05 and (local.alpha > 0).mean() > 0.5, "the quad must be lit and fill the image"
    assert err.max() <= bound, f"{what}: worst pixel off by {err.max():.3g} (bound {bound:.3g}), relMSE {relmse:.3g}"
    assert relmse <= 1e-3


@pytest.mark.parametrize("wrap", ["repeat", "mirror", "clamp", ["repeat", "clamp"]])
def test_a_checkerboard_quad_under_a_point_light_matches_mitsuba_direct_to_float_precision(mi, tmp_path, wrap):
    _jit(mi)
    write_png(tmp_path, "checker.png", checker())
    # texture coordinates beyond [0, 1] (a transform of the quad cannot do it: the tiling comes from the factor)
    material = {"color_diffuse": {"texture": "checker.png", "wrap": wrap}, "k_diffuse": 0.9,
                "k_specular": 0.05, "exponent": 20.0}
    local, direct = _pair(mi, quad_scene(tmp_path, material))
    _check(local, direct, f"wrap {wrap}")


@pytest.mark.parametrize("light", [{"type": "point", "position": [0.0, 0.5, 2.5], "intensity": 5.0},
                                   {"type": "spot", "position": [-1.0, 1.5, 2.0], "intensity": 8.0,
                                    "target": [0.0, 0.0, 0.0], "cutoff_angle": 40.0},
                                   {"type": "directional", "direction": [0.3, -0.5, -1.0], "irradiance": 1.5}])
def test_a_textured_specular_colour_with_an_offset_matches_mitsuba_direct(mi, tmp_path, light):
    """ρ_s(uv) = k_s·(offset + factor·texel), as a glTF metal's F0 maps, beside a textured ρ_d; one light each
    (Mitsuba's direct integrator samples one emitter per sample: with two, its image is noisy)."""
    _jit(mi)
    write_png(tmp_path, "checker.png", checker())
    material = {"color_diffuse": {"texture": "checker.png", "factor": [0.8, 0.7, 0.6]}, "k_diffuse": 0.5,
                "color_specular": {"texture": "checker.png", "factor": 0.4, "offset": 0.02, "wrap": "mirror"},
                "k_specular": 0.4, "exponent": 8.0}
    local, direct = _pair(mi, quad_scene(tmp_path, material, lights=[light]), spp=2)
    _check(local, direct, light["type"])
    assert local.specular.max() > 0.1 * local.diffuse.max()  # the specular texture is seen


def test_the_nearest_texel_agrees_but_where_a_sample_lies_on_a_texel_edge(mi, tmp_path):
    """Nearest filtering: a sample whose coordinates round across a texel edge on one side only takes the
    neighbour's texel; such samples are the texel edges' share of the film (rare), the rest agree to float
    precision."""
    _jit(mi)
    write_png(tmp_path, "checker.png", checker())
    local, direct = _pair(mi, quad_scene(tmp_path, {"color_diffuse": {"texture": "checker.png", "filter": "nearest"}}),
                          spp=1)
    err = np.abs(local.total.astype(np.float64) - direct).max(axis=-1)
    bad = err > 64 * EPS * direct.max()
    assert bad.mean() <= 0.01, f"{bad.sum()} of {bad.size} pixels differ beyond float precision"


def test_untextured_materials_render_as_before_beside_a_textured_one(mi, tmp_path):
    """A textured material in the scene leaves an untextured object's pixels bit for bit as without it."""
    write_png(tmp_path, "checker.png", checker())
    cube = {"name": "cube", "shape": "cube", "material": "plain",
            "transform": {"scale": 0.3, "translate": [0.8, 0.5, 0.4]}}
    textured = quad_scene(tmp_path, {"color_diffuse": {"texture": "checker.png"}}, extra_objects=[cube],
                          materials={"plain": {"color_diffuse": [0.2, 0.6, 0.3]}})
    plain = quad_scene(tmp_path, {"color_diffuse": [0.5, 0.5, 0.5]}, extra_objects=[cube],
                       materials={"plain": {"color_diffuse": [0.2, 0.6, 0.3]}})
    for shading in ("phong", "gouraud", "flat"):
        a = LocalRenderer(textured, mi=mi, spp=4).render(shading=shading)
        b = LocalRenderer(plain, mi=mi, spp=4).render(shading=shading)
        cube_pixels = (a.object_id == 2) & (b.object_id == 2)
        assert cube_pixels.sum() > 10
        assert np.array_equal(a.total[cube_pixels], b.total[cube_pixels]), shading


@pytest.mark.parametrize("shading", ["gouraud", "flat"])
def test_gouraud_and_flat_shading_modulate_the_texture_per_fragment(mi, tmp_path, shading):
    """Textured Gouraud and flat frames are the untextured frame (white ρ_d) times the texture at each fragment.

    With k_diffuse = 1 and one sample per pixel, every pixel of the textured frame is its white frame's pixel
    times the texel value the fragment looks up (GL_MODULATE): the texture at the fragment, not per vertex.
    """
    write_png(tmp_path, "checker.png", checker(4))
    white = quad_scene(tmp_path, {"color_diffuse": [1.0, 1.0, 1.0]})
    tex = quad_scene(tmp_path, {"color_diffuse": {"texture": "checker.png", "filter": "nearest"}})
    w = LocalRenderer(white, mi=mi, spp=1).render(shading=shading)
    t = LocalRenderer(tex, mi=mi, spp=1).render(shading=shading)
    ratio = np.where(w.diffuse > 1e-6, t.diffuse / np.where(w.diffuse > 1e-6, w.diffuse, 1.0), np.nan)
    linear = np.unique(np.round(tex.materials["m"].diffuse_texture.image.reshape(-1, 3), 6), axis=0)
    seen = ratio[(w.diffuse > 1e-3).all(axis=-1)]
    # every pixel's ratio is one of the texture's texel colours (to float32 rounding)
    dist = np.abs(seen[:, None, :] - linear[None, :, :]).max(axis=-1).min(axis=1)
    assert dist.max() <= 1e-5, f"a pixel's texture factor {seen[int(dist.argmax())]} is no texel of the image"
    assert len({tuple(np.round(x, 4)) for x in seen}) >= 2  # both squares of the checkerboard are seen
