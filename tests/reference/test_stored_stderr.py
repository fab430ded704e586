"""Standard errors as stored (compare.reference.statistics.stored_stderr): rounded up to what their spread warrants."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from compare.reference.statistics import STDERR_RESOLUTION, mean_and_stderr, stderr_bits, stored_stderr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "batch"))


def _spread(passes: int) -> float:
    """The relative spread of a standard error of ``passes`` normal pass means, 1/√(2(P − 1))."""
    return 1.0 / math.sqrt(2.0 * (passes - 1))


@pytest.mark.parametrize("passes", [2, 3, 4, 8, 16, 64, 1000])
def test_bits_are_the_fewest_that_resolve_the_spread(passes):
    m = stderr_bits(passes)
    assert 2.0 ** -m <= STDERR_RESOLUTION * _spread(passes) < 2.0 ** -(m - 1)


def test_the_bits_grow_with_the_passes_and_stop_at_float32():
    assert [stderr_bits(p) for p in (4, 64)] == [8, 11]  # the two figures docs/design.md §5 quotes
    assert stderr_bits(10 ** 12) == 23


@pytest.mark.parametrize("passes", [2, 4, 64])
def test_rounding_is_upward_and_below_the_resolution(passes):
    rng = np.random.default_rng(passes)
    # normal float32 values over the whole exponent range a radiance's standard error may take
    se = (10.0 ** rng.uniform(-37, 37, 20000)).astype(np.float32)
    stored = stored_stderr(se, passes)
    assert stored.dtype == np.float32 and stored.shape == se.shape
    rel = (stored.astype(np.float64) - se) / se
    assert rel.min() >= 0.0  # never narrower than computed
    assert rel.max() < 2.0 ** -stderr_bits(passes) <= STDERR_RESOLUTION * _spread(passes)
    # the dropped bits are zero: a second rounding changes nothing
    low = np.uint32((1 << (23 - stderr_bits(passes))) - 1)
    assert not np.any(stored.view(np.uint32) & low)
    np.testing.assert_array_equal(stored_stderr(stored, passes), stored)


def test_special_values_are_kept():
    tiny = np.float32(np.finfo(np.float32).smallest_normal) / np.float32(3)  # subnormal
    big = np.finfo(np.float32).max
    se = np.array([0.0, tiny, np.inf, np.nan, big], dtype=np.float32)
    np.testing.assert_array_equal(stored_stderr(se, 4).view(np.uint32), se.view(np.uint32))


def test_a_stored_standard_error_keeps_its_calibration():
    """Over many pixels of 4 normal passes, intervals from the stored standard errors cover as computed ones do."""
    rng = np.random.default_rng(7)
    passes = rng.normal(1.0, 0.1, size=(4, 200000)).astype(np.float32)
    mean, se = mean_and_stderr(passes)
    stored = stored_stderr(se, 4)
    from scipy import stats

    t = float(stats.t.ppf(0.975, 3))  # two-sided 95 %, 3 degrees of freedom
    covered = np.mean(np.abs(mean - 1.0) <= t * se)
    covered_stored = np.mean(np.abs(mean - 1.0) <= t * stored)
    # intervals at most 2⁻⁸ wider take in the pixels with t ≤ |m − 1|/se < t·(1 + 2⁻⁸): a fraction of at most
    # 2·f₃(t)·t·2⁻⁸ (f₃ the t density), 5 × 10⁻⁴; twice that leaves room for the binomial noise (σ ≈ 5 × 10⁻⁵)
    bound = 2.0 * 2.0 * float(stats.t.pdf(t, 3)) * t * 2.0 ** -stderr_bits(4)
    assert covered <= covered_stored <= covered + bound


def test_the_batch_stores_rounded_standard_errors_and_significance_follows_them(tmp_path, mi):
    from batch_helpers import tiny_scene, write_scene

    from compare.batch import run_batch
    from compare.comparison.measure import significance_layers
    from compare.exr import read_exr

    d = tiny_scene("se", spp=2, passes=3, bounces=1, local_spp=1)
    d["camera"]["resolution"] = [16, 12]
    path = write_scene(tmp_path / "scenes" / "se.toml", d)
    s = run_batch([path], out=tmp_path / "out")
    assert s.ok, [o.reason for o in s.of("failed")]
    layers, attrs = read_exr(tmp_path / "out" / "se" / "se.exr")
    names = [n for n in layers if n.startswith("stderr_")]
    assert "stderr_global" in names and "stderr_gap_total" in names
    # the header says how many mantissa bits the standard errors keep, and their normal values keep no more
    bits = json.loads(attrs["lightgap.render"])["stderr_mantissa_bits"]
    assert bits == stderr_bits(3)
    low = np.uint32((1 << (23 - bits)) - 1)
    for name in names:
        np.testing.assert_array_equal(stored_stderr(layers[name], 3), layers[name], err_msg=name)
        normal = layers[name] >= np.finfo(np.float32).smallest_normal
        assert not np.any(layers[name][normal].view(np.uint32) & low), name
    # the significance maps in the file are those of its own layers: a reader of the EXR recomputes them exactly
    again, _ = significance_layers(layers, 3)
    assert again
    for name, image in again.items():
        np.testing.assert_array_equal(image, layers[name], err_msg=name)
