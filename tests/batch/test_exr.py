"""compare.exr: exact round trips, metadata, atomic replacement, and files that mi.Bitmap opens."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import FAKE, assert_documented_layers, assert_stored_as_float, exr_channel_types, scene_dir  # noqa: E402

from compare import atomic  # noqa: E402
from compare.atomic import atomic_file, remove_stale_temporaries  # noqa: E402
from compare.exr import ExrError, read_exr, read_exr_attributes, write_exr  # noqa: E402


def _layers(h=7, w=9, seed=0):
    rng = np.random.default_rng(seed)
    rad = rng.uniform(0, 10, size=(h, w, 3)).astype(np.float32)
    rad[0, 0] = [np.inf, np.nan, -0.0]
    rad[0, 1] = [np.finfo(np.float32).tiny / 8, np.finfo(np.float32).max, -1e-30]  # denormal, max, negative
    return {
        "local": rad,
        "global": rng.standard_normal((h, w, 3)).astype(np.float32),
        "gap_total": rng.standard_normal((h, w, 3)).astype(np.float32),
        "depth": rng.uniform(0, 100, size=(h, w)).astype(np.float32),
        "object_id": rng.integers(0, 2**31, size=(h, w)).astype(np.uint32),
        "normal": rng.standard_normal((h, w, 3)).astype(np.float32),
        "stderr_half": rng.uniform(0, 1, size=(h, w, 3)).astype(np.float16),
    }


ATTRS = {"lightgap.scene_hash": "ab" * 32, "lightgap.spp": "16", "lightgap.seconds": repr(0.1 + 0.2),
         "lightgap.text": "ünïcødé <b>&</b>\ttab", "lightgap.long": "x" * 20000}


def test_round_trip_is_exact_and_keeps_metadata(tmp_path):
    layers = _layers()
    path = tmp_path / "a.exr"
    write_exr(path, layers, ATTRS)
    back, attrs = read_exr(path)
    assert sorted(back) == sorted(layers)
    for name, a in layers.items():
        assert back[name].dtype == a.dtype and back[name].shape == a.shape, name
        assert np.array_equal(back[name].view(np.uint8), a.view(np.uint8)), name  # bit-exact, NaN and -0 included
    assert attrs == ATTRS
    assert float(attrs["lightgap.seconds"]) == 0.1 + 0.2
    assert read_exr_attributes(path) == ATTRS
    only, _ = read_exr(path, layers=("depth",))
    assert list(only) == ["depth"]


def test_channel_names_follow_the_layer_kind(tmp_path):
    import OpenEXR

    path = tmp_path / "a.exr"
    write_exr(path, {"": np.zeros((2, 2, 3), np.float32), **_layers(2, 2)}, {})
    names = set(OpenEXR.File(str(path), separate_channels=True).channels())
    assert {"R", "G", "B", "local.R", "local.G", "local.B", "depth.Z", "object_id.Y",
            "normal.X", "normal.Y", "normal.Z"} <= names


def test_file_opens_in_mitsuba_bitmap_with_the_same_values(tmp_path, mi):
    layers = {k: v for k, v in _layers(5, 6, seed=3).items() if k != "local"}
    layers["object_id"] = layers["object_id"] % 1000  # exact in float32, as Mitsuba converts it
    path = tmp_path / "a.exr"
    write_exr(path, layers, ATTRS)
    bmp = mi.Bitmap(str(path))
    parts = dict(bmp.split())
    assert {"global", "gap_total", "depth", "object_id", "normal"} <= set(parts)
    for name in ("global", "gap_total", "normal"):
        assert np.array_equal(np.asarray(parts[name]), layers[name]), name
    assert np.array_equal(np.asarray(parts["depth"]).reshape(5, 6), layers["depth"])
    assert np.array_equal(np.asarray(parts["object_id"]).reshape(5, 6), layers["object_id"].astype(np.float32))
    meta = bmp.metadata()
    assert meta["lightgap.scene_hash"] == ATTRS["lightgap.scene_hash"]


def test_batch_exr_has_every_layer_and_header_attribute(tmp_path, mi):
    from compare.batch import run_batch

    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    assert run_batch([scenes], out=out, backend=FAKE, report=False).ok
    layers, attrs = read_exr(out / "a" / "a.exr")
    assert_documented_layers(layers, 24, 32, bounces=2, objects=2)  # stderr_*, map_*, significance_* included
    assert_stored_as_float(out / "a" / "a.exr", layers)
    for key in ("lightgap.scene_hash", "lightgap.settings", "lightgap.variant", "lightgap.versions",
                "lightgap.seeds", "lightgap.spp", "lightgap.timings", "lightgap.cache_key"):
        assert key in attrs, key
    import json

    assert json.loads(attrs["lightgap.settings"])["quality"] == "preview"
    assert json.loads(attrs["lightgap.seeds"]) == [0, 1, 2]
    assert len(dict(mi.Bitmap(str(out / "a" / "a.exr")).split())) == len(layers)


#: 1 + 2⁻²⁰: exact in float32 (24-bit significand), not in half (11 bits: it rounds to 1).
NOT_HALF = 1.0 + 2.0 ** -20


def test_float32_and_float64_layers_are_stored_as_float_and_come_back_exact(tmp_path):
    """float32 and float64 layers are stored as 32-bit FLOAT channels: values half floats cannot hold
    (1 + 2⁻²⁰, 1e5 beyond half's 65504, 1e-30 below its smallest subnormal) come back as they were
    (float64 rounded once, to float32); float16 stays HALF, integers UINT."""
    values = np.array([[NOT_HALF, 1e5, 1e-30], [-NOT_HALF, 3.0, 0.1]])
    layers = {"f32": np.repeat(values.astype(np.float32)[..., None], 3, axis=2), "f64": values,
              "f16": np.array([[0.5, 1.0, 2.0], [3.0, 4.0, 0.25]], np.float16), "ids": np.arange(6, dtype=np.uint32).reshape(2, 3)}
    path = tmp_path / "a.exr"
    write_exr(path, layers, {})
    back, _ = read_exr(path)
    for name in ("f32", "f64"):
        assert back[name].dtype == np.float32, (name, back[name].dtype)
        assert np.array_equal(back[name], layers[name].astype(np.float32)), (name, back[name], layers[name])
    assert back["f64"][0, 0] == NOT_HALF and back["f32"][0, 0, 1] == NOT_HALF
    assert np.float16(NOT_HALF) == 1.0  # the value does tell half from float
    types = exr_channel_types(path)
    assert {types[c] for c in ("f32.R", "f32.G", "f32.B", "f64.Y")} == {"FLOAT"}, types
    assert types["f16.Y"] == "HALF" and types["ids.Y"] == "UINT", types


def test_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    path = tmp_path / "a.exr"
    write_exr(path, {"x": np.ones((2, 2), np.float32)}, {"lightgap.v": "1"})
    before = path.read_bytes()

    class Boom(Exception):
        pass

    with pytest.raises(Boom):
        with atomic_file(path) as f:
            f.write(b"partial")
            raise Boom
    with pytest.raises(KeyboardInterrupt):
        with atomic_file(path) as f:
            f.write(b"partial")
            raise KeyboardInterrupt
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["a.exr"]


def test_stale_temporaries_are_removed_only_in_the_folders_named_and_only_ours(tmp_path):
    (tmp_path / "s").mkdir()
    (tmp_path / "other").mkdir()
    stale = tmp_path / "s" / f".a.exr.xyz12345{atomic.TMP_SUFFIX}"  # what atomic_file names its temporary
    stale.write_bytes(b"half")
    keep = tmp_path / "s" / "a.exr"
    keep.write_bytes(b"x")
    elsewhere = tmp_path / "other" / f".b.exr.abc12345{atomic.TMP_SUFFIX}"  # a folder the caller did not name
    elsewhere.write_bytes(b"x")
    foreign = tmp_path / "s" / f".notes{atomic.TMP_SUFFIX}"  # not atomic_file's pattern
    foreign.write_bytes(b"x")
    not_ours = tmp_path / "s" / f".notes.txt.abc12345{atomic.TMP_SUFFIX}"  # a target the caller does not write
    not_ours.write_bytes(b"x")
    assert remove_stale_temporaries([tmp_path / "s"], targets=(".exr",)) == [stale]
    assert keep.exists() and not stale.exists()
    assert elsewhere.exists() and foreign.exists() and not_ours.exists()


@pytest.mark.parametrize("layers, message", [
    ({}, "no layers"),
    ({"a": np.zeros((2, 2), np.float32), "b": np.zeros((3, 2), np.float32)}, "differs"),
    ({"a": np.zeros((2,), np.float32)}, "expected shape"),
    ({"a": np.zeros((2, 2), np.complex64)}, "cannot be stored"),
    ({"a": np.full((2, 2), -1, np.int32)}, "must lie in"),
    ({"a\nb": np.zeros((2, 2))}, "not a valid string"),
])
def test_bad_layers_are_refused_naming_the_problem(tmp_path, layers, message):
    with pytest.raises(ExrError, match=message):
        write_exr(tmp_path / "a.exr", layers, {})
    assert not (tmp_path / "a.exr").exists()


@pytest.mark.parametrize("attrs, message", [({"compression": "x"}, "standard EXR attribute"),
                                            ({"lightgap.n": 3}, "expected a string")])
def test_bad_attributes_are_refused(tmp_path, attrs, message):
    with pytest.raises(ExrError, match=message):
        write_exr(tmp_path / "a.exr", {"a": np.zeros((1, 1), np.float32)}, attrs)


def test_missing_file_and_layer_are_reported(tmp_path):
    with pytest.raises(ExrError, match="no such EXR file"):
        read_exr(tmp_path / "none.exr")
    write_exr(tmp_path / "a.exr", {"a": np.zeros((1, 1), np.float32)}, {})
    with pytest.raises(ExrError, match="no layer 'b'"):
        read_exr(tmp_path / "a.exr", layers=("b",))
