"""Robustness: bad options, output shapes and types, empty views, degenerate lighting."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from compare.local import SHADINGS, UNITS, LocalImage, LocalRenderError, LocalRenderer, render_local, render_local_set
from compare.local.render import mitsuba_variant

from .helpers import load, quad_scene, sphere_scene


def small_scene(**kw):
    lights = [{"type": "point", "position": [2.0, 2.0, 3.0], "intensity": 10.0}, {"type": "ambient", "radiance": 0.1}]
    return load(sphere_scene(lights, resolution=(12, 10), segments=16, rings=8, **kw))


@pytest.mark.parametrize("kwargs,valid", [({"shading": "smooth"}, "flat, gouraud, phong"),
                                          ({"units": "watts"}, "physical, classic")])
def test_render_rejects_unknown_options_naming_the_valid_ones(mi, kwargs, valid):
    with pytest.raises(LocalRenderError, match=valid):
        render_local(small_scene(), mi=mi, **kwargs)


@pytest.mark.parametrize("spp", [0, 2, 3, -4, 2.0, True])
def test_render_rejects_sample_counts_that_are_not_squares(mi, spp):
    with pytest.raises(LocalRenderError, match="spp"):
        LocalRenderer(small_scene(), mi=mi, spp=spp)


def test_unknown_variant_family_is_refused_naming_the_valid_ones():
    class Fake:
        @staticmethod
        def variant():
            return "metal_ad_rgb"

    with pytest.raises(LocalRenderError, match=r"llvm_\*, cuda_\*, scalar_\*.*'metal_ad_rgb'"):
        mitsuba_variant(Fake)


def test_output_is_frozen_float32_linear_images(mi):
    img = render_local(small_scene(), mi=mi)
    h, w = 10, 12
    for name in ("total", "ambient", "diffuse", "specular", "emission", "normal", "rho_a"):
        a = getattr(img, name)
        assert a.shape == (h, w, 3) and a.dtype == np.float32 and not a.flags.writeable, name
        assert np.all(np.isfinite(a))
    for name in ("depth", "alpha"):
        assert getattr(img, name).shape == (h, w) and getattr(img, name).dtype == np.float32
    assert img.object_id.shape == (h, w) and img.object_id.dtype == np.int32
    # every term ≥ 0: the renderer's sum of the 4 terms and its mean over the 4 samples, the layers' own means,
    # and this float32 sum each round by ≤ 1 half-ulp per operation of the total: 3 + 4 + 4 + 3 ≤ 16 of them, 8ε
    np.testing.assert_allclose(img.total, img.ambient + img.diffuse + img.specular + img.emission,
                               rtol=8 * float(np.finfo(np.float32).eps))
    with pytest.raises(dataclasses.FrozenInstanceError):
        img.total = None
    assert set(img.layers()) >= {"total", "object_id", "depth", "normal", "rho_a"}
    assert (img.shading, img.units, img.shadows, img.spp) == ("phong", "physical", False, 4)
    assert set(np.unique(img.object_id)) == {0, 1}


def test_nothing_in_view_renders_the_sky_only(mi):
    d = quad_scene([{"type": "ambient", "radiance": 0.25}])
    d["camera"]["target"] = [0.0, 0.0, 10.0]  # looking away from the quad
    img = render_local(load(d), mi=mi)
    assert np.all(img.object_id == 0) and np.all(img.depth == 0.0) and np.all(img.alpha == 0.0)
    np.testing.assert_allclose(img.total, 0.25)
    np.testing.assert_array_equal(img.total, img.emission)


def test_light_on_the_surface_stays_finite(mi):
    """A point light exactly on the quad (r = 0 at one point) and lights at grazing angles: no NaN, no inf."""
    lights = [{"type": "point", "position": [0.0, 0.0, 0.0], "intensity": 5.0},
              {"type": "directional", "direction": [1.0, 0.0, 0.0], "irradiance": 1.0},
              {"type": "spot", "position": [0.0, 0.0, 1e-7], "target": [1.0, 0.0, 0.0], "intensity": 3.0}]
    mat = {"model": "blinn-phong", "k_diffuse": 0.5, "k_specular": 0.4, "exponent": 0.5}
    for shading in SHADINGS:
        for units in UNITS:
            img = render_local(load(quad_scene(lights, material=mat)), shading=shading, units=units, mi=mi)
            assert np.all(np.isfinite(img.total)) and np.all(img.total >= 0.0), (shading, units)


def test_render_local_set_shares_visibility_and_matches_single_frames(mi):
    scene = small_scene()
    frames = render_local_set(scene, mi=mi)
    assert list(frames) == [(s, sh) for s in SHADINGS for sh in (False, True)]
    first = frames[("flat", False)]
    for (shading, shadows), img in frames.items():
        assert isinstance(img, LocalImage) and (img.shading, img.shadows) == (shading, shadows)
        assert img.depth is first.depth and img.object_id is first.object_id  # one visibility pass
        single = render_local(scene, shading=shading, shadows=shadows, mi=mi)
        np.testing.assert_array_equal(img.total, single.total)
    with pytest.raises(LocalRenderError):
        render_local_set(scene, shadings=(), mi=mi)


def test_shade_fragments_checks_its_input(mi):
    r = LocalRenderer(small_scene(), mi=mi)
    with pytest.raises(LocalRenderError, match="barycentric"):
        r.shade_fragments([0, 1], [[1.0, 0.0, 0.0]])
    with pytest.raises(LocalRenderError, match="face indices"):
        r.shade_fragments([r.vertices.face_count], [[1.0, 0.0, 0.0]])


def test_same_scene_renders_bit_identically(mi):
    a = render_local(small_scene(), mi=mi, shading="gouraud", shadows=True)
    b = render_local(small_scene(), mi=mi, shading="gouraud", shadows=True)
    np.testing.assert_array_equal(a.total, b.total)
