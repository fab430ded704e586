"""The distributed path's cost: ``--scheduler local:2`` against ``--jobs 2``, per-point overhead, bytes per point.

Runs ``lightgap run`` on the default batch (every scene in ``scenes/``,
preview quality) into fresh folders, each as its own process:

- ``--jobs 2`` and ``--scheduler local:2`` (a LocalCluster of 2 workers × 1
  thread), alternating ``--repeat`` times; the wall-time ratio of the two
  (target ≤ 1.10);
- from the distributed run's ``batch.json``, per point: the overhead of the
  distributed path (everything from the submit to the point's files committed
  that is not rendering: the worker writing its EXR into its scratch folder
  and reading it back, the scheduling, the transfer, the client's checks and
  atomic writes), in ms and as a share of the point's render time, and the
  bytes that travelled (the EXR as stored, ZIP-compressed, and its JSON);
- the bytes of a point at final quality (the scenes' own resolution, passes
  and bounces; ``--final-spp`` samples per pass so that it fits this machine:
  the layers and pixels are those of a final render, the noise is higher);
- from these, the number of workers one client can keep busy before writing
  the results becomes the bottleneck.

Usage::

    .venv/bin/python bench/bench_dask.py [--scenes DIR] [--repeat N] [--final SCENE ...] [--final-spp N]
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(scenes: list[str], out: Path, *more: str) -> tuple[float, dict]:
    cmd = [sys.executable, "-m", "compare", "run", *scenes, "--out", str(out), "-q", *more]
    t = time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise SystemExit(f"lightgap run {' '.join(more)} failed ({r.returncode}):\n{r.stderr}")
    return wall, json.loads((out / "batch.json").read_text())["runs"][-1]


def _raw_bytes(out: Path, entry_id: str) -> int:
    """Bytes of the point's layers as arrays (4 per value): what would travel without the EXR's compression."""
    name, _, stem = entry_id.partition("/")
    doc = json.loads((out / name / f"{stem}.json").read_text())
    return sum(4 * math.prod(shape) for shape in doc["layers"].values())


def _ms(values: list[float]) -> str:
    return f"{1000 * statistics.median(values):7.1f} ms (mean {1000 * statistics.fmean(values):.1f})"


def _mb(n: float) -> str:
    return f"{n / 1e6:7.2f} MB"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenes", default="scenes")
    p.add_argument("--repeat", type=int, default=1, help="alternating pairs of runs (default 1)")
    p.add_argument("--final", nargs="*", default=["scenes/cornell.toml", "scenes/shadows.toml"],
                   help="scenes whose final-quality points are measured for their bytes")
    p.add_argument("--final-spp", type=int, default=None,
                   help="samples per pass of the final points (default: the scenes' own)")
    a = p.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="lightgap-bench-dask-"))
    try:
        return _bench(a, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _bench(a: argparse.Namespace, tmp: Path) -> int:
    walls: dict[str, list[float]] = {"jobs": [], "dask": []}
    runs: dict[str, dict] = {}
    for i in range(a.repeat):
        order = [("jobs", ("--jobs", "2")), ("dask", ("--scheduler", "local:2"))]
        for kind, more in order if i % 2 == 0 else order[::-1]:
            out = tmp / f"{kind}-{i}"
            wall, run = _run([a.scenes], out, *more)
            walls[kind].append(wall)
            runs[kind] = run
    dask_out = tmp / f"dask-{a.repeat - 1}"
    entries = runs["dask"]["entry_seconds"]
    points = list(entries.values())
    overhead = [d["overhead"] for d in points]
    share = [d["overhead"] / d["render"] for d in points if d["render"] > 0]
    sent = [d["bytes"] for d in points]
    raw = [_raw_bytes(dask_out, eid) for eid in entries]
    client = [d["fetch"] + d["commit"] for d in points]
    commit_rate = sum(sent) / max(1e-9, sum(d["commit"] for d in points))

    final = tmp / "final"
    spp = ("--spp", str(a.final_spp)) if a.final_spp else ()
    _run(list(a.final), final, "--quality", "final", *spp, "--scheduler", "local:1", "--no-report")
    final_run = json.loads((final / "batch.json").read_text())["runs"][-1]["entry_seconds"]
    final_sent = [d["bytes"] for d in final_run.values()]
    final_raw = [_raw_bytes(final, eid) for eid in final_run]

    ratio = statistics.median(walls["dask"]) / statistics.median(walls["jobs"])
    n = len(points)
    print(f"default batch: {n} scene points, preview, {a.repeat} alternating pair(s) of runs")
    rows = [
        ("--jobs 2: wall time of the process", f"{statistics.median(walls['jobs']):8.2f} s",
         " ".join(f"{w:.1f}" for w in walls["jobs"])),
        ("--scheduler local:2: wall time of the process", f"{statistics.median(walls['dask']):8.2f} s",
         " ".join(f"{w:.1f}" for w in walls["dask"])),
        ("  ratio local:2 / --jobs 2", f"{ratio:8.3f}", "target ≤ 1.10"),
        ("  start-up: cluster + workers ready (activate phase)", f"{runs['dask']['phases']['activate']:8.2f} s",
         f"--jobs 2: {runs['jobs']['phases']['activate']:.2f} s"),
        ("per point, distributed overhead (submit → committed, not rendering)", _ms(overhead), ""),
        ("  worker: EXR + JSON into its scratch folder, read back", _ms([d["worker_pack"] for d in points]), ""),
        ("  client: fetch from the worker", _ms([d["fetch"] for d in points]), ""),
        ("  client: check + atomic writes (EXR, JSON)", _ms([d["commit"] for d in points]),
         f"{commit_rate / 1e6:.0f} MB/s"),
        ("  share of the point's render time", f"{100 * statistics.median(share):7.2f} %",
         f"mean {100 * statistics.fmean(share):.2f} %, max {100 * max(share):.2f} %"),
        ("  render time of a preview point", _ms([d["render"] for d in points]), ""),
        ("bytes per point, preview: travelled (EXR as stored + JSON)", _mb(statistics.median(sent)),
         f"max {_mb(max(sent)).strip()}; layers raw {_mb(statistics.median(raw)).strip()}"),
        (f"bytes per point, final ({a.final_spp or 'own'} spp): travelled", _mb(statistics.median(final_sent)),
         f"max {_mb(max(final_sent)).strip()}; layers raw {_mb(statistics.median(final_raw)).strip()}"),
    ]
    w = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{w}}  {value}  {note}")
    per_point_client = statistics.median(client)
    render = statistics.median([d["render"] for d in points])
    final_render = statistics.median([d["render"] for d in final_run.values()])
    final_client = statistics.median([d["fetch"] + d["commit"] for d in final_run.values()])
    print(f"\nfinal points ({', '.join(final_run)}): render {final_render:.1f} s, client (fetch + commit) "
          f"{1000 * final_client:.0f} ms, pixels × 4 at 512² (a 256² scene's bytes × 4)")
    print("one client keeps busy, before writing results is its bottleneck (render time / client time per point):")
    print(f"  preview: {render:.2f} s / {1000 * per_point_client:.1f} ms ≈ {render / per_point_client:.0f} workers")
    print(f"  final:   {final_render:.1f} s / {1000 * final_client:.0f} ms ≈ {final_render / final_client:.0f} workers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
