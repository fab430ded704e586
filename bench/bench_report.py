"""Benchmark of the report's viewer in Chromium: redraw time of a slider move at one megapixel, time to interactive.

Run as ``python bench/bench_report.py [--size 1024] [--moves 30] [--report reports/latest]``.

What is measured, in Debian's headless Chromium (``/usr/bin/chromium``, ``--disable-gpu``, the report tests'
flags), from ``file://``:

- A scene page written by :func:`compare.report.write_scene_page` for a synthetic ``SIZE``×``SIZE`` scene point
  (the pipeline's layers: local images, reference means and standard errors, bounces, gaps, significance,
  metric maps, AOVs; smooth images with noise, as rendered).
- Redraw of one slider move (median and 90th percentile of ``--moves`` moves, each to a new value, so every
  move rebuilds its lookup table): the exposure slider with the global image shown alone (a 1-megapixel
  radiance layer: table, per-pixel lookup, upload, drawing to the screen canvas), the same in the wipe
  local | global (two layers), the wipe slider, and the scale slider on the total gap.  Each time is from the
  input event to the drawn canvas read back (a one-pixel read forces the software rasteriser to finish).
  The latency of a move is timed too: from the input event to the end of the next animation frame, in which
  the viewer draws (it includes the wait for that frame, up to one 60 Hz interval).
- Time to interactive: navigation start → the first picture drawn (``body[data-ready]``), for the synthetic page
  and, with ``--report``, for every scene page of a batch's report.
- Beside each wall time, the CPU time of the page's main thread (DevTools' ``ThreadTime``): on a machine shared
  with other work (the load average is printed first) the wall times include the wait for a CPU; the CPU time
  says what the page itself costs.
- The report's size on disk per kind of file (with ``--report``): the report (pages, the viewer's script, its
  display data, thumbnails) and, beside it, the batch's results (EXR, JSON, CSV), from which the inspector reads
  the exact values.

The drawing path is printed: the viewer draws with typed-array loops over 65 536-entry lookup tables on the
main thread (2D canvas); it does not use WebGL.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
        "--disable-sync"]


def synthetic_result(size: int, passes: int = 4, seed: int = 0):
    """A SceneResult of ``size``² pixels with the layers the pipeline writes (float32, noisy where a reference is)."""
    from compare.comparison.result import SceneResult
    from compare.metrics.components import COMPONENTS, combine

    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / size
    base = np.stack([0.8 * x + 0.2, 0.6 * y + 0.1, 0.5 * (1 - x) + 0.2], axis=-1)
    local = (base * (1 + 0.5 * np.sin(8 * x))[..., None]).astype(np.float32)
    shadow = np.where((x - 0.5) ** 2 + (y - 0.6) ** 2 < 0.04, 0.2, 1.0)[..., None]
    local_shadowed = (local * shadow).astype(np.float32)

    def noisy(img, sigma):
        p = img[None] * (1 + sigma * rng.standard_normal((passes, *img.shape)))
        return p.mean(axis=0).astype(np.float32), (p.std(axis=0, ddof=1) / np.sqrt(passes)).astype(np.float32)

    direct, se_direct = noisy(local_shadowed * 1.02, 0.05)
    glob, se_global = noisy(local_shadowed * 1.02 + 0.3 * base, 0.08)
    layers = {"local": local, "local_gouraud": local * np.float32(0.98), "local_flat": local * np.float32(0.95),
              "local_shadowed": local_shadowed, "direct": direct, "global": glob, "bounce1": direct.copy(),
              "bounce2": (glob - direct).astype(np.float32), "stderr_direct": se_direct, "stderr_global": se_global,
              "stderr_bounce1": se_direct.copy(), "stderr_bounce2": se_global.copy(),
              "stderr_gap_indirect": se_global.copy()}
    for spec in COMPONENTS.values():
        if spec.layer and all(n in layers for n, _ in spec.terms):
            values = {n: layers[n].astype(np.float64) for n, _ in spec.terms}
            layers[spec.layer] = combine(spec.terms, values).astype(np.float32)
    y_gap = layers["gap_total"] @ np.array([0.2126, 0.7152, 0.0722])
    layers["significance_gap_total"] = np.where(np.abs(y_gap) > 0.05, np.sign(y_gap), 0).astype(np.float32)
    layers["map_flip_hdr"] = np.clip(np.abs(y_gap), 0, 1).astype(np.float32)
    layers["depth"] = (2 + y).astype(np.float32)
    layers["object_id"] = ((x > 0.5).astype(np.uint32) + 1 + (y > 0.5).astype(np.uint32))
    layers["normal"] = np.stack([x - 0.5, y - 0.5, np.ones_like(x)], axis=-1).astype(np.float32)
    est = {"value": 0.2, "ci_low": 0.19, "ci_high": 0.21, "relmse_share": 1.0}
    metrics = {"gap.total": est, "gap.shadowing": {**est, "value": -0.05, "ci_low": -0.06, "ci_high": -0.04,
                                                   "relmse_share": 0.2},
               "gap.light_shape": {**est, "value": 0.001, "ci_low": -0.002, "ci_high": 0.004, "relmse_share": 0.01},
               "gap.indirect": {**est, "value": 0.249, "ci_low": 0.24, "ci_high": 0.26, "relmse_share": 0.79}}
    return SceneResult("bench", "", layers, metrics=metrics)


def write_page(folder: Path, size: int) -> Path:
    from compare.report import write_scene_page

    entry = SimpleNamespace(stem="bench", label="", source="synthetic", description=f"a synthetic {size}² point",
                            sweep=None)
    return write_scene_page(folder, "bench", [(entry, synthetic_result(size))])


MOVE = """async ([selector, value, value2, layerA, mode]) => {
  const v = lightgapViewer, s = v.state;
  if (layerA && (s.a !== layerA || s.mode !== mode)) { await v.set({a: layerA, mode: mode}); }
  const el = document.querySelector(selector), p = s.panels[0];
  const copy = document.createElement('canvas'); copy.width = copy.height = 1;
  const flush = () => { copy.getContext('2d').drawImage(p.canvas, 0, 0, 1, 1, 0, 0, 1, 1);
                        copy.getContext('2d').getImageData(0, 0, 1, 1); };
  // the redraw: input event, draw, the canvas read back
  const t0 = performance.now();
  el.value = value; el.dispatchEvent(new Event('input', {bubbles: true}));
  v.draw(); flush();
  const drawn = performance.now() - t0;
  // the latency: input event → the viewer's own animation-frame draw done (another new value: nothing cached)
  await new Promise(r => requestAnimationFrame(() => r()));
  const t1 = performance.now();
  el.value = value2; el.dispatchEvent(new Event('input', {bubbles: true}));
  await new Promise(r => requestAnimationFrame(() => { flush(); r(); }));
  return [drawn, performance.now() - t1];
}"""


def time_moves(page, selector: str, values: list[str], layer: str, mode: str) -> tuple[list[float], list[float]]:
    drawn, framed = [], []
    for v, v2 in zip(values[::2], values[1::2], strict=False):
        d, f = page.evaluate(MOVE, [selector, v, v2, layer, mode])
        drawn.append(d)
        framed.append(f)
    return drawn, framed


def _thread_ms(cdp) -> float:
    """CPU time of the page's main thread so far (ms): what a busy machine's waiting does not inflate."""
    return 1000 * next(m["value"] for m in cdp.send("Performance.getMetrics")["metrics"] if m["name"] == "ThreadTime")


def interactive_ms(browser, path: Path, viewport=(1400, 900)) -> tuple[float, float]:
    """(navigation start → the first picture drawn, the main thread's CPU time meanwhile), in ms."""
    page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
    cdp = page.context.new_cdp_session(page)
    cdp.send("Performance.enable", {"timeDomain": "threadTicks"})
    page.goto("about:blank")
    cpu0 = _thread_ms(cdp)
    page.goto(path.as_uri())
    page.wait_for_selector("body[data-ready]", timeout=60000)
    ms, cpu = page.evaluate("() => window.lightgapReadyMs"), _thread_ms(cdp) - cpu0
    page.close()
    return float(ms), cpu


#: The batch's results beside its report: the EXR files (the values of record, which the inspector reads), the
#: JSON of every point and of the batch, the CSV; everything else is the report (pages, script, data, thumbnails).
RESULTS = {".exr": "EXR", ".json": "JSON", ".csv": "CSV"}


def sizes(report: Path) -> dict[str, dict[str, int]]:
    """Bytes on disk per kind of file, split into the report and the results beside it."""
    out: dict[str, dict[str, int]] = {"report": {}, "results": {}}
    for p in report.rglob("*"):
        if p.is_file():
            if p.suffix in RESULTS:
                part, kind = "results", RESULTS[p.suffix]
            else:
                part = "report"
                kind = {".js": "viewer data (.js)" if p.parent.name == "data" else "viewer script (.js)",
                        ".png": "thumbnails (.png)", ".html": "pages (.html)"}.get(p.suffix, "other")
            out[part][kind] = out[part].get(kind, 0) + p.stat().st_size
    return out


def _stats(xs: list[float]) -> str:
    q = sorted(xs)
    return (f"median {statistics.median(q):6.1f} ms  p90 {q[int(0.9 * (len(q) - 1))]:6.1f} ms  min {q[0]:6.1f} ms  "
            f"(n = {len(q)})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024, help="side of the synthetic image (default 1024: 1 MP)")
    ap.add_argument("--moves", type=int, default=30, help="slider moves per measurement (≥ 20)")
    ap.add_argument("--report", type=Path, help="a batch's report folder: time every scene page, sum its sizes")
    args = ap.parse_args()
    from playwright.sync_api import sync_playwright

    load = os.getloadavg()
    print(f"{os.cpu_count()} CPUs, load average {load[0]:.1f} (wall times grow with it; CPU times much less)")

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        page_path = write_page(Path(tmp), args.size)
        print(f"synthetic {args.size}×{args.size} page written in {time.perf_counter() - t0:.1f} s: "
              f"{sum(p.stat().st_size for p in Path(tmp).rglob('*') if p.is_file()) / 1e6:.1f} MB")
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path="/usr/bin/chromium", args=ARGS)
            print(f"Chromium {browser.version}; drawing: typed-array loops over 65 536-entry lookup tables on the "
                  "main thread, 2D canvas (no WebGL)")
            ready = [interactive_ms(browser, page_path) for _ in range(3)]
            print(f"time to interactive, {args.size}² page: {', '.join(f'{r:.0f}' for r, _ in ready)} ms "
                  f"(main thread's CPU time {', '.join(f'{c:.0f}' for _, c in ready)} ms)")
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            cdp = page.context.new_cdp_session(page)
            cdp.send("Performance.enable", {"timeDomain": "threadTicks"})
            page.goto(page_path.as_uri())
            page.wait_for_selector("body[data-ready]", timeout=60000)
            n = max(20, args.moves)
            m = 2 * n  # two new values per move: one for the redraw, one for the latency
            exposures = [f"{-8 + 0.1 * i:.1f}" for i in range(m)]
            cases = [("exposure, global alone", "#exposure", exposures, "global", "single"),
                     ("exposure, wipe local | global", "#exposure", exposures, "local", "wipe"),
                     ("wipe slider", "#wipe", [str(10 + 12 * i) for i in range(m)], "local", "wipe"),
                     ("scale, total gap", "#scale", [str(-8 + 0.5 * (i % 32)) for i in range(m)], "gap_total",
                      "single")]
            for name, sel, values, layer, mode in cases:
                page.evaluate(MOVE, [sel, "0", "0.05", layer, mode])  # warm up: layers loaded, code compiled
                cpu0 = _thread_ms(cdp)
                drawn, framed = time_moves(page, sel, values, layer, mode)
                cpu = (_thread_ms(cdp) - cpu0) / (2 * len(drawn))
                print(f"{name:30s} redraw {_stats(drawn)}; main thread's CPU time {cpu:.1f} ms a move (mean)")
                print(f"{'':30s} input → next frame drawn {_stats(framed)}")
            page.close()
            if args.report:
                times, cpus = {}, {}
                for scene_page in sorted(args.report.glob("*/index.html")):
                    times[scene_page.parent.name], cpus[scene_page.parent.name] = interactive_ms(browser, scene_page)
                print("time to interactive per scene page (ms): "
                      + ", ".join(f"{k} {v:.0f}" for k, v in times.items()))
                print(f"  max {max(times.values()):.0f} ms, median {statistics.median(times.values()):.0f} ms; "
                      f"main thread's CPU time max {max(cpus.values()):.0f} ms, "
                      f"median {statistics.median(cpus.values()):.0f} ms")
            browser.close()
    if args.report:
        for part, s in sizes(args.report).items():
            print(f"{part}: " + ", ".join(f"{k} {v / 1e6:.2f} MB" for k, v in sorted(s.items(), key=lambda kv: -kv[1]))
                  + f"; total {sum(s.values()) / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
