"""The report in a real headless Chromium: offline, no errors, a working viewer, and no script injection."""

from __future__ import annotations

import json

import numpy as np
import pytest

from compare.exr import read_exr
from compare.metrics.display import DisplayModel

pytestmark = pytest.mark.browser

XSS = "<script>alert(1)</script>"


def _open(page, path, ready=True):
    page.goto(path.as_uri())
    if ready:
        page.wait_for_selector("body[data-ready]", timeout=20000)
    return page


def _assert_clean(page, out):
    log = page.log
    assert log.errors == [], log.errors
    assert [m for m in log.console if m[0] in ("error", "warning")] == []
    assert log.blocked == [], log.blocked
    assert all(u.startswith("file://") or u.startswith("data:") for u in log.requests), log.requests
    assert all(u.startswith(out.as_uri()) for u in log.requests if u.startswith("file://")), log.requests
    assert log.dialogs == []


def _pixels(page) -> np.ndarray:
    data = page.evaluate("""() => { const c = document.getElementById('canvas');
        return Array.from(c.getContext('2d').getImageData(0, 0, c.width, c.height).data); }""")
    w, h = page.evaluate("() => [canvas.width, canvas.height]")
    return np.asarray(data, dtype=np.uint8).reshape(h, w, 4)


def _set(page, selector, value):
    page.eval_on_selector(selector, """(el, v) => { el.value = v;
        el.dispatchEvent(new Event(el.tagName === 'SELECT' ? 'change' : 'input', {bubbles: true})); }""", value)


def test_index_loads_offline_without_errors_and_sorts(page, report_dir):
    _open(page, report_dir / "index.html", ready=False)
    page.wait_for_load_state("load")
    _assert_clean(page, report_dir)
    rows = page.locator("#scenes tbody tr")
    assert rows.count() == 3
    assert page.locator("#scenes img").evaluate_all("imgs => imgs.every(i => i.complete && i.naturalWidth > 0)")
    # sort by the total gap, both directions
    head = page.locator("#scenes thead th", has_text="total gap")
    col = page.evaluate("() => [...document.querySelectorAll('#scenes thead th')].findIndex(t => t.textContent.trim() === 'total gap')")

    def column():
        return page.evaluate(f"() => [...document.querySelectorAll('#scenes tbody tr')].map(r => parseFloat(r.cells[{col}].dataset.sort))")

    head.click()
    assert column() == sorted(column())
    head.click()
    assert column() == sorted(column(), reverse=True)


def test_scene_page_loads_offline_without_errors(page, report_dir):
    _open(page, report_dir / "hostile" / "index.html")
    _assert_clean(page, report_dir)
    assert page.locator(".thumb").count() >= 20
    assert page.locator("svg.gap-chart").count() == 2  # one per sweep point
    assert page.locator(".sweep-plots svg").count() > 5
    assert page.locator("#display-model").text_content().startswith("Display model: radiance × 2^(")


def test_texts_from_the_scene_show_as_text_and_run_nothing(page, report_dir):
    for path in (report_dir / "index.html", report_dir / "hostile" / "index.html"):
        _open(page, path, ready=path.parent.name == "hostile")
        page.wait_for_load_state("load")
        body = page.locator("body").inner_text()
        assert XSS in body
        assert page.log.dialogs == []
        # no element was created from the hostile texts: every <script> is one of ours, no <img src=x>
        scripts = page.evaluate("() => [...document.scripts].map(s => s.src ? 'src' : s.type || 'inline')")
        assert all(s in ("src", "inline", "application/json") for s in scripts)
        assert page.locator("img[src='x']").count() == 0
    # switch to the other sweep point (its label is a closing script tag)
    other = page.eval_on_selector("#point", "s => s.options[1].value")
    from compare.batch import safe_stem

    assert other == safe_stem("hostile", "</script>bright")  # the label made file-name safe (and unique)
    _set(page, "#point", other)
    page.wait_for_function(f"() => document.body.dataset.ready === '{other}'")
    assert page.log.dialogs == [] and page.log.errors == []
    assert "</script>bright" in page.locator("#point").inner_text()


