"""The probe rung in a real batch: its layer and components reach the EXR and the metrics, and the split of
reflection/refraction holds in the stored layers."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "batch"))
from batch_helpers import tiny_scene, write_scene  # noqa: E402

from compare.batch import run_batch  # noqa: E402
from compare.exr import read_exr  # noqa: E402
from tests.rounding import gamma  # noqa: E402


@pytest.mark.slow  # a whole batch point: the reference, the local frames, every rung, the measures (15 s)
def test_a_batch_with_a_mirror_ball_stores_le_and_the_split_of_reflection(tmp_path, jit):
    d = tiny_scene("probe", spp=2, passes=3, bounces=2, local_spp=1)
    d["camera"]["resolution"] = [24, 16]
    d["materials"]["mirror"] = {"model": "mirror", "reflectance": 0.9}
    d["objects"][0]["material"] = "mirror"
    d["lights"].append({"type": "ambient", "radiance": 0.2})
    path = write_scene(tmp_path / "scenes" / "probe.toml", d)
    s = run_batch([path], out=tmp_path / "out")
    assert s.ok and s.rendered == 1, [o.reason for o in s.of("failed")]
    layers, _ = read_exr(tmp_path / "out" / "probe" / "probe.exr")
    for name in ("local_probe", "local_probe_flat", "local_probe_gouraud", "whitted", "whitted_flat",
                 "gap_probe_reflection", "gap_probe_error", "stderr_gap_probe_error",
                 "significance_gap_probe_error", "significance_gap_probe_reflection"):
        assert name in layers and np.isfinite(layers[name]).all(), name
    le, lv, w = (layers[k].astype(np.float64) for k in ("local_probe", "local_shadowed", "whitted"))
    eps = float(np.finfo(np.float32).eps)
    # each gap layer is its float64 difference of float32 layers rounded once: half an ulp of it
    np.testing.assert_allclose(layers["gap_probe_error"], w - le, rtol=eps, atol=0)
    # the split: two float32 layers, each within half an ulp, against the third: a few ε of the largest image
    scale = max(float(np.abs(w).max()), float(np.abs(le).max()))
    np.testing.assert_allclose(layers["gap_probe_reflection"] + layers["gap_probe_error"], layers["gap_reflection"],
                               rtol=0, atol=4 * eps * scale)
    assert (le != lv).any() and (le >= 0).all()  # the ball shows its probe
    # the flat and Gouraud Le layers: their shadowed local layers bit for bit where no sample sees the ball
    # (pixels 2 away from any pixel whose centre sees it: a sample is within a pixel of its pixel's centre)
    plain = ~ndimage.binary_dilation(layers["object_id"] == 1, iterations=2)
    assert plain.mean() > 0.3
    for shading in ("flat", "gouraud"):
        le_s, lv_s = layers[f"local_probe_{shading}"], layers[f"local_{shading}_shadowed"]
        np.testing.assert_array_equal(le_s[plain], lv_s[plain])
        assert (le_s[~plain] != lv_s[~plain]).any()
    # flat W there: the flat shadowed layer, but for the order of a pixel's float32 sums (W's own tolerance)
    w_flat, lv_flat = layers["whitted_flat"], layers["local_flat_shadowed"]
    np.testing.assert_allclose(w_flat[plain], lv_flat[plain], rtol=0, atol=8 * eps * float(np.abs(lv_flat).max()))
    assert (w_flat[~plain] != lv_flat[~plain]).any()
    doc = json.loads((tmp_path / "out" / "metrics.json").read_text())
    m = doc["scenes"][0]["metrics"]
    for k in ("gap.probe_reflection", "gap.probe_error", "gap.reflection"):
        assert m[k]["ci_low"] <= m[k]["value"] <= m[k]["ci_high"], k
    split = m["gap.probe_reflection"]["value"] + m["gap.probe_error"]["value"]
    # float64 ratios over Σ Y(G) of sums over the pixels' channels of images no larger than W, Le, Lv (and We ≤ W):
    # each sum γ_N of its magnitude, each combination and ratio a few roundings more
    lum = np.array([0.2126, 0.7152, 0.0722])
    magnitude = sum(float((np.abs(x) @ lum).sum()) for x in (w, le, lv, w)) / float((layers["global"] @ lum).sum())
    assert abs(split - m["gap.reflection"]["value"]) <= 2 * gamma(w.size + 8) * magnitude
