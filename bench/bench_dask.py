"""The distributed path's cost: ``--scheduler local:2`` against ``--jobs 2``, per-point overhead, bytes per point.

Runs ``lightgap run`` on the default batch (every scene in ``scenes/``,
preview quality) into fresh folders, each as its own process:

- ``--jobs 2`` and ``--scheduler local:2`` (a LocalCluster of 2 workers × 1
  thread), in ``--repeat`` pairs, alternating which goes first, so that the
  two of a pair see the same load of a shared machine: the wall-time ratio of
  each pair (target ≤ 1.10), and the ratio of the CPU time the two process
  trees used (the client, its scheduler and its workers: less sensitive to
  what else runs on the machine);
- from the distributed runs' ``batch.json``, per point: the overhead of the
  distributed path, everything from the submit to the point's files
  committed that one machine's worker does not do as well (the scheduling,
  the scene rebuilt on the worker, the files read back from its scratch
  folder, the transfer, the client's checks and atomic writes), in ms and as
  a share of the point's render time, with its parts; and the bytes that
  travelled (the EXR as stored, ZIP-compressed, and its JSON);
- the bytes of a point at final quality (``--final`` scenes, their own
  resolution, samples, passes and bounces) and its render and client times;
- from these, how many workers one client can keep busy before committing
  the results is its bottleneck (on this machine's loopback, and over 1 and
  10 Gbit/s links).

Usage::

    .venv/bin/python bench/bench_dask.py [--scenes DIR] [--repeat N] [--final SCENE ...] [--final-spp N]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINKS = {"1 Gbit/s": 125e6, "10 Gbit/s": 1.25e9}  # bytes per second


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(scenes: list[str], out: Path, *more: str) -> tuple[float, float, dict]:
    """(wall s, CPU s of the whole process tree, the run's batch.json record)."""
    cmd = [sys.executable, "-m", "compare", "run", *scenes, "--out", str(out), "-q", *more]
    c, t = _cpu(), time.perf_counter()
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t, _cpu() - c
    if r.returncode != 0:
        raise SystemExit(f"lightgap run {' '.join(more)} failed ({r.returncode}):\n{r.stderr}")
    return wall, cpu, json.loads((out / "batch.json").read_text())["runs"][-1]


def _raw_bytes(out: Path, entry_id: str) -> int:
    """Bytes of the point's layers as float32 arrays: what would travel without the EXR's compression."""
    name, _, stem = entry_id.partition("/")
    doc = json.loads((out / name / f"{stem}.json").read_text())
    return sum(4 * math.prod(shape) for shape in doc["layers"].values())


def _ms(values: list[float]) -> str:
    return f"{1000 * statistics.median(values):8.1f} ms"


def _mb(n: float) -> str:
    return f"{n / 1e6:8.2f} MB"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    p.add_argument("--scenes", default="scenes")
    p.add_argument("--repeat", type=int, default=2, help="pairs of runs, alternating which goes first (default 2)")
    p.add_argument("--final", nargs="*", default=["scenes/cornell.toml", "scenes/shadows.toml"],
                   help="scenes whose final-quality points are measured (bytes, render and client time)")
    p.add_argument("--final-spp", type=int, default=None,
                   help="samples per pass of the final points (default: the scenes' own)")
    a = p.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="lightgap-bench-dask-"))
    try:
        return _bench(a, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _bench(a: argparse.Namespace, tmp: Path) -> int:
    print(f"{os.cpu_count()} CPUs; load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} at the start",
          flush=True)
    final = tmp / "final"  # first: it is short, and the summary after each pair needs it
    spp = ("--spp", str(a.final_spp)) if a.final_spp else ()
    _, _, final_run = _run(list(a.final), final, "--quality", "final", *spp, "--scheduler", "local:1", "--no-report")
    pairs: list[dict[str, tuple[float, float]]] = []
    dask_runs: list[tuple[Path, dict]] = []
    jobs_runs: list[dict] = []
    for i in range(a.repeat):
        order = [("jobs", ("--jobs", "2")), ("dask", ("--scheduler", "local:2"))]
        pair: dict[str, tuple[float, float]] = {}
        for kind, more in order if i % 2 == 0 else order[::-1]:
            out = tmp / f"{kind}-{i}"
            wall, cpu, run = _run([a.scenes], out, *more)
            pair[kind] = (wall, cpu)
            if kind == "dask":
                dask_runs.append((out, run))
            else:
                jobs_runs.append(run)
            print(f"  pair {i + 1}: {kind:4} wall {wall:7.1f} s, CPU {cpu:7.1f} s", flush=True)
        pairs.append(pair)
        _summary(a, pairs, dask_runs, jobs_runs, final, final_run)
    return 0


def _summary(a: argparse.Namespace, pairs: list[dict[str, tuple[float, float]]], dask_runs: list[tuple[Path, dict]],
             jobs_runs: list[dict], final: Path, final_run: dict) -> None:
    entries = [(out, eid, d) for out, run in dask_runs for eid, d in run["entry_seconds"].items()]
    points = [d for _, _, d in entries]
    overhead = [d["overhead"] for d in points]
    share = [d["overhead"] / d["render"] for d in points if d["render"] > 0]
    sent = [d["bytes"] for d in points]
    raw = [_raw_bytes(out, eid) for out, eid, _ in entries]
    sched = [d["turnaround"] - d["worker_scene"] - d["worker_render"] - d["worker_pack"] - d["fetch"] - d["commit"]
             for d in points]
    finals = final_run["entry_seconds"]
    final_sent = [d["bytes"] for d in finals.values()]
    final_raw = [_raw_bytes(final, eid) for eid in finals]

    walls = [p["dask"][0] / p["jobs"][0] for p in pairs]
    cpus = [p["dask"][1] / p["jobs"][1] for p in pairs]
    n = len(dask_runs[-1][1]["entry_seconds"])
    startup = [r["phases"]["activate"] for _, r in dask_runs]
    jobs_startup = [r["phases"]["activate"] for r in jobs_runs]
    print(f"\ndefault batch: {n} scene points, preview quality, {len(pairs)} pair(s) of runs side by side; load "
          f"average {' '.join(f'{x:.1f}' for x in os.getloadavg())} now")
    rows = [
        ("wall time, --jobs 2 (each pair)", " ".join(f"{p['jobs'][0]:.1f}" for p in pairs) + " s", ""),
        ("wall time, --scheduler local:2 (each pair)", " ".join(f"{p['dask'][0]:.1f}" for p in pairs) + " s", ""),
        ("  ratio local:2 / --jobs 2, each pair", " ".join(f"{r:.3f}" for r in walls),
         f"median {statistics.median(walls):.3f} (target ≤ 1.10)"),
        ("  CPU-time ratio of the process trees, each pair", " ".join(f"{r:.3f}" for r in cpus),
         f"median {statistics.median(cpus):.3f}"),
        ("  start-up: cluster + workers ready", f"{statistics.median(startup):.2f} s",
         f"--jobs 2: {statistics.median(jobs_startup):.2f} s"),
        ("per point: overhead of the distributed path", _ms(overhead),
         f"mean {1000 * statistics.fmean(overhead):.1f} ms, max {1000 * max(overhead):.1f} ms"),
        ("  share of the point's render time", f"{100 * statistics.median(share):8.2f} %",
         f"mean {100 * statistics.fmean(share):.2f} %, max {100 * max(share):.2f} %"),
        ("  worker: the scene rebuilt from the task", _ms([d["worker_scene"] for d in points]), ""),
        ("  worker: EXR + JSON read back from its scratch folder", _ms([d["worker_read"] for d in points]), ""),
        ("  client: fetch from the worker (transfer)", _ms([d["fetch"] for d in points]), ""),
        ("  client: key check + atomic writes (EXR, JSON)", _ms([d["commit"] for d in points]), ""),
        ("  the rest: submit, scheduling, events, waits", _ms(sched), ""),
        ("  (worker: EXR + JSON written, as on one machine)", _ms([d["worker_write"] for d in points]), "not overhead"),
        ("render time of a preview point", _ms([d["render"] for d in points]), ""),
        ("bytes per point, preview (EXR as stored + JSON)", _mb(statistics.median(sent)),
         f"max {_mb(max(sent)).strip()}; as float32 arrays {_mb(statistics.median(raw)).strip()}"),
        (f"bytes per point, final ({a.final_spp or 'own'} spp)", _mb(statistics.median(final_sent)),
         f"max {_mb(max(final_sent)).strip()}; as float32 arrays {_mb(statistics.median(final_raw)).strip()}"),
    ]
    w = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{w}}  {value}  {note}")

    print("\nfinal points (local:1, one worker with both cores):")
    for eid, d in finals.items():
        print(f"  {eid}: render {d['render']:.1f} s, {d['bytes'] / 1e6:.2f} MB, fetch {1000 * d['fetch']:.0f} ms, "
              f"commit {1000 * d['commit']:.0f} ms")
    _capacity(points, finals)
    print(flush=True)


