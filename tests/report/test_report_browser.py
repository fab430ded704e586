"""The report in a real headless Chromium: offline, no errors, an honest viewer that handles like tev, exact values.

Every assertion reads back what the page shows: the pixels of the viewer's pictures (``imagePixels``: a panel's
picture at image resolution) or of its on-screen canvases, and the DOM.
"""

from __future__ import annotations

import contextlib
import json
import os

import numpy as np
import pytest

from compare.exr import read_exr
from compare.report import VIEWER_SCRIPT
from compare.metrics.display import DisplayModel

pytestmark = pytest.mark.browser

XSS = "<script>alert(1)</script>"


def _open(page, path, ready=True, hash_=""):
    page.goto(path.as_uri() + hash_)
    if ready:
        page.wait_for_selector("body[data-ready]", timeout=20000)
        _settle(page)
    return page


def _settle(page):
    return page.evaluate("() => lightgapViewer.settle()")


def _assert_clean(page, out):
    log = page.log
    assert log.errors == [], log.errors
    assert [m for m in log.console if m[0] in ("error", "warning")] == []
    assert log.blocked == [], log.blocked
    assert all(u.startswith("file://") or u.startswith("data:") for u in log.requests), log.requests
    assert all(u.startswith(out.as_uri()) for u in log.requests if u.startswith("file://")), log.requests
    assert log.dialogs == []


def _image(page, panel=0) -> np.ndarray:
    """What panel ``panel`` shows, at image resolution (H, W, 4)."""
    _settle(page)
    data = page.evaluate(f"() => lightgapViewer.imagePixels({panel})")
    w, h = page.evaluate("() => [lightgapViewer.state.meta.width, lightgapViewer.state.meta.height]")
    return np.asarray(data, dtype=np.uint8).reshape(h, w, 4)


def _screen_pixel(page, sx, sy, panel=0) -> list[int]:
    """The on-screen canvas's pixel at CSS position (sx, sy) of the panel."""
    # copied into a fresh 1×1 canvas first: reading the viewer's own canvas again and again would make Chromium warn
    return page.evaluate(f"""() => {{ const p = lightgapViewer.state.panels[{panel}], d = p.dpr, c = document.createElement('canvas');
        c.width = c.height = 1; const x = c.getContext('2d');
        x.drawImage(p.canvas, Math.floor({sx} * d), Math.floor({sy} * d), 1, 1, 0, 0, 1, 1);
        return Array.from(x.getImageData(0, 0, 1, 1).data); }}""")


def _panel_box(page, panel=0):
    return page.locator(".panel canvas").nth(panel).bounding_box()


def _set(page, selector, value):
    page.eval_on_selector(selector, """(el, v) => { el.value = v;
        el.dispatchEvent(new Event(el.tagName === 'SELECT' ? 'change' : 'input', {bubbles: true})); }""", value)
    _settle(page)


def _state(page, *keys):
    return page.evaluate(f"() => {{ const s = lightgapViewer.state; return {json.dumps(list(keys))}.map(k => s[k]); }}")


def _layers(out, name):
    return read_exr(out / name / f"{name}.exr")[0]


# --------------------------------------------------------------------------- loading, offline, escaping


def test_index_loads_offline_marks_significance_and_sorts(page, report_dir):
    _open(page, report_dir / "index.html", ready=False)
    page.wait_for_load_state("load")
    _assert_clean(page, report_dir)
    rows = page.locator("#scenes tbody tr")
    assert rows.count() == 3
    assert page.locator("#scenes img").evaluate_all("imgs => imgs.every(i => i.complete && i.naturalWidth > 0)")
    assert page.locator("#scenes svg.stack-bar").count() == 3
    # every component cell marked "n.s." exactly when its interval holds 0; one dominant (★) per row
    doc = json.loads((report_dir / "metrics.json").read_text())
    from compare.metrics import COMPONENTS

    for scene in doc["scenes"]:
        row = page.locator(f'#scenes tbody tr[data-stem="{scene["stem"]}"]')
        assert row.locator("td.dominant").count() == 1
        for name, spec in COMPONENTS.items():
            if not spec.additive:
                continue
            e = scene["metrics"][name]
            title = spec.title
            col = page.evaluate(f"() => [...document.querySelectorAll('#scenes thead th')].findIndex(t => t.textContent.trim() === {json.dumps(title)})")
            cell = row.locator("td").nth(col)
            assert ("not-significant" in cell.get_attribute("class")) == (e["ci_low"] <= 0 <= e["ci_high"]), (scene["stem"], name)
    head = page.locator("#scenes thead th", has_text="total gap").first
    col = page.evaluate("() => [...document.querySelectorAll('#scenes thead th')].findIndex(t => t.textContent.trim() === 'total gap')")

    def column():
        return page.evaluate(f"() => [...document.querySelectorAll('#scenes tbody tr')].map(r => parseFloat(r.cells[{col}].dataset.sort))")

    head.click()
    assert column() == sorted(column())
    head.click()
    assert column() == sorted(column(), reverse=True)