def test_wipe_slider_shows_a_left_of_it_and_b_right_of_it(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    _set(page, "#layer-a", "local")
    _set(page, "#layer-b", "gap_total")
    a = _pixels(page)
    _set(page, "#mode", "wipe")
    _set(page, "#wipe", "1000")
    assert np.array_equal(_pixels(page), a)
    _set(page, "#wipe", "0")
    b = _pixels(page)
    assert not np.array_equal(b, a)
    _set(page, "#wipe", "500")
    half = _pixels(page)
    w = half.shape[1]
    assert np.array_equal(half[:, : w // 2], a[:, : w // 2]) and np.array_equal(half[:, w // 2:], b[:, w // 2:])
    # flip shows the other layer
    _set(page, "#mode", "flip")
    page.click("#flip-button")
    flipped = _pixels(page)
    page.click("#flip-button")
    assert not np.array_equal(flipped, _pixels(page))
    _assert_clean(page, report_dir)


def test_exposure_and_tone_mapper_change_the_pixels_as_the_display_model_says(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    layers, _ = read_exr(report_dir / "plain" / "plain.exr")
    _set(page, "#layer-a", "global")
    _set(page, "#mode", "single")
    for ev, tm in ((0.0, "aces"), (1.5, "aces"), (-2.0, "reinhard"), (3.0, "clip")):
        _set(page, "#tonemap", tm)
        _set(page, "#exposure", str(ev))
        shown = _pixels(page)[..., :3].astype(int)
        expected = np.rint(DisplayModel(exposure=ev, tone_mapper=tm).encode(layers["global"]) * 255).astype(int)
        assert np.abs(shown - expected).max() <= 1, (ev, tm)
    before = _pixels(page)
    _set(page, "#exposure", "-4")
    assert not np.array_equal(before, _pixels(page))
    text = page.locator("#display-model").text_content()
    assert "−4.0" in text or "-4.0" in text
    # false colour and signed difference views draw something else again
    _set(page, "#mode", "false")
    fc = _pixels(page)
    _set(page, "#layer-b", "local")
    _set(page, "#mode", "diff")
    assert not np.array_equal(fc, _pixels(page))
    _assert_clean(page, report_dir)


def test_pixel_inspector_shows_the_exr_values(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    layers, _ = read_exr(report_dir / "plain" / "plain.exr")
    box = page.locator("#canvas").bounding_box()
    h, w = layers["global"].shape[:2]
    for x, y in ((16, 10), (3, 20), (31, 0)):
        page.mouse.move(box["x"] + (x + 0.5) * box["width"] / w, box["y"] + (y + 0.5) * box["height"] / h)
        page.wait_for_function(f"() => document.getElementById('pixel').textContent.startsWith('pixel ({x}, {y})')")
        rows = page.evaluate("""() => Object.fromEntries([...document.querySelectorAll('#inspector tbody tr')].map(
            r => [r.dataset.layer, {values: JSON.parse(r.dataset.values), stderr: r.dataset.stderr ? JSON.parse(r.dataset.stderr) : null,
                                    text: r.cells[1].textContent}]))""")
        assert set(rows) == set(layers)
        for name in ("local", "global", "direct", "gap_total", "gap_indirect", "bounce2", "depth"):
            expected = np.atleast_1d(layers[name][y, x])
            got = np.asarray(rows[name]["values"], dtype=np.float32)
            assert np.array_equal(got, expected.astype(np.float32)), name  # the float32 values themselves
            shown = [float(t) for t in rows[name]["text"].split(",")]
            # and their text, to 7 significant digits: within half a unit of the 7th, ≤ 5e-7 relative
            assert np.allclose(shown, expected, rtol=1e-6, atol=0), name
        assert rows["object_id"]["values"] == [int(layers["object_id"][y, x])]
        se = np.asarray(rows["global"]["stderr"])
        # stored as float16: half an ulp is 2⁻¹¹ ≈ 4.9e-4 relative, and 6e-8 (its subnormal step) near 0
        assert np.allclose(se, layers["stderr_global"][y, x], rtol=1e-3, atol=1e-7)
        assert rows["gap_total"]["stderr"] == rows["global"]["stderr"]
    _assert_clean(page, report_dir)


def test_metric_maps_and_the_significance_map_show_their_values_on_their_own_scales(page, report_dir):
    """map_* layers: magma over the metric's fixed range, not exposed; significance: blue/white/red at −1/0/+1."""
    from compare.metrics import map_ranges
    from compare.report.pictures import colour_tables

    _open(page, report_dir / "plain" / "index.html")
    layers, _ = read_exr(report_dir / "plain" / "plain.exr")
    tables = {k: np.asarray(v) for k, v in colour_tables().items()}
    _set(page, "#mode", "single")
    for metric, (lo, hi) in map_ranges().items():
        name = f"map_{metric}"
        assert layers[name].ndim == 2, name
        _set(page, "#layer-a", name)
        shown = _pixels(page)[..., :3].astype(int)
        t = (layers[name].astype(np.float16).astype(np.float64) - lo) / (hi - lo)
        expected = tables["magma"][np.rint(np.clip(t, 0, 1) * 255).astype(int)]
        assert np.mean(np.all(shown == expected, axis=-1)) > 0.99, name
        _set(page, "#exposure", "3")
        assert np.array_equal(shown, _pixels(page)[..., :3].astype(int)), name  # metric maps are not exposed
        _set(page, "#exposure", "0")
    sig = layers["significance_gap_total"]
    assert set(np.unique(sig)) <= {-1.0, 0.0, 1.0}
    _set(page, "#layer-a", "significance_gap_total")
    shown = _pixels(page)[..., :3].astype(int)
    assert np.array_equal(shown, tables["rdbu"][np.rint((0.5 + 0.5 * sig) * 255).astype(int)])
    assert "Benjamini" in page.locator("#colourbar").text_content()
    _assert_clean(page, report_dir)


def test_switching_sweep_points_shows_the_last_one_asked_for(page, report_dir):
    """Layers are inflated asynchronously: switching points quickly must end on the last point chosen."""
    _open(page, report_dir / "hostile" / "index.html")
    stems = page.eval_on_selector("#point", "s => [...s.options].map(o => o.value)")
    assert len(stems) == 2
    first = _pixels(page)
    for stem in (stems[1], stems[0], stems[1]):
        _set(page, "#point", stem)
    page.wait_for_function(f"() => document.body.dataset.ready === {json.dumps(stems[1])}")
    page.wait_for_timeout(200)  # any slower, earlier decode would land now
    assert page.evaluate("() => document.body.dataset.ready") == stems[1]
    assert not np.array_equal(first, _pixels(page))  # k_diffuse 0.2 → 0.7: the other picture
    assert page.evaluate("() => document.body.dataset.error") is None
    _assert_clean(page, report_dir)
