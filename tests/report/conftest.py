"""A batch rendered with the fake renderers, and headless Chromium (Debian's), for the report tests."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

BATCH_TESTS = Path(__file__).resolve().parents[1] / "batch"
if str(BATCH_TESTS) not in sys.path:
    sys.path.insert(0, str(BATCH_TESTS))

CHROMIUM = Path("/usr/bin/chromium")
XSS = "<script>alert(1)</script>"


@pytest.fixture(scope="session")
def report_dir(tmp_path_factory):
    """A batch of two scenes (one swept, with script tags in its texts) and its report."""
    from batch_helpers import FAKE, tiny_scene, write_scene

    from compare.batch import run_batch

    tmp = tmp_path_factory.mktemp("report")
    d = tiny_scene("hostile")
    d["description"] = f'{XSS} & "quotes" \'single\' </script><img src=x onerror=alert(2)>'
    d["sweep"] = {"key": "materials.red.k_diffuse", "values": [0.2, 0.7], "labels": [XSS, "</script>bright"]}
    write_scene(tmp / "scenes" / "hostile.toml", d)
    write_scene(tmp / "scenes" / "plain.toml", tiny_scene("plain"))
    out = tmp / "out"
    summary = run_batch([tmp / "scenes"], out=out, backend=FAKE)
    assert summary.ok, [o.reason for o in summary.of("failed")]
    return out


@pytest.fixture(scope="session")
def browser():
    if not CHROMIUM.exists():
        # only in a reduced run (LIGHTGAP_ALLOW_MISSING=chromium): otherwise tests/conftest.py stops the session
        pytest.skip("headless browser tests need Debian's chromium at /usr/bin/chromium (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), args=[
            "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
            "--disable-sync"])
        yield b
        b.close()


class PageLog:
    """Everything a page did that a test may forbid: console errors, page errors, requests, dialogs."""

    def __init__(self, page):
        self.console, self.errors, self.requests, self.dialogs, self.blocked = [], [], [], [], []
        page.on("console", lambda m: self.console.append((m.type, m.text)))
        page.on("pageerror", lambda e: self.errors.append(str(e)))
        page.on("request", lambda r: self.requests.append(r.url))
        page.on("dialog", self._dialog)

        def route(r):
            if r.request.url.startswith(("file://", "data:")):
                r.continue_()
            else:
                self.blocked.append(r.request.url)
                r.abort()

        page.route("**/*", route)

    def _dialog(self, d):
        self.dialogs.append(d.message)
        d.dismiss()


@pytest.fixture
def page(browser):
    ctx = browser.new_context(viewport={"width": 1400, "height": 1000})
    pg = ctx.new_page()
    pg.log = PageLog(pg)
    yield pg
    ctx.close()
