"""The report's layout in real Chromium at 1400×900 and on a 390×844 phone: screenshots, the finding in the first
viewport, no horizontal overflow, the index's header row and scene column that stay in view.

The screenshots go to ``$LIGHTGAP_SCREENSHOTS`` when it is set (a folder), else to the test's temporary folder.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

VIEWPORTS = {"desktop": (1400, 900), "phone": (390, 844)}


@pytest.fixture(scope="module")
def shots(tmp_path_factory) -> Path:
    folder = Path(os.environ.get("LIGHTGAP_SCREENSHOTS") or tmp_path_factory.mktemp("screenshots"))
    folder.mkdir(parents=True, exist_ok=True)
    return folder


@pytest.fixture(scope="module")
def long_index(report_dir, tmp_path_factory) -> Path:
    """A copy of the report whose index lists every point 15 times (a table taller than a screen)."""
    from compare.report import write_index

    out = tmp_path_factory.mktemp("long") / "out"
    shutil.copytree(report_dir, out)
    doc = json.loads((out / "metrics.json").read_text())
    rows = []
    for i in range(15):
        for s in doc["scenes"]:
            rows.append({"scene": s["scene"], "label": f"{s['label']} #{i}", "stem": s["stem"], "source": s["source"],
                         "description": s["description"], "status": "ok", "metrics": s["metrics"],
                         "page": f"{s['scene']}/index.html#{s['stem']}",
                         "thumb_global": f"{s['scene']}/thumbs/{s['stem']}/global.png",
                         "thumb_local": f"{s['scene']}/thumbs/{s['stem']}/local.png", "render_seconds": 1.0,
                         "resolution": [32, 24], "cached": False, "kept": False})
    write_index(out, rows, settings={"quality": "preview"})
    return out / "index.html"


def _context(browser, size):
    w, h = VIEWPORTS[size]
    return browser.new_context(viewport={"width": w, "height": h}, device_scale_factor=1,
                               is_mobile=size == "phone", has_touch=size == "phone")


def _no_overflow(page):
    sw, iw = page.evaluate("() => [document.documentElement.scrollWidth, innerWidth]")
    assert sw <= iw, (sw, iw)


@pytest.mark.parametrize("size", list(VIEWPORTS))
@pytest.mark.parametrize("scene", ["plain", "hostile"])
def test_scene_pages_show_their_finding_first_and_fit_the_screen(browser, report_dir, shots, size, scene):
    ctx = _context(browser, size)
    page = ctx.new_page()
    page.goto((report_dir / scene / "index.html").as_uri())
    page.wait_for_selector("body[data-ready]", timeout=20000)
    page.wait_for_timeout(100)
    path = shots / f"scene-{scene}-{size}.png"
    page.screenshot(path=str(path))
    assert path.stat().st_size > 10000
    card = page.locator("section.headline:not([hidden])").bounding_box()
    height = page.evaluate("() => innerHeight")
    assert card["y"] >= 0 and card["y"] + card["height"] <= height, (card, height)  # inside the first viewport
    _no_overflow(page)
    # the charts and the tables scale or scroll inside their own boxes
    widths = page.evaluate("""() => [...document.querySelectorAll('section.point:not([hidden]) svg.chart, .table-wrap')]
        .map(e => e.getBoundingClientRect().right)""")
    assert widths and max(widths) <= page.evaluate("() => innerWidth") + 0.5
    canvas = page.locator(".panel canvas").first.bounding_box()
    assert canvas["x"] >= 0 and canvas["x"] + canvas["width"] <= page.evaluate("() => innerWidth")
    ctx.close()


@pytest.mark.parametrize("size", list(VIEWPORTS))
def test_the_index_keeps_its_header_row_and_scene_column_in_view(browser, long_index, shots, size):
    ctx = _context(browser, size)
    page = ctx.new_page()
    page.goto(long_index.as_uri())
    page.wait_for_load_state("load")
    page.screenshot(path=str(shots / f"index-{size}.png"))
    _no_overflow(page)
    wrap = page.locator("#index-wrap")
    assert wrap.evaluate("w => w.scrollHeight > w.clientHeight")  # the table is taller than its box
    # scroll the page to the bottom and the table down and right
    page.evaluate("() => { window.scrollTo(0, document.body.scrollHeight); const w = document.getElementById('index-wrap');"
                  " w.scrollTop = w.scrollHeight; w.scrollLeft = w.scrollWidth; }")
    page.wait_for_timeout(100)
    page.screenshot(path=str(shots / f"index-{size}-scrolled.png"))
    head = page.locator("#scenes thead th").first.bounding_box()
    height = page.evaluate("() => innerHeight")
    assert 0 <= head["y"] and head["y"] + head["height"] <= height, head
    # what is seen there is the header row (scrolled right as far as it goes), not a body row under it
    assert page.evaluate("""() => { const w = document.getElementById('index-wrap').getBoundingClientRect(),
        h = document.querySelector('#scenes thead th').getBoundingClientRect();
        const at = document.elementFromPoint(w.right - 24, h.top + h.height / 2);
        return !!at && !!at.closest('thead'); }""")
    # the scene column stays at the left edge of the table's box while the rest scrolls under it
    cell = page.locator("#scenes tbody tr").last.locator("td").first.bounding_box()
    box = wrap.bounding_box()
    assert abs(cell["x"] - box["x"]) <= 2, (cell, box)
    assert page.evaluate("() => document.getElementById('index-wrap').scrollLeft") > 0 or size == "desktop"
    ctx.close()
