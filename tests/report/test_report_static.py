"""The report's files without a browser: escaping, self-containment, PNGs, charts, page reuse."""

from __future__ import annotations

import json
import re
import struct
import zlib

import numpy as np
import pytest

from compare.report import encode_png, gap_chart, line_plot, script_json

XSS = "<script>alert(1)</script>"


def _decode_png(data: bytes) -> np.ndarray:
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, chunks = 8, {}
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        tag, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])
        assert crc == zlib.crc32(tag + body) & 0xFFFFFFFF
        chunks.setdefault(tag, b"")
        chunks[tag] += body
        pos += 12 + n
    w, h, depth, colour = struct.unpack(">IIBB", chunks[b"IHDR"][:10])
    assert (depth, colour) == (8, 2)
    raw = zlib.decompress(chunks[b"IDAT"])
    rows = np.frombuffer(raw, np.uint8).reshape(h, 1 + 3 * w)
    assert np.all(rows[:, 0] == 0)
    return rows[:, 1:].reshape(h, w, 3)


def test_png_round_trip():
    img = np.random.default_rng(0).integers(0, 256, size=(5, 7, 3), dtype=np.uint8)
    assert np.array_equal(_decode_png(encode_png(img)), img)
    with pytest.raises(ValueError, match="expected an"):
        encode_png(np.zeros((2, 2)))


@pytest.mark.parametrize("text", [XSS, "</SCRIPT >", "a & b", "\u2028\u2029", "<!-- x", "]]>"])
def test_script_json_cannot_end_a_script_element(text):
    s = script_json({"t": text, "nested": [text]})
    assert "<" not in s and ">" not in s and "&" not in s and "\u2028" not in s
    assert json.loads(s) == {"t": text, "nested": [text]}


def test_script_json_turns_non_finite_numbers_into_null():
    assert json.loads(script_json([float("nan"), float("inf"), np.float32(1.5)])) == [None, None, 1.5]


def test_charts_escape_their_texts():
    metrics = {"gap.total": {"value": 0.2, "ci_low": 0.1, "ci_high": 0.3},
               "gap.shadowing": {"value": -0.1}, "gap.light_shape": {"value": 0.0}, "gap.indirect": {"value": 0.3}}
    svg = gap_chart(metrics, [{"name": XSS, "pixels": 3, **metrics}])
    assert XSS not in svg and "&lt;script&gt;" in svg
    plot = line_plot(XSS, ["a", "b"], [XSS, "x"], [1.0, 2.0])
    assert XSS not in plot and plot.count("&lt;script&gt;") >= 2


def test_report_files_are_self_contained_and_escaped(report_dir):
    for path in list(report_dir.rglob("*.html")) + list(report_dir.rglob("*.js")):
        text = path.read_text(encoding="utf-8")
        # no URL that would leave the machine, no fetch() of local files
        assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I) or "w3.org" in text, path
        assert "fetch(" not in text and "XMLHttpRequest" not in text, path
        assert XSS not in text, path
    page = (report_dir / "hostile" / "index.html").read_text()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "<img src=x" not in page
    index = (report_dir / "index.html").read_text()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in index


def test_every_layer_has_a_thumbnail_and_viewer_data(report_dir):
    from compare.exr import read_exr

    layers, _ = read_exr(report_dir / "plain" / "plain.exr")
    for name, a in layers.items():
        png = _decode_png((report_dir / "plain" / "thumbs" / "plain" / f"{name}.png").read_bytes())
        assert png.shape[:2] == a.shape[:2]
    js = (report_dir / "plain" / "data" / "plain.js").read_text()
    data = json.loads(js[js.index("= {") + 2:].rstrip().rstrip(";"))
    assert sorted(l["name"] for l in data["layers"]) == sorted(layers)
    by = {l["name"]: l for l in data["layers"]}
    from compare.report.pictures import unpack_layer

    glob = unpack_layer(by["global"]["data"], by["global"]["dtype"], layers["global"].shape)
    assert np.array_equal(glob, layers["global"])
    ids = unpack_layer(by["object_id"]["data"], by["object_id"]["dtype"], layers["object_id"].shape)
    assert np.array_equal(ids, layers["object_id"])
    assert by["global"]["stderr"] == "stderr_global" and by["local"]["stderr"] is None


def test_unchanged_scene_pages_are_not_rewritten(tmp_path):
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "batch"))
    from batch_helpers import FAKE, scene_dir

    from compare.batch import run_batch

    scenes = scene_dir(tmp_path, ("a", "b"))
    out = tmp_path / "out"
    run_batch([scenes], out=out, backend=FAKE)
    pages = {p: p.stat().st_mtime_ns for p in out.glob("*/index.html")}
    data = {p: p.stat().st_mtime_ns for p in out.glob("*/data/*.js")}
    (scenes / "b.toml").write_text((scenes / "b.toml").read_text().replace("20.0", "25.0"))
    run_batch([scenes], out=out, backend=FAKE)
    assert (out / "a" / "index.html").stat().st_mtime_ns == pages[out / "a" / "index.html"]
    assert (out / "a" / "data" / "a.js").stat().st_mtime_ns == data[out / "a" / "data" / "a.js"]
    assert (out / "b" / "index.html").stat().st_mtime_ns != pages[out / "b" / "index.html"]
