"""Batch overhead and the cost of a cached rerun, on the default batch (a script that prints a table).

Runs ``lightgap run`` (every scene in ``scenes/``, preview quality unless told
otherwise) twice into a fresh folder, each as its own process, and reports

- overhead = wall time of the first run's process / the sum of its render
  times (what :func:`compare.pipeline.render_scene` reports per scene point:
  local renders + reference + metrics), target ≤ 1.15;
- rerun share = wall time of the second run (nothing changed, nothing
  rendered) / wall time of the first run, target ≤ 5 %;

and where the first run's time went (start-up, activation, planning, the
render loop with its file writes, the report).

Usage::

    .venv/bin/python bench/bench_batch.py [--scenes DIR] [--quality preview|final] [--keep DIR] [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(scenes: str, out: Path, quality: str, jobs: int) -> tuple[float, dict, str]:
    cmd = [sys.executable, "-m", "compare", "run", scenes, "--out", str(out), "--quality", quality,
           "--jobs", str(jobs), "-q"]
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode not in (0, 1):
        raise SystemExit(f"lightgap run failed ({r.returncode}):\n{r.stderr}")
    run = json.loads((out / "batch.json").read_text())["runs"][-1]
    return wall, run, r.stderr


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", default="scenes")
    p.add_argument("--quality", default="preview", choices=("preview", "final"))
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--keep", default=None, help="write the batch here and keep it (default: a temporary folder)")
    a = p.parse_args(argv)
    tmp = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="lightgap-bench-"))
    out = tmp / "out" if not a.keep else tmp
    if out.exists() and not a.keep:
        shutil.rmtree(out)
    try:
        wall1, run1, err1 = _run(a.scenes, out, a.quality, a.jobs)
        wall2, run2, err2 = _run(a.scenes, out, a.quality, a.jobs)
    finally:
        if not a.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    render = run1["render_seconds"]
    phases = run1.get("phases", {})
    inside = run1["wall_seconds"]
    writes = sum(max(0.0, v["wall"] - v["render"]) for v in run1.get("entry_seconds", {}).values())
    print(f"default batch: {len(run1['rendered'])} scene points rendered, {len(run1['failed'])} failed "
          f"({a.quality}, --jobs {a.jobs})")
    if run1["failed"]:
        for k, v in run1["failed"].items():
            print(f"  failed: {k}: {v.splitlines()[0] if v else ''}")
    rows = [
        ("first run: wall time of the process", f"{wall1:8.2f} s", ""),
        ("  sum of render times (local + reference + metrics)", f"{render:8.2f} s", ""),
        ("  overhead = wall / render", f"{wall1 / render:8.3f}" if render else "     n/a", "target ≤ 1.15"),
        ("  interpreter start-up and imports", f"{wall1 - inside:8.2f} s", ""),
        ("  variant activation", f"{phases.get('activate', 0):8.2f} s", ""),
        ("  planning (validating every scene and sweep point)", f"{phases.get('plan', 0):8.2f} s", ""),
        ("  render loop minus render times (EXR + JSON writes)", f"{phases.get('render', 0) - render:8.2f} s",
         f"writes {writes:.2f} s"),
        ("  metrics tables and HTML report", f"{phases.get('report', 0):8.2f} s", ""),
        ("rerun, nothing changed: wall time", f"{wall2:8.2f} s", f"{len(run2['rendered'])} rendered"),
        ("  rerun / first run", f"{100 * wall2 / wall1:7.2f} %", "target ≤ 5 %"),
    ]
    w = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{w}}  {value}  {note}")
    print("\nslowest scene points (render s, wall s):")
    for k, v in sorted(run1.get("entry_seconds", {}).items(), key=lambda kv: -kv[1]["render"])[:8]:
        print(f"  {k:<40} {v['render']:7.2f} {v['wall']:7.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
