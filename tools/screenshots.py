"""Screenshots of a generated report for the README: the index and one scene page.

Usage: python tools/screenshots.py [REPORT_DIR] [SCENE]   (defaults: reports/latest cornell)
Writes docs/report-index.png and docs/report-scene.png, using Debian's chromium (never a downloaded browser).
"""

import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync"]


def main(report: Path, scene: str, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
        page = browser.new_page(viewport={"width": 1400, "height": 1000}, device_scale_factor=1)
        page.goto((report / "index.html").resolve().as_uri())
        page.wait_for_load_state("load")  # the thumbnails too
        page.screenshot(path=str(out / "report-index.png"), full_page=False)
        page.goto((report / scene / "index.html").resolve().as_uri())
        page.wait_for_selector("body[data-ready]", timeout=60000)  # the viewer's first picture drawn
        page.wait_for_timeout(200)
        page.screenshot(path=str(out / "report-scene.png"), full_page=False)
        browser.close()


if __name__ == "__main__":
    report = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("reports/latest")
    scene = sys.argv[2] if len(sys.argv) > 2 else "cornell"
    main(report, scene, Path(__file__).resolve().parents[1] / "docs")
