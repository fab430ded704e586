"""The real renderers through the pipeline and the batch: every layer, consistent gaps, deterministic reruns."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import (assert_documented_layers, assert_same_results, assert_stored_as_float, results,  # noqa: E402
                           tiny_scene, write_scene)

from compare.batch import run_batch  # noqa: E402
from compare.exr import read_exr  # noqa: E402


def _scene(tmp_path):
    d = tiny_scene("real", spp=2, passes=3, bounces=2, local_spp=1)
    d["camera"]["resolution"] = [24, 16]
    d["materials"]["red"].update({"k_specular": 0.3, "color_specular": [1.0, 1.0, 1.0], "exponent": 20.0})
    d["lights"].append({"type": "ambient", "radiance": 0.05})
    return write_scene(tmp_path / "scenes" / "real.toml", d)


def test_real_batch_writes_consistent_layers_and_reruns_identically(tmp_path, mi):
    path = _scene(tmp_path)
    out = tmp_path / "out"
    s = run_batch([path], out=out)
    assert s.ok and s.rendered == 1, [o.reason for o in s.of("failed")]
    layers, attrs = read_exr(out / "real" / "real.exr")
    # every documented layer (stderr_*, map_*, significance_* included), of its kind, shape and dtype, stored
    # as 32-bit FLOAT (no half-float rounding of the radiance)
    assert_documented_layers(layers, 16, 24, bounces=2, objects=2, paired=True, sky=True)
    assert_stored_as_float(out / "real" / "real.exr", layers)
    L, Lv, D, G = (layers[k].astype(np.float64) for k in ("local", "local_shadowed", "direct", "global"))
    for name in ("local", "local_flat", "local_gouraud", "local_shadowed", "direct", "global", "bounce1", "bounce2"):
        assert layers[name].shape == (16, 24, 3) and np.isfinite(layers[name]).all() and (layers[name] >= 0).all(), name
    # shadow rays only remove light; the two kernels round the lit samples differently by at most the dot
    # products' K_DOT·ε (10 ε) times (1 + n) through the specular lobe (n = 20), of the largest value
    eps = float(np.finfo(np.float32).eps)
    assert np.all(Lv <= L + 10.0 * (1 + 20.0) * eps * L.max())
    # the gap images are the differences they are named after (docs/design.md §4): float64 differences of the float32
    # layers, rounded once to float32 (half an ulp of the difference)
    np.testing.assert_allclose(layers["gap_total"], G - L, rtol=eps, atol=0)
    np.testing.assert_allclose(layers["gap_shadowing"], Lv - L, rtol=eps, atol=0)
    # with a sky, light shape is (D − Ds) − (Lx − Ls): with the ambient term Lx − Lv and sky occlusion Ds − Ls
    # it adds up to D − Lv
    Ds, Ls = layers["direct_sky"].astype(np.float64), layers["local_sky"].astype(np.float64)
    ambient = layers["gap_ambient"].astype(np.float64)
    np.testing.assert_allclose(layers["gap_sky_occlusion"], Ds - Ls, rtol=eps, atol=0)
    # D − Lv = ambient term + sky occlusion + light shape; 4 float32 layers summed: a few ε of the largest
    np.testing.assert_allclose(layers["gap_light_shape"] + ambient + layers["gap_sky_occlusion"], D - Lv, rtol=0,
                               atol=4 * eps * max(float(D.max()), float(Lv.max())))
    np.testing.assert_allclose(layers["gap_indirect"], G - D, rtol=eps, atol=0)
    np.testing.assert_array_equal(layers["bounce1"], layers["direct"])  # G_1 is the direct image: the same passes
    assert set(np.unique(layers["object_id"])) <= {0, 1, 2}
    assert attrs["lightgap.variant"] == mi.variant()
    doc = json.loads((out / "metrics.json").read_text())
    m = doc["scenes"][0]["metrics"]
    parts = ("gap.shadowing", "gap.ambient", "gap.sky_occlusion", "gap.light_shape", "gap.reflection", "gap.indirect")
    for k in ("gap.total", *parts, "ambient_fit"):
        assert {"value", "ci_low", "ci_high"} <= set(m[k]) and m[k]["ci_low"] <= m[k]["value"] <= m[k]["ci_high"], k
    assert isinstance(m["gap.bounces"], list)
    total = sum(m[k]["value"] for k in parts)
    # float64 ratios of sums over 384 pixels: rounding ~ γ₁₁₅₂·(Σ|Y| / Σ Y(G)) ≈ 4e-13, far below 1e-9
    assert abs(total - m["gap.total"]["value"]) < 1e-9
    assert [o["name"] for o in doc["scenes"][0]["objects"]] == ["ball", "floor"]

    # the same batch in another folder gives bit-identical results (same seeds, box filter)
    again = tmp_path / "again"
    assert run_batch([path], out=again).rendered == 1
    assert_same_results(results(out), results(again))