def _capacity(points: list[dict], finals: dict[str, dict]) -> None:
    """How many workers one client keeps busy: a worker's render time over the client's serial time per point.

    The client commits one point at a time (its main thread), while up to four
    fetches run at once; over a network the transfer is bounded by the
    client's link, shared by every worker. So per point the client needs
    ``commit + bytes / link`` of its serial capacity, and N workers that each
    take ``render`` per point saturate it at N ≈ render / (commit + bytes / link).
    """
    print("\nworkers one client keeps busy before its commits (and its link) are the bottleneck: "
          "render / (commit + bytes / link)")
    cases = [("preview", points), ("final", list(finals.values()))]
    for what, ds in cases:
        render = statistics.median(d["render"] for d in ds)
        commit = statistics.median(d["commit"] for d in ds)
        size = statistics.median(d["bytes"] for d in ds)
        fetch = statistics.median(d["fetch"] for d in ds)
        parts = [f"loopback {render / (commit + fetch):.0f}"]
        parts += [f"{name} {render / (commit + size / rate):.0f}" for name, rate in LINKS.items()]
        print(f"  {what:8} render {render:7.2f} s, commit {1000 * commit:6.1f} ms, {size / 1e6:6.2f} MB: "
              + ", ".join(parts))
    # the example, a 512² Cornell point at --spp 1024: 4 × the pixels, 16 × the samples of cornell's final
    # (256², 64 spp per pass; the first final point when cornell is not among them)
    d = finals.get("cornell/cornell") or next(iter(finals.values()))
    render, commit, size = 64 * d["render"], 4 * d["commit"], 4 * d["bytes"]
    print(f"  512² at --spp 1024 (from cornell's final point: render × 64, bytes and commit × 4): render "
          f"{render / 60:.0f} min, {size / 1e6:.1f} MB: " + ", ".join(
              f"{name} {render / (commit + size / rate):.0f}" for name, rate in LINKS.items()))


if __name__ == "__main__":
    sys.exit(main())
