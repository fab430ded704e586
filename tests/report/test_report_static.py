"""The report's files without a browser: escaping, self-containment, exact payloads, labels, numbers, charts, reuse."""

from __future__ import annotations

import json
import re
import struct
import zlib

import numpy as np
import pytest

from compare.report import VIEWER_SCRIPT, encode_png, gap_chart, line_plot, script_json
from compare.report.labels import fmt, layer_label, metric_label, pct, pct_interval
from compare.report.payload import (
    bits_of,
    chunk_script,
    combine_like_the_viewer,
    display_values,
    layer_entries,
    pack,
    unpack,
)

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


def _script_text(path) -> str:
    return path.read_text(encoding="utf-8")


def _payload(text: str) -> str:
    return text[text.index('= "') + 3:text.rindex('"')]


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


# --------------------------------------------------------------------------- exact payloads


def test_packed_values_come_back_bit_for_bit():
    rng = np.random.default_rng(1)
    a = rng.standard_normal((17, 13, 3)).astype(np.float32) * 1e3
    a[0, 0] = [np.nan, np.inf, -np.inf]
    a[0, 1] = [-0.0, np.finfo(np.float32).tiny / 8, np.finfo(np.float32).max]
    text, nbytes = pack(a)
    assert set(text) <= set(range(0x20, 0x7F)) - {0x22, 0x5C}  # printable ASCII: no quote, backslash or control
    assert len(text) <= 2 * ((8 * nbytes + 12) // 13)  # 16 bits of text per 13 bits of data
    back = unpack(text, nbytes, "f32", a.shape)
    assert np.array_equal(back.view(np.uint32), a.view(np.uint32))
    ids = rng.integers(0, 2**32 - 1, size=(5, 4), dtype=np.uint64).astype(np.uint32)
    assert np.array_equal(unpack(*pack(ids), "u32", ids.shape), ids)


def test_half_floats_packed_with_delta_coded_bytes_come_back_bit_for_bit():
    rng = np.random.default_rng(4)
    a = (rng.standard_normal((9, 11, 3)) * 50).astype(np.float16)
    a[0, 0] = [np.nan, np.inf, -np.inf]
    a[0, 1] = [-0.0, np.float16(6e-8), np.finfo(np.float16).max]
    text, nbytes = pack(a, delta=True)
    assert np.array_equal(unpack(text, nbytes, "f16", a.shape, delta=True).view(np.uint16), a.view(np.uint16))
    assert not np.array_equal(unpack(text, nbytes, "f16", a.shape).view(np.uint16), a.view(np.uint16))


def test_chunks_are_ascii_scripts_and_each_layer_takes_its_smallest_form_that_shows_it():
    """Radiance as half floats (the nearest), standard errors and integer layers exactly, duplicates as aliases,
    gaps that their terms reproduce bit for bit as derived."""
    rng = np.random.default_rng(2)
    local = rng.uniform(0, 1, (6, 5, 3)).astype(np.float32)
    glob = rng.uniform(0, 2, (6, 5, 3)).astype(np.float32)
    layers = {"local": local, "global": glob, "direct": glob.copy(), "bounce1": glob.copy(),
              "gap_total": (glob.astype(np.float64) - local).astype(np.float32),
              "gap_indirect": np.zeros_like(glob) + np.float32(0.5),  # not G − D: must be stored
              "stderr_global": rng.uniform(0, 0.1, (6, 5, 3)).astype(np.float32),
              "significance_gap_total": np.sign(rng.standard_normal((6, 5))).astype(np.float32),
              "object_id": rng.integers(0, 4, (6, 5)).astype(np.uint32)}
    entries, files = layer_entries("s@1", layers)
    by = {e["name"]: e for e in entries}
    assert by["gap_total"]["form"] == "derived" and by["gap_total"]["terms"] == [["global", 1.0], ["local", -1.0]]
    assert by["gap_indirect"]["form"] == "chunk"  # the check found it is not G − D bit for bit
    assert by["direct"]["form"] == "alias" and by["bounce1"]["form"] == "alias"  # both identical to global
    assert by["significance_gap_total"]["dtype"] == "i8" and by["object_id"]["dtype"] == "u8"
    assert by["local"]["dtype"] == by["global"]["dtype"] == by["gap_indirect"]["dtype"] == "f16"
    assert by["stderr_global"]["dtype"] == "f32"
    for e in entries:
        if e["form"] != "chunk":
            continue
        text = files[e["file"]].decode("ascii")
        assert text.startswith('(window.LIGHTGAP_CHUNKS = window.LIGHTGAP_CHUNKS || {})["s@1/' + e["name"] + '"] = "')
        back = unpack(_payload(text), e["bytes"], e["dtype"], layers[e["name"]].shape, delta="delta" in e["codec"])
        a = layers[e["name"]]
        want = a.astype(np.float16) if e["dtype"] == "f16" else a  # the nearest half float; the others exactly
        assert np.array_equal(back.astype(np.float64), want.astype(np.float64)), e["name"]
        assert np.array_equal(display_values(e["name"], a)[0], want), e["name"]
    assert chunk_script("a", "b", b"x").endswith(b'] = "x";\n')


def test_gap_layers_are_derived_over_the_layers_that_hold_their_images_and_the_defaults_of_the_others():
    """R is the gathered radiosity (not the Gouraud layer ``radiosity``), W is Lv without a mirror, Lx is Lv
    without a sky: each gap is derived over what the file holds, exactly as the pipeline resolved it."""
    rng = np.random.default_rng(5)
    img = {n: rng.uniform(0, 1, (4, 6, 3)).astype(np.float32)
           for n in ("local", "local_shadowed", "direct", "global", "radiosity", "radiosity_gather")}

    def diff(*terms):
        return combine_like_the_viewer(terms, img)

    layers = {**img,
              "gap_radiosity_recovers": diff(("radiosity_gather", 1.0), ("local_shadowed", -1.0)),
              "gap_light_shape": diff(("direct", 1.0), ("local_shadowed", -1.0)),  # no sky: D − Lv
              "gap_indirect": diff(("global", 1.0), ("direct", -1.0)),  # no mirror: W − Lv − We vanishes
              "gap_shadowing": diff(("local_shadowed", 1.0), ("local", -1.0))}
    by = {e["name"]: e for e in layer_entries("s", layers)[0]}
    assert by["gap_radiosity_recovers"]["terms"] == [["radiosity_gather", 1.0], ["local_shadowed", -1.0]]
    assert by["gap_light_shape"]["terms"] == [["direct", 1.0], ["local_shadowed", -1.0]]
    assert by["gap_indirect"]["terms"] == [["global", 1.0], ["direct", -1.0]]
    assert by["gap_shadowing"]["form"] == "derived"
    # a gap of the Gouraud layer is not R − Lv: the check fails and the gap is stored
    wrong = {**layers, "gap_radiosity_recovers": diff(("radiosity", 1.0), ("local_shadowed", -1.0))}
    assert {e["name"]: e for e in layer_entries("s", wrong)[0]}["gap_radiosity_recovers"]["form"] == "chunk"


def test_a_layer_that_differs_from_another_in_a_few_pixels_is_stored_against_it_and_comes_back_exactly():
    rng = np.random.default_rng(3)
    local = rng.uniform(0, 1, (40, 30, 3)).astype(np.float32)
    shadowed = local.copy()
    shadowed[10:14, 5:9] *= np.float32(0.25)  # a shadow
    noise = rng.uniform(0, 1, (40, 30, 3)).astype(np.float32)  # like nothing stored before it
    layers = {"local": local, "global": noise, "local_shadowed": shadowed, "local_gouraud": noise[::-1].copy()}
    entries, files = layer_entries("s", layers)
    by = {e["name"]: e for e in entries}
    assert by["local_shadowed"]["xor"] == "local" and "xor" not in by["local_gouraud"]
    assert "xor" not in by["local"] and "xor" not in by["global"]  # the first view loads them alone
    halves = {n: a.astype(np.float16) for n, a in layers.items()}
    alone = pack(halves["local_shadowed"], delta=True)[1]
    assert by["local_shadowed"]["bytes"] < alone / 4
    e = by["local_shadowed"]
    bits = unpack(_payload(files[e["file"]].decode("ascii")), e["bytes"], "f16", shadowed.shape, delta=True)
    assert np.array_equal(bits_of(bits) ^ bits_of(halves["local"]), bits_of(halves["local_shadowed"]))


# --------------------------------------------------------------------------- words and numbers


def test_numbers_have_no_signed_zero_and_sensible_digits():
    assert pct(-0.00004) == "0.00 %" or pct(-0.00004).startswith("−0.004")  # never "−0.0 %"
    assert pct(-1e-9, 1) == "0.0 %" and pct(1e-9, 1) == "0.0 %"
    assert fmt(-0.0) == "0" and fmt(-1e-12, 3) == "−1e-12"
    assert fmt(1234567.0) == "1.23e6" and fmt(0.000123456) == "1.23e-4" and fmt(12.3456) == "12.3"
    value, ci = pct_interval({"value": 0.19654, "ci_low": 0.19487, "ci_high": 0.19821})
    assert (value, ci) == ("+19.7 %", "[19.5, 19.8]")
    value, ci = pct_interval({"value": -5.55e-5, "ci_low": -1.25e-4, "ci_high": 1.4e-5})
    assert value == "−0.006 %" and ci == "[−0.013, 0.001]"


def test_every_layer_and_metric_of_a_batch_has_a_title_and_an_explanation(report_dir):
    summary = json.loads((report_dir / "plain" / "plain.json").read_text())
    from compare.exr import read_exr

    layers, _ = read_exr(report_dir / "plain" / "plain.exr")
    for name in layers:
        title, help_text = layer_label(name)
        assert title.strip() and help_text.strip() and title != name or name in ("depth", "normal"), name
    for key in summary["metrics"]:
        title, help_text = metric_label(key)
        assert title.strip() and help_text.strip() and "no registry entry" not in help_text, key
    assert metric_label("relmse[local_gouraud]")[0] == "relMSE, local, Gouraud vs Mitsuba global"
    assert "emit no light" in metric_label("gap.total[no_emitters]")[1]


def test_a_layer_the_catalogue_adds_is_shown_with_its_words_in_its_own_group(monkeypatch):
    """The report reads the layer catalogue: a layer added there (a rung of the ladder) needs nothing in the report."""
    import compare.comparison.layers as catalogue
    from compare.comparison.result import SceneResult
    from compare.report.scene import viewer_point

    spec = catalogue.LayerSpec("rung_test", "radiance", "rungs", "a test rung", "T: a renderer the catalogue adds")
    monkeypatch.setattr(catalogue, "LAYERS", catalogue.LAYERS + (spec,))
    rng = np.random.default_rng(1)
    layers = {n: rng.random((6, 8, 3), dtype=np.float32) for n in ("local", "global", "rung_test")}
    layers["gap_total"] = (layers["global"].astype(np.float64) - layers["local"]).astype(np.float32)
    viewer, files = viewer_point("t", "", SceneResult("t", "", layers))
    assert [g for g, _ in viewer["groups"]] == ["local", "reference", "rungs", "gaps"]
    entry = next(e for e in viewer["layers"] if e["name"] == "rung_test")
    assert (entry["title"], entry["help"], entry["kind"], entry["group"]) == (spec.title, spec.help, "radiance", "rungs")
    assert entry["form"] == "chunk" and entry["file"] in files
    assert next(e for e in viewer["layers"] if e["name"] == "gap_total")["form"] == "derived"


# --------------------------------------------------------------------------- charts


def test_charts_escape_their_texts_and_scale_to_their_container():
    metrics = {"gap.total": {"value": 0.2, "ci_low": 0.1, "ci_high": 0.3},
               "gap.shadowing": {"value": -0.1, "ci_low": -0.11, "ci_high": -0.09},
               "gap.light_shape": {"value": 0.001, "ci_low": -0.01, "ci_high": 0.012},
               "gap.indirect": {"value": 0.3, "ci_low": 0.29, "ci_high": 0.31}}
    svg = gap_chart(metrics, [{"name": XSS, "pixels": 3, **metrics}])
    assert XSS not in svg and "&lt;script&gt;" in svg
    assert re.match(r'<svg [^>]*viewBox="0 0 [\d.]+ [\d.]+"', svg) and " width=" not in svg.split(">")[0]
    assert "url(#gap-ns)" in svg  # the light shape's interval includes 0: hatched
    plot = line_plot(XSS, ["a", "b"], [XSS, "x"], [1.0, 2.0])
    assert XSS not in plot and plot.count("&lt;script&gt;") >= 2


def test_sweep_plots_do_not_exaggerate_noise_and_show_their_bands():
    # ±0.0007 around 0: the axis spans at least 1 percentage point and holds 0
    plot = line_plot("gap", [1, 2, 3], ["1", "2", "3"], [0.0007, -0.0007, 0.0003], [0.0, -0.0012, -0.0002],
                     [0.0014, -0.0002, 0.0008], fraction=True, reference=0.0)
    ticks = [float(t.replace("−", "-").rstrip(" %")) for t in re.findall(r'class="tick">([^<]*%)</text>', plot)]
    assert max(ticks) - min(ticks) >= 0.9 and min(ticks) <= 0 <= max(ticks)
    assert '<polygon class="band"' in plot
    # an error metric's axis starts at its value for identical images
    plot = line_plot("relMSE", [1, 2], ["1", "2"], [0.27, 0.28], reference=0.0)
    assert re.search(r'class="tick">0</text>', plot)


# --------------------------------------------------------------------------- the written report


def test_report_files_are_self_contained_and_escaped(report_dir):
    for path in list(report_dir.rglob("*.html")) + list(report_dir.rglob("*.js")):
        text = _script_text(path) if path.suffix == ".js" else path.read_text(encoding="utf-8")
        # no URL that would leave the machine; one fetch(): the point's EXR beside its page, when served over http(s)
        assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/", text, re.I) or "w3.org" in text, path
        assert text.count("fetch(") == (path.name == VIEWER_SCRIPT) and "XMLHttpRequest" not in text, path
        if path.suffix == ".html":  # and the pages may connect to their own origin only
            assert re.search(r"connect-src '(self|none)';", text), path
        assert XSS not in text, path
    page = (report_dir / "hostile" / "index.html").read_text()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "<img src=x" not in page
    index = (report_dir / "index.html").read_text()
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in index


def test_every_layer_has_viewer_data_and_the_index_its_thumbnails(report_dir):
    from compare.exr import read_exr

    layers, _ = read_exr(report_dir / "plain" / "plain.exr")
    page = (report_dir / "plain" / "index.html").read_text()
    meta = json.loads(re.search(r'<script type="application/json" id="lg-meta">(.*?)</script>', page, re.S).group(1))
    (point,) = meta["points"]
    by = {e["name"]: e for e in point["layers"]}
    assert sorted(by) == sorted(layers)
    for name, e in by.items():
        shown = display_values(name, layers[name])[0]  # half floats, but the standard errors' and integers' values
        if e["form"] == "chunk":
            text = _script_text(report_dir / "plain" / e["file"])
            back = unpack(_payload(text), e["bytes"], e["dtype"], layers[name].shape, delta="delta" in e["codec"])
            if e.get("xor"):  # its bits XOR those of a plain chunk of its type
                assert by[e["xor"]]["form"] == "chunk" and not by[e["xor"]].get("xor"), name
                back = bits_of(back) ^ bits_of(display_values(e["xor"], layers[e["xor"]])[0])
            assert np.array_equal(back.view(np.uint8), shown.view(np.uint8)), name
            if e["dtype"] != "f16":
                assert np.array_equal(shown.astype(layers[name].dtype), layers[name]), name
        elif e["form"] == "alias":
            assert np.array_equal(layers[name].view(np.uint8), layers[e["of"]].view(np.uint8)), name
        else:
            assert e["form"] == "derived", name
        title, help_text, group = meta["words"][name]  # once a page, for every point
        assert title.strip() and help_text.strip() and group.strip()
    assert by["global"]["stderr"] == "stderr_global" and by["local"]["stderr"] is None
    for name in ("global", "local"):
        png = _decode_png((report_dir / "plain" / "thumbs" / "plain" / f"{name}.png").read_bytes())
        assert png.shape[:2] == layers[name].shape[:2]  # 32×24: no downsampling below 128 px
    assert sorted(p.name for p in (report_dir / "plain" / "thumbs" / "plain").iterdir()) == ["global.png", "local.png"]


def test_unchanged_scene_pages_are_not_rewritten_and_stale_files_go(tmp_path):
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
    stale = [out / "b" / "data" / "b.js", out / "b" / "thumbs" / "b" / "gap_total.png"]  # an older report's files
    for p in stale:
        p.write_bytes(b"old")
    (scenes / "b.toml").write_text((scenes / "b.toml").read_text().replace("20.0", "25.0"))
    run_batch([scenes], out=out, backend=FAKE)
    assert (out / "a" / "index.html").stat().st_mtime_ns == pages[out / "a" / "index.html"]
    assert all((out / "a" / "data" / p.name).stat().st_mtime_ns == t for p, t in data.items() if p.parent.parent.name == "a")
    assert (out / "b" / "index.html").stat().st_mtime_ns != pages[out / "b" / "index.html"]
    assert not any(p.exists() for p in stale)
    assert (out / "b" / "data" / "b.global.js").is_file()