def test_scene_page_loads_offline_and_opens_on_its_finding_and_a_wipe(page, report_dir):
    _open(page, report_dir / "hostile" / "index.html")
    _assert_clean(page, report_dir)
    card = page.locator("section.headline:not([hidden])")
    assert card.count() == 1 and "Local illumination" in card.locator(".finding").inner_text()
    assert card.locator(".figure.dominant").count() == 1
    assert page.locator("svg.gap-chart").count() == 2  # one per sweep point
    assert page.locator(".sweep-plots svg").count() > 5
    a, b, mode = _state(page, "a", "b", "mode")
    assert (a, b, mode) == ("local", "global", "wipe")
    assert page.locator("#display-model").text_content().startswith("Display model: radiance × 2^(")
    # only the layers the first view needs were loaded: the rest waits for the inspector
    loaded = page.evaluate("() => Object.keys(lightgapViewer.state.point.loaded)")
    assert set(loaded) <= {"local", "global"}, loaded


def test_texts_from_the_scene_show_as_text_and_run_nothing(page, report_dir):
    for path in (report_dir / "index.html", report_dir / "hostile" / "index.html"):
        _open(page, path, ready=path.parent.name == "hostile")
        page.wait_for_load_state("load")
        body = page.locator("body").inner_text()
        assert XSS in body
        assert page.log.dialogs == []
        scripts = page.evaluate("() => [...document.scripts].map(s => s.src ? 'src' : s.type || 'inline')")
        assert all(s in ("src", "inline", "application/json") for s in scripts)
        assert page.locator("img[src='x']").count() == 0
    other = page.eval_on_selector("#point", "s => s.options[1].value")
    from compare.batch import safe_stem

    assert other == safe_stem("hostile", "</script>bright")
    _set(page, "#point", other)
    page.wait_for_function(f"() => document.body.dataset.ready === '{other}'")
    assert page.log.dialogs == [] and page.log.errors == []
    assert "</script>bright" in page.locator("#point").inner_text()


# --------------------------------------------------------------------------- honest display


