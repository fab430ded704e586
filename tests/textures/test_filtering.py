"""The texel lookup (compare.filtering) against Mitsuba's own bitmap texture, and its NumPy and atlas forms.

Mitsuba's ``bitmap`` texture is an independent implementation of the same OpenGL convention (texel centres at
(i + ½)/W, bilinear weights, repeat / mirror / clamp): the two must agree to the float32 rounding of the
coordinates, which Mitsuba wraps in floating point before scaling (|Δ| ≤ 4·W·max|u|·ε·(largest texel step)),
and exactly for the nearest texel. The NumPy form (the local renderer in a scalar variant) and the atlas form
(the local renderer's several textures in one table) must give the very same values as the Dr.Jit form.
"""

from __future__ import annotations

import numpy as np
import pytest

from compare import filtering

from .helpers import EPS

W, H = 7, 5


def _mitsuba(mi, texels, wrap, filt, u, v):
    import drjit as dr

    tex = mi.load_dict({"type": "bitmap", "data": mi.TensorXf(texels), "raw": True, "filter_type": filt,
                        "wrap_mode": wrap})
    si = dr.zeros(mi.SurfaceInteraction3f, u.size)
    si.uv = mi.Point2f(u, v)
    return np.stack([np.asarray(c) for c in tex.eval(si)])


@pytest.mark.parametrize("wrap", ["repeat", "mirror", "clamp"])
@pytest.mark.parametrize("filt", ["bilinear", "nearest"])
def test_the_lookup_is_mitsubas_bitmap_filter(mi, wrap, filt):
    if not mi.variant().startswith(("llvm", "cuda")):
        pytest.skip("compared through Dr.Jit arrays")
    rng = np.random.default_rng(3)
    texels = rng.random((H, W, 3)).astype(np.float32)
    u = rng.uniform(-3, 3, 4000).astype(np.float32)
    v = rng.uniform(-3, 3, 4000).astype(np.float32)
    ops = filtering.DrJitOps(mi)
    code = filtering.WRAP_CODES[wrap]
    ours = filtering.lookup(ops, ops.table(texels), mi.Float(u), mi.Float(v), width=W, height=H, wrap_u=code,
                            wrap_v=code, nearest=filt == "nearest")
    ours = np.stack([np.asarray(c) for c in ours])
    theirs = _mitsuba(mi, texels, wrap, filt, u, v)
    bound = 0.0 if filt == "nearest" else 4 * W * 3 * EPS
    assert np.abs(ours - theirs).max() <= bound
    # the NumPy form: bit for bit
    numpy_form = filtering.lookup(filtering.NumPyOps(), filtering.NumPyOps.table(texels), u, v, width=W, height=H,
                                  wrap_u=code, wrap_v=code, nearest=filt == "nearest")
    assert np.array_equal(numpy_form, ours)


def test_an_atlas_lookup_per_lane_equals_each_textures_own(mi):
    if not mi.variant().startswith(("llvm", "cuda")):
        pytest.skip("compared through Dr.Jit arrays")
    rng = np.random.default_rng(4)
    textures = [(rng.random((3, 4, 3)).astype(np.float32), "repeat", "clamp", "bilinear"),
                (rng.random((5, 2, 3)).astype(np.float32), "mirror", "repeat", "nearest"),
                (rng.random((1, 1, 3)).astype(np.float32), "clamp", "clamp", "bilinear")]
    atlas = filtering.pack(textures)
    n = 3000
    which = rng.integers(0, 3, n)
    u, v = rng.uniform(-2, 2, n).astype(np.float32), rng.uniform(-2, 2, n).astype(np.float32)
    ops = filtering.DrJitOps(mi)

    def per_lane(key):
        return mi.Int32(atlas[key][which].astype(np.int32))

    got = filtering.lookup(ops, ops.table(atlas["table"]), mi.Float(u), mi.Float(v), width=per_lane("width"),
                           height=per_lane("height"), base=per_lane("base"), wrap_u=per_lane("wrap_u"),
                           wrap_v=per_lane("wrap_v"), nearest=mi.Bool(atlas["nearest"][which]))
    got = np.stack([np.asarray(c) for c in got])
    for k, (texels, wu, wv, filt) in enumerate(textures):
        h, w = texels.shape[:2]
        own = filtering.lookup(ops, ops.table(texels), mi.Float(u), mi.Float(v), width=w, height=h,
                               wrap_u=filtering.WRAP_CODES[wu], wrap_v=filtering.WRAP_CODES[wv],
                               nearest=filt == "nearest")
        own = np.stack([np.asarray(c) for c in own])
        assert np.array_equal(got[:, which == k], own[:, which == k])


def test_bilinear_filtering_reproduces_a_texel_at_its_centre_and_blends_halfway():
    texels = np.arange(2 * 2 * 3, dtype=np.float32).reshape(2, 2, 3)
    ops = filtering.NumPyOps()
    u = np.array([0.25, 0.75, 0.5], np.float32)
    v = np.array([0.25, 0.75, 0.25], np.float32)
    got = filtering.lookup(ops, ops.table(texels), u, v, width=2, height=2, wrap_u=2, wrap_v=2)
    assert np.array_equal(got[:, 0], texels[0, 0]) and np.array_equal(got[:, 1], texels[1, 1])
    assert np.array_equal(got[:, 2], (texels[0, 0] + texels[0, 1]) / 2)  # halfway between two texel centres


def test_texture_coordinates_far_outside_the_image_wrap_without_overflow():
    texels = np.random.default_rng(0).random((4, 4, 3)).astype(np.float32)
    ops = filtering.NumPyOps()
    u = np.array([1e30, -1e30, 1e6 + 0.125, 0.125], np.float32)
    got = filtering.lookup(ops, ops.table(texels), u, np.full(4, 0.125, np.float32), width=4, height=4)
    assert np.isfinite(got).all() and np.array_equal(got[:, 2], got[:, 3])  # repeat: a whole number of periods