def test_wipe_shows_a_left_of_its_split_and_b_right_of_it_and_flip_swaps(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    _set(page, "#layer-a", "local")
    _set(page, "#layer-b", "gap_total")
    _set(page, "#mode", "single")
    a = _image(page)
    _set(page, "#wipe", "1000")  # moving the wipe shows the wipe
    assert _state(page, "mode") == ["wipe"] and np.array_equal(_image(page), a)
    _set(page, "#wipe", "0")
    b = _image(page)
    assert not np.array_equal(b, a)
    _set(page, "#wipe", "500")
    half = _image(page)
    w = half.shape[1]
    assert np.array_equal(half[:, : w // 2], a[:, : w // 2]) and np.array_equal(half[:, w // 2:], b[:, w // 2:])
    page.click("#flip-button")
    flipped = _image(page)
    assert np.array_equal(flipped, b)
    page.click("#flip-button")
    assert np.array_equal(_image(page), a)
    _assert_clean(page, report_dir)


def test_exposure_and_tone_mapper_change_radiance_as_the_display_model_says_and_nothing_else(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    layers = _layers(report_dir, "plain")
    _set(page, "#layer-a", "global")
    _set(page, "#mode", "single")
    for ev, tm in ((0.0, "aces"), (1.5, "aces"), (-2.0, "reinhard"), (3.0, "clip")):
        _set(page, "#tonemap", tm)
        _set(page, "#exposure", str(ev))
        shown = _image(page)[..., :3].astype(int)
        expected = np.rint(DisplayModel(exposure=ev, tone_mapper=tm).encode(layers["global"]) * 255).astype(int)
        assert np.abs(shown - expected).max() <= 1, (ev, tm)
    text = page.locator("#display-model").text_content()
    assert "+3.0" in text
    # gap, error and metric layers: the same pixels at any exposure and tone mapper
    for name in ("gap_total", "gap_indirect", "stderr_global", "map_flip_hdr", "significance_gap_total"):
        _set(page, "#layer-a", name)
        _set(page, "#exposure", "0")
        before = _image(page)
        _set(page, "#exposure", "4")
        _set(page, "#tonemap", "reinhard")
        assert np.array_equal(before, _image(page)), name
        _set(page, "#tonemap", "aces")
    # a wipe of local | gap: the exposure changes the left half only
    _set(page, "#layer-a", "local")
    _set(page, "#layer-b", "gap_total")
    _set(page, "#wipe", "500")
    _set(page, "#exposure", "0")
    one = _image(page)
    _set(page, "#exposure", "2")
    two = _image(page)
    w = one.shape[1]
    assert not np.array_equal(one[:, : w // 2], two[:, : w // 2]) and np.array_equal(one[:, w // 2:], two[:, w // 2:])
    _assert_clean(page, report_dir)


def test_the_difference_view_and_the_gap_layer_agree_in_sign_and_colour(page, report_dir):
    from compare.report.pictures import colour_tables

    _open(page, report_dir / "plain" / "index.html")
    layers = _layers(report_dir, "plain")
    rdbu = np.asarray(colour_tables()["rdbu"])
    _set(page, "#layer-a", "local")
    _set(page, "#layer-b", "global")
    _set(page, "#mode", "diff")
    diff = _image(page)[..., :3].astype(int)
    _set(page, "#layer-a", "gap_total")
    _set(page, "#mode", "single")
    gap = _image(page)[..., :3].astype(int)
    index = {tuple(c): i for i, c in enumerate(rdbu.tolist())}
    i_diff = np.vectorize(lambda *c: index[c])(*np.moveaxis(diff, -1, 0))
    i_gap = np.vectorize(lambda *c: index[c])(*np.moveaxis(gap, -1, 0))
    assert np.abs(i_diff - i_gap).max() <= 1  # the same colour, to one step of the map (float32 rounding of G − L)
    y = layers["gap_total"] @ np.array([0.2126, 0.7152, 0.0722])
    limit = json.loads(page.evaluate("() => JSON.stringify(lightgapViewer.state.meta.display)"))["signed_limit"]
    clear = np.abs(y) > limit / 64
    assert clear.any()
    assert np.array_equal(np.sign(i_diff[clear] - 127.5), np.sign(y[clear]))  # red (upper half) where local is too dark
    assert np.all(gap[y > limit][..., 0] > gap[y > limit][..., 2])  # and red is red
    bars = page.evaluate("() => [...document.querySelectorAll('#colourbar .bar')].map(b => [+b.dataset.lo, +b.dataset.hi])")
    assert bars and bars[0] == [-limit, limit]  # the colour bar states the scale
    _assert_clean(page, report_dir)


def test_signed_and_error_scales_are_adjustable_and_stated(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    _set(page, "#layer-a", "gap_total")
    _set(page, "#mode", "single")
    before = _image(page)
    lo, hi = page.evaluate("() => { const b = document.querySelector('#colourbar .bar'); return [+b.dataset.lo, +b.dataset.hi]; }")
    _set(page, "#scale", "2")
    lo2, hi2 = page.evaluate("() => { const b = document.querySelector('#colourbar .bar'); return [+b.dataset.lo, +b.dataset.hi]; }")
    assert hi2 == pytest.approx(4 * hi) and lo2 == pytest.approx(4 * lo) and lo == -hi
    assert not np.array_equal(before, _image(page))
    for mode in ("abs", "sq", "relabs", "relsq"):
        _set(page, "#layer-a", "local")
        _set(page, "#mode", mode)
        img = _image(page)
        assert len(np.unique(img.reshape(-1, 4), axis=0)) > 3, mode
        assert page.locator("#colourbar .bar").count() == 1
    _assert_clean(page, report_dir)


def test_metric_maps_and_significance_show_their_values_on_their_own_scales(page, report_dir):
    from compare.report.pictures import colour_tables

    _open(page, report_dir / "plain" / "index.html")
    layers = _layers(report_dir, "plain")
    tables = {k: np.asarray(v) for k, v in colour_tables().items()}
    ranges = page.evaluate("() => lightgapViewer.state.meta.display.metric_ranges")
    _set(page, "#mode", "single")
    for name, (lo, hi, _why) in ranges.items():
        _set(page, "#layer-a", name)
        shown = _image(page)[..., :3].astype(int)
        t = (layers[name].astype(np.float16).astype(np.float64) - lo) / (hi - lo)
        expected = tables["magma"][np.rint(np.clip(t, 0, 1) * 255).astype(int)]
        assert np.mean(np.all(shown == expected, axis=-1)) > 0.99, name
    sig = layers["significance_gap_total"]
    _set(page, "#layer-a", "significance_gap_total")
    shown = _image(page)[..., :3].astype(int)
    assert np.array_equal(shown, tables["rdbu"][np.rint((0.5 + 0.5 * sig) * 255).astype(int)])
    legend = page.locator("#colourbar .classes")
    assert legend.count() == 1 and legend.locator(".class-swatch").count() == 3  # three classes, no continuous bar
    assert "Benjamini" in legend.text_content() and page.locator("#colourbar canvas").count() == 0
    _assert_clean(page, report_dir)


# --------------------------------------------------------------------------- handling


def test_wheel_zooms_at_the_cursor_drag_pans_and_fit_fills_the_panel(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    _set(page, "#mode", "single")
    box = _panel_box(page)
    w, h = _state(page, "meta")[0]["width"], _state(page, "meta")[0]["height"]
    s0 = page.evaluate("() => lightgapViewer.toScreen(0, 1, 0)[0] - lightgapViewer.toScreen(0, 0, 0)[0]")
    assert min(box["width"] / w, box["height"] / h) == pytest.approx(s0, rel=1e-6)  # fitted
    # whole CSS pixels: a wheel event's clientX/Y are integers
    cx, cy = round(box["x"] + box["width"] * 0.3) - box["x"], round(box["y"] + box["height"] * 0.6) - box["y"]
    before = page.evaluate(f"() => lightgapViewer.toImage(0, {cx}, {cy})")
    far = page.evaluate(f"() => lightgapViewer.toImage(0, {box['width'] * 0.9}, {box['height'] * 0.1})")
    page.mouse.move(box["x"] + cx, box["y"] + cy)
    page.mouse.wheel(0, -240)
    _settle(page)
    after = page.evaluate(f"() => lightgapViewer.toImage(0, {cx}, {cy})")
    assert after == pytest.approx(before, abs=1e-6)  # the point under the cursor stays there
    s1 = page.evaluate("() => lightgapViewer.toScreen(0, 1, 0)[0] - lightgapViewer.toScreen(0, 0, 0)[0]")
    assert s1 == pytest.approx(2 * s0, rel=1e-6)
    assert page.evaluate(f"() => lightgapViewer.toImage(0, {box['width'] * 0.9}, {box['height'] * 0.1})") != far
    # what the canvas shows under the cursor is the image pixel there
    img = _image(page)
    ix, iy = int(after[0]), int(after[1])
    assert _screen_pixel(page, cx, cy)[:3] == img[iy, ix, :3].tolist()
    # drag: the image moves with the pointer, and no pixel is pinned
    page.mouse.move(box["x"] + cx, box["y"] + cy)
    page.mouse.down()
    page.mouse.move(box["x"] + cx + 40, box["y"] + cy + 20, steps=4)
    page.mouse.up()
    _settle(page)
    moved = page.evaluate(f"() => lightgapViewer.toImage(0, {cx + 40}, {cy + 20})")
    assert moved == pytest.approx(before, abs=1e-6) and _state(page, "pinned") == [None]
    page.click("#fit")
    _settle(page)
    assert page.evaluate("() => lightgapViewer.toScreen(0, 1, 0)[0] - lightgapViewer.toScreen(0, 0, 0)[0]") == pytest.approx(s0)
    page.click("#one")
    _settle(page)
    assert page.evaluate("() => lightgapViewer.toScreen(0, 1, 0)[0] - lightgapViewer.toScreen(0, 0, 0)[0]") == pytest.approx(1)
    _assert_clean(page, report_dir)


def test_the_wipe_handle_is_dragged_on_the_image_and_a_click_pins_a_marked_pixel(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    box = _panel_box(page)
    w = _state(page, "meta")[0]["width"]
    hx = page.evaluate(f"() => lightgapViewer.toScreen(0, Math.round(0.5 * {w}), 0)[0]")
    page.mouse.move(box["x"] + hx, box["y"] + box["height"] / 2)
    page.mouse.down()
    target = page.evaluate(f"() => lightgapViewer.toScreen(0, {w} * 0.25, 0)[0]")
    page.mouse.move(box["x"] + target, box["y"] + box["height"] / 2, steps=5)
    page.mouse.up()
    _settle(page)
    assert _state(page, "wipe")[0] == pytest.approx(0.25, abs=0.02) and _state(page, "pinned") == [None]
    # a click pins the pixel under it; the marker is drawn around it
    sx, sy = page.evaluate("() => lightgapViewer.toScreen(0, 20.5, 8.5)")
    before = _screen_pixel(page, sx, sy)
    page.mouse.click(box["x"] + sx, box["y"] + sy)
    _settle(page)
    assert _state(page, "pinned") == [[20, 8]]
    assert page.locator("#pixel").text_content().startswith("pixel (20, 8) — pinned")
    corner = page.evaluate("() => lightgapViewer.toScreen(0, 20, 8)")
    ring = [_screen_pixel(page, corner[0] + dx, corner[1] - 1) for dx in range(1, 4)]
    assert any(p[0] > 200 and p[1] > 180 and p[2] < 80 for p in ring), ring  # yellow
    assert _screen_pixel(page, sx, sy) == before  # the pixel itself stays visible
    page.keyboard.press("Escape")
    _settle(page)
    assert _state(page, "pinned") == [None]
    _assert_clean(page, report_dir)


def test_keys_move_what_they_should(page, report_dir):
    _open(page, report_dir / "plain" / "index.html")
    keys = _state(page, "meta")[0]["keys"]
    page.keyboard.press("1")
    page.keyboard.press("Shift+3")
    _settle(page)
    assert _state(page, "a", "b") == [keys[0], keys[2]]
    _set(page, "#mode", "single")
    page.keyboard.press("2")
    _settle(page)
    assert _state(page, "a") == [keys[1]]
    shown = _image(page)
    page.keyboard.press("f")
    _settle(page)
    assert _state(page, "mode", "showB") == ["flip", True] and not np.array_equal(_image(page), shown)
    page.keyboard.press("f")
    _settle(page)
    assert np.array_equal(_image(page), shown)
    ev = _state(page, "exposure")[0]
    box = _panel_box(page)
    sx, sy = round(box["width"] * 0.3), round(box["height"] * 0.6)
    ix, iy = (int(v) for v in page.evaluate(f"() => lightgapViewer.toImage(0, {sx} + 0.5, {sy} + 0.5)"))
    value = _layers(report_dir, "plain")[keys[1]][iy, ix]

    def on_screen(exposure):  # what the canvas shows at (sx, sy), and what the display model says it should
        _settle(page)
        model = DisplayModel(exposure=exposure, tone_mapper=_state(page, "tonemap")[0])
        expected = np.rint(model.encode(value[None, None]) * 255)
        return np.asarray(_screen_pixel(page, sx, sy)[:3]), expected.astype(int).reshape(3)

    shown, expected = on_screen(ev)
    assert np.abs(shown - expected).max() <= 1
    page.keyboard.press("e")
    assert _state(page, "exposure")[0] == pytest.approx(ev + 0.5)
    brighter, expected = on_screen(ev + 0.5)
    assert np.abs(brighter - expected).max() <= 1 and brighter.sum() > shown.sum()
    # + zooms by 1.25 about the panel's centre, 0 fits again: the canvas shows the image pixel now under (sx, sy)
    centre = page.evaluate(f"() => lightgapViewer.toImage(0, {box['width'] / 2}, {box['height'] / 2})")
    scale = page.evaluate("() => lightgapViewer.toScreen(0, 1, 0)[0] - lightgapViewer.toScreen(0, 0, 0)[0]")
    page.keyboard.press("+")
    _settle(page)
    assert page.evaluate(f"() => lightgapViewer.toImage(0, {box['width'] / 2}, {box['height'] / 2})") == pytest.approx(centre)
    assert page.evaluate("() => lightgapViewer.toScreen(0, 1, 0)[0] - lightgapViewer.toScreen(0, 0, 0)[0]") == \
        pytest.approx(1.25 * scale)
    jx, jy = (int(v) for v in page.evaluate(f"() => lightgapViewer.toImage(0, {sx} + 0.5, {sy} + 0.5)"))
    assert (jx, jy) != (ix, iy)
    assert _screen_pixel(page, sx, sy)[:3] == _image(page)[jy, jx, :3].tolist()
    page.keyboard.press("0")
    _settle(page)
    assert page.evaluate("() => lightgapViewer.toScreen(0, 1, 0)[0] - lightgapViewer.toScreen(0, 0, 0)[0]") == pytest.approx(scale)
    page.keyboard.press("Shift+E")
    page.keyboard.press("Shift+E")
    assert _state(page, "exposure")[0] == pytest.approx(ev - 0.5)
    page.keyboard.press("g")
    _settle(page)
    assert page.locator(".panel canvas").count() == 4
    grid = _state(page, "meta")[0]["grid"]
    assert page.locator(".panel-label").all_text_contents()[2].startswith("total gap")
    assert len(grid) == 4
    page.keyboard.press("m")
    box = _panel_box(page, 1)
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    _settle(page)
    assert _state(page, "loupe") == [True]
    page.keyboard.press("?")
    assert page.locator("#help").is_visible()
    page.keyboard.press("Escape")
    assert not page.locator("#help").is_visible()
    page.keyboard.press("w")
    page.mouse.move(10, 10)
    page.mouse.wheel(0, 0)
    page.keyboard.press("r")
    _settle(page)
    assert _state(page, "mode")[0] == "wipe" and _state(page, "exposure")[0] == pytest.approx(ev)
    _assert_clean(page, report_dir)


def test_the_address_holds_the_view_and_a_reload_restores_it(page, report_dir):
    _open(page, report_dir / "hostile" / "index.html")
    stems = page.eval_on_selector("#point", "s => [...s.options].map(o => o.value)")
    _set(page, "#point", stems[1])
    page.wait_for_function(f"() => document.body.dataset.ready === {json.dumps(stems[1])}")
    _set(page, "#layer-a", "local_shadowed")
    _set(page, "#layer-b", "gap_indirect")
    _set(page, "#tonemap", "reinhard")
    _set(page, "#exposure", "1.3")
    box = _panel_box(page)
    page.mouse.move(box["x"] + box["width"] * 0.4, box["y"] + box["height"] * 0.5)
    page.mouse.wheel(0, -240)
    sx, sy = page.evaluate("() => lightgapViewer.toScreen(0, 5.5, 7.5)")
    page.mouse.click(box["x"] + sx, box["y"] + sy)
    _settle(page)
    page.wait_for_function("() => location.hash === lightgapViewer.hash()")
    keys = ["a", "b", "mode", "exposure", "tonemap", "pinned", "wipe"]
    before = _state(page, *keys) + [page.evaluate("() => lightgapViewer.state.meta.stem")]
    view = page.evaluate("() => lightgapViewer.state.view")
    shown = _image(page)
    page.reload()
    page.wait_for_selector("body[data-ready]", timeout=20000)
    _settle(page)
    after = _state(page, *keys) + [page.evaluate("() => lightgapViewer.state.meta.stem")]
    assert after == before and before[-1] == stems[1] and before[5] == [5, 7]
    again = page.evaluate("() => lightgapViewer.state.view")
    assert again["fit"] is False and again["s"] == pytest.approx(view["s"], rel=1e-4)
    assert again["cx"] == pytest.approx(view["cx"], abs=0.01) and again["cy"] == pytest.approx(view["cy"], abs=0.01)
    assert np.array_equal(_image(page), shown)
    assert page.locator("#pixel").text_content().startswith("pixel (5, 7) — pinned")
    _assert_clean(page, report_dir)


# --------------------------------------------------------------------------- exact values, words


def _inspector_rows(page):
    return page.evaluate("""() => Object.fromEntries([...document.querySelectorAll('#inspector tbody tr[data-layer]')].map(
        r => [r.dataset.layer, {values: JSON.parse(r.dataset.values), stderr: r.dataset.stderr ? JSON.parse(r.dataset.stderr) : null,
                                aliases: r.dataset.aliases ? r.dataset.aliases.split(',') : [], approx: r.dataset.approx === '1',
                                text: r.cells[1].textContent, help: r.cells[0].title}]))""")


def _inspect(page, x, y, exact):
    page.evaluate(f"() => lightgapViewer.inspect({x}, {y})")
    page.evaluate("() => lightgapViewer.loadAll()")
    page.evaluate(f"() => lightgapViewer.inspect({x}, {y})")
    page.wait_for_function(f"""() => document.getElementById('pixel').textContent.startsWith('pixel ({x}, {y})')
        && !document.querySelector('#inspector').textContent.includes('loading')
        && document.querySelector('#inspector tbody').dataset.exact === {json.dumps("1" if exact else "0")}""")
    return _inspector_rows(page)


def _assert_exact(rows, layers, x, y):
    """Every layer's row holds the EXR's values at (x, y) bit for bit, and prints them as float32 reads them back."""
    shown = set(rows) | {a for r in rows.values() for a in r["aliases"]}
    assert shown == set(layers)  # every layer, each duplicate on its original's row
    for name, r in rows.items():
        expected = np.atleast_1d(layers[name][y, x])
        got = np.asarray(r["values"], dtype=expected.dtype)
        assert np.array_equal(got.view(np.uint8), expected.view(np.uint8)), name  # the stored values themselves
        assert not r["approx"], name
        for alias in r["aliases"]:
            assert np.array_equal(np.atleast_1d(layers[alias][y, x]).view(np.uint8), expected.view(np.uint8))
        if expected.dtype == np.float32:
            text = [float(t) for t in r["text"].split(",")]
            assert np.array_equal(np.asarray(text, np.float32).view(np.uint32), expected.view(np.uint32)), name
        assert r["help"].strip(), name
    assert np.array_equal(np.asarray(rows["global"]["stderr"], np.float32), layers["stderr_global"][y, x])


def test_pixel_inspector_shows_the_display_copy_marked_then_the_exr_values_exactly(page, report_dir):
    """From file:// the inspector first shows the display copies (half floats, marked ≈; standard errors and
    integer layers exact), then, once the user opens the point's EXR, its float32 values bit for bit."""
    from compare.report.payload import combine_like_the_viewer

    _open(page, report_dir / "plain" / "index.html")
    layers = _layers(report_dir, "plain")
    entries = {e["name"]: e for e in page.evaluate("() => lightgapViewer.state.meta.layers")}
    halves = {n: a.astype(np.float16).astype(np.float32) if a.dtype == np.float32 else a for n, a in layers.items()}
    assert "Open plain.exr" in page.locator("#exact-status").text_content()
    for x, y in ((16, 10), (3, 20)):
        rows = _inspect(page, x, y, exact=False)
        for name, r in rows.items():
            e, expected = entries[name], np.atleast_1d(layers[name][y, x])
            got = np.asarray(r["values"], dtype=np.float64)
            if e["form"] == "derived":  # the viewer's sum over its terms' display copies, as the pipeline sums
                want = np.atleast_1d(combine_like_the_viewer([tuple(t) for t in e["terms"]], halves)[y, x])
                assert r["approx"] and np.array_equal(got.astype(np.float32), want), name
            elif e.get("dtype") == "f16":
                assert r["approx"] and r["text"].startswith("≈"), name
                assert np.array_equal(got.astype(np.float16), expected.astype(np.float16)), name
            else:  # standard errors (float32 as stored), significance (−1/0/+1), object ids: exact already
                assert not r["approx"] and np.array_equal(got.astype(expected.dtype), expected), name
    page.set_input_files("#exr-file", str(report_dir / "plain" / "plain.exr"))
    page.wait_for_function("() => document.querySelector('#inspector tbody').dataset.exact === '1'")
    assert "float32 values of record, read from plain.exr" in page.locator("#exact-status").text_content()
    for x, y in ((16, 10), (3, 20), (31, 0), (0, 23)):
        _assert_exact(_inspect(page, x, y, exact=True), layers, x, y)
    _assert_clean(page, report_dir)


@pytest.mark.parametrize("compression", ["zips", "none", "piz"])
def test_the_inspector_reads_the_exr_rewritten_uncompressed_or_one_scanline_a_chunk_and_names_what_it_cannot(
        page, report_dir, tmp_path, compression):
    from compare.exr import write_exr

    layers, attributes = read_exr(report_dir / "plain" / "plain.exr")
    path = tmp_path / "plain.exr"
    write_exr(path, layers, attributes, compression=compression)
    _open(page, report_dir / "plain" / "index.html")
    page.set_input_files("#exr-file", str(path))
    if compression == "piz":
        page.wait_for_function("() => document.getElementById('exact-status').classList.contains('error')")
        assert "plain.exr: PIZ compression; lightgap writes ZIP" in page.locator("#exact-status").text_content()
        return
    for x, y in ((16, 10), (31, 23)):
        _assert_exact(_inspect(page, x, y, exact=True), layers, x, y)
    _assert_clean(page, report_dir)


def test_an_exr_that_is_not_the_points_result_is_refused_by_name(page, report_dir):
    _open(page, report_dir / "hostile" / "index.html")
    page.set_input_files("#exr-file", str(report_dir / "plain" / "plain.exr"))
    page.wait_for_function("() => document.getElementById('exact-status').classList.contains('error')")
    text = page.locator("#exact-status").text_content()
    assert text.startswith("plain.exr ") and "not of " in text, text
    _inspect(page, 2, 2, exact=False)  # the display copy, still marked
    (report_dir / "bogus.exr").write_bytes(b"not an EXR at all")
    page.set_input_files("#exr-file", str(report_dir / "bogus.exr"))
    page.wait_for_function("() => document.getElementById('exact-status').textContent.includes('not an OpenEXR file')")
    _assert_clean(page, report_dir)


@contextlib.contextmanager
def _served(page, folder, ranges):
    """``folder`` over http on 127.0.0.1, with "Range: bytes=a-b" answered 206 for EXR files (each range recorded);
    the page may reach that origin and nothing else. Yields the origin's URL."""
    import functools
    import re
    import threading
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    class Ranged(SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

        def do_GET(self):
            m = re.fullmatch(r"bytes=(\d+)-(\d+)", self.headers.get("Range", ""))
            path = self.translate_path(self.path)
            if not m or not path.endswith(".exr") or not os.path.isfile(path):
                return super().do_GET()
            data = open(path, "rb").read()
            a, b = int(m.group(1)), min(int(m.group(2)), len(data) - 1)
            ranges.append((a, b))
            self.send_response(206)
            self.send_header("Content-Range", f"bytes {a}-{b}/{len(data)}")
            self.send_header("Content-Length", str(b - a + 1))
            self.end_headers()
            self.wfile.write(data[a:b + 1])

    server = ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Ranged, directory=str(folder)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    origin = f"http://127.0.0.1:{server.server_address[1]}/"
    page.blocked_elsewhere = []
    page.unroute("**/*")  # the fixture lets file:// through only: here the page's own origin, and nothing else
    page.route("**/*", lambda r: r.continue_() if r.request.url.startswith(origin) else (
        page.blocked_elsewhere.append(r.request.url), r.abort()))
    try:
        yield origin
    finally:
        server.shutdown()
        server.server_close()


def test_served_over_http_the_inspector_reads_only_the_chunk_of_the_inspected_pixel(page, report_dir):
    """Over http the inspector fetches the EXR itself, with Range requests: the header, then the one ZIP chunk
    (16 scanlines) that holds the pixel, and shows its float32 values bit for bit."""
    ranges: list[tuple[int, int]] = []
    with _served(page, report_dir, ranges) as origin:
        page.goto(origin + "plain/index.html")
        page.wait_for_selector("body[data-ready]", timeout=20000)
        layers = _layers(report_dir, "plain")
        for x, y in ((16, 10), (31, 23)):
            _assert_exact(_inspect(page, x, y, exact=True), layers, x, y)
        assert "read from plain.exr" in page.locator("#exact-status").text_content()
        assert page.locator("#exact-open").is_hidden()
    data = (report_dir / "plain" / "plain.exr").read_bytes()
    header, chunks = ranges[0], ranges[1:]  # the header, then one range a pixel: its chunk's, and no more
    assert header[0] == 0 and len(chunks) == 2, ranges
    # each range starts at a chunk (its first scanline, 0 and 16, then its size) and ends where the next starts
    assert [int.from_bytes(data[a:a + 4], "little") for a, _ in chunks] == [0, 16], ranges
    assert [a + 8 + int.from_bytes(data[a + 4:a + 8], "little") - 1 for a, _ in chunks] == [b for _, b in chunks]
    assert chunks[0][1] + 1 == chunks[1][0] and chunks[1][1] == len(data) - 1
    log = page.log
    assert log.errors == [] and page.blocked_elsewhere == [] and log.dialogs == []
    assert all(u.startswith(origin) for u in log.requests), log.requests


def test_served_without_its_exr_the_inspector_says_so_once_and_takes_the_file_instead(page, report_dir, tmp_path):
    import shutil

    shutil.copytree(report_dir / "plain", tmp_path / "plain")
    shutil.copy(report_dir / VIEWER_SCRIPT, tmp_path / VIEWER_SCRIPT)
    (tmp_path / "plain" / "plain.exr").unlink()
    with _served(page, tmp_path, []) as origin:
        page.goto(origin + "plain/index.html")
        page.wait_for_selector("body[data-ready]", timeout=20000)
        page.evaluate("() => lightgapViewer.inspect(3, 4)")
        page.wait_for_function("() => document.getElementById('exact-status').classList.contains('error')")
        text = page.locator("#exact-status").text_content()
        assert "plain.exr could not be read" in text and "404" in text, text
        for x in range(5, 9):  # asked for once, not at every pixel
            _inspect(page, x, 4, exact=False)
        assert sum(u.endswith("plain.exr") for u in page.log.requests) == 1, page.log.requests
        assert page.locator("#exact-open").is_visible()
        page.set_input_files("#exr-file", str(report_dir / "plain" / "plain.exr"))
        _assert_exact(_inspect(page, 8, 4, exact=True), _layers(report_dir, "plain"), 8, 4)
    assert page.log.errors == [] and page.blocked_elsewhere == []


def test_every_metric_and_layer_shown_has_an_explanation(page, report_dir):
    _open(page, report_dir / "hostile" / "index.html")
    rows = page.locator("section.point:not([hidden]) table.metrics tbody tr")
    assert rows.count() > 30
    texts = rows.evaluate_all("rs => rs.map(r => [r.querySelector('.metric-title').textContent, r.querySelector('.explain').textContent])")
    assert all(t.strip() and h.strip() and "no registry entry" not in h for t, h in texts), texts
    assert len({t for t, _ in texts}) == len(texts)  # no two rows with the same label
    buttons = page.locator("#layer-picker button")
    helps = buttons.evaluate_all("bs => bs.map(b => [b.dataset.layer, b.dataset.help, b.textContent])")
    assert helps and all(h.strip() and t.strip() for _, h, t in helps)
    names = [n for n, _, _ in helps]
    assert len(names) == len(set(names)) and "bounce1" not in names  # bounce 1 is Mitsuba's direct light: once
    options = page.locator("#layer-a option").evaluate_all("os => os.map(o => o.title)")
    assert all(t.strip() for t in options)
    groups = page.locator("#layer-picker legend").all_text_contents()
    assert groups[:3] == ["local", "reference", "gaps"] and "AOVs" in groups
    _assert_clean(page, report_dir)


def test_switching_sweep_points_shows_the_last_one_asked_for(page, report_dir):
    """Layers are loaded asynchronously: switching points quickly must end on the last point chosen."""
    _open(page, report_dir / "hostile" / "index.html")
    stems = page.eval_on_selector("#point", "s => [...s.options].map(o => o.value)")
    assert len(stems) == 2
    first = _image(page)
    for stem in (stems[1], stems[0], stems[1]):
        page.eval_on_selector("#point", "(el, v) => { el.value = v; el.dispatchEvent(new Event('change')); }", stem)
    page.wait_for_function(f"() => document.body.dataset.ready === {json.dumps(stems[1])}")
    page.wait_for_timeout(200)
    assert page.evaluate("() => document.body.dataset.ready") == stems[1]
    assert not np.array_equal(first, _image(page))  # k_diffuse 0.2 → 0.7: the other picture
    assert page.locator("section.headline:not([hidden])").get_attribute("data-stem") == stems[1]
    assert page.evaluate("() => document.body.dataset.error") is None
    _assert_clean(page, report_dir)


def test_error_views_keep_the_twelve_last_used_and_a_view_computed_again_is_the_same(page, report_dir):
    """The viewer keeps its error maps (and luminances) for the 12 views last used: memory stays bounded however
    many layer pairs are looked at, a view in use stays cached, and one computed again shows the same pixels."""
    _open(page, report_dir / "plain" / "index.html")
    first = {"a": "local", "b": "global", "mode": "abs"}
    page.evaluate(f"() => lightgapViewer.set({json.dumps(first)})")
    shown = _image(page)
    key = page.evaluate("() => Object.keys(lightgapViewer.state.cache).find(k => k.endsWith('|E|abs|local|global'))")
    assert key
    views = page.evaluate("""() => { const s = lightgapViewer.state, names = s.point.names().filter(
        n => s.point.entries[n].kind === 'radiance' && s.point.entries[n].form !== 'alias' && n !== 'global');
        return names.flatMap(a => ['sq', 'relabs', 'relsq', 'diff'].map(m => ({a: a, b: 'global', mode: m}))); }""")
    assert len(views) > 24

    def show(views_, touch):
        return page.evaluate("""async ([views, first, touch, key]) => { const v = lightgapViewer, sizes = [], kept = [];
            for (const w of views) { await v.set(w); sizes.push(Object.keys(v.state.cache).length);
              kept.push(key in v.state.cache); if (touch) await v.set(first); }
            return [Math.max(...sizes), kept.every(k => k)]; }""", [views_, first, touch, key])

    largest, kept = show(views[:16], True)  # the first view shown between the others: used last, never dropped
    assert largest <= 12 and kept
    largest, _ = show(views[16:], False)  # not shown while 12 others are: dropped
    assert largest <= 12 and page.evaluate(f"() => !({json.dumps(key)} in lightgapViewer.state.cache)")
    page.evaluate(f"() => lightgapViewer.set({json.dumps(first)})")
    assert np.array_equal(_image(page), shown)
    _assert_clean(page, report_dir)
