"""A batch run: plan it, render what is not cached in supervised workers, write the tables and the report."""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import logging
import math
import os
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from types import FrameType
from typing import NoReturn, TextIO

from ..backends import load_backend
from ..errors import PipelineError, SceneError
from ..pipeline import render_scene
from ..presets import RenderOptions
from ..rows import Status
from ..text import terminal_safe
from .outcomes import BatchError, BatchSummary, Outcome, OutputError
from .planning import DEFAULT_SCENES, Entry, cache_key, load_base, plan, point_scene
from .store import (
    DEFAULT_OUT,
    LOCK,
    clean_temporaries,
    is_cached,
    kept_entries,
    os_reason,
    prepare_output,
    read_manifest,
    read_result,
    warn_replaced,
    write_manifest,
    write_result,
)
from .sweeps import SweepSpec
from .tables import build_rows, write_tables
from .workers import WorkerInitError, WorkerPool

log = logging.getLogger("compare.batch")


class _Worker:
    """Renders entries in this process (one per batch, or one per pool process)."""

    def __init__(self, backend_spec: str | None, options: RenderOptions, out: Path) -> None:
        self.backend = load_backend(backend_spec)
        self.options = options
        self.out = out
        self.versions: dict[str, str] | None = None

    def activate(self) -> dict[str, str]:
        if self.versions is None:
            self.versions = self.backend.activate(self.options.variant)
        return self.versions

    def render(self, entry: Entry) -> tuple[Status, float, str]:
        """Render and write one entry; returns (status, seconds, reason)."""
        versions = self.activate()
        try:
            scene = (point_scene(entry.source, entry.assignments, entry.label) if entry.assignments
                     else load_base(entry.source))
            fixed = tuple(k for k, _ in entry.assignments)
            result = render_scene(scene, self.options, backend=self.backend, label=entry.label,
                                  sweep=entry.sweep, versions=versions, fixed_keys=fixed)
        except SceneError as e:
            return Status.FAILED, 0.0, str(e)
        except PipelineError as e:
            log.debug("%s failed", entry.id, exc_info=True)
            return Status.FAILED, 0.0, str(e)
        except (KeyboardInterrupt, SystemExit):
            raise
        except Exception as e:  # one failing scene must not stop the others
            log.debug("%s failed", entry.id, exc_info=True)
            return Status.FAILED, 0.0, f"{type(e).__name__}: {e}"
        # the key of what was rendered: the planned one, unless the file changed since the batch was planned
        key = entry.key if scene.digest == entry.digest else cache_key(
            scene, self.options, entry.label, versions.get("variant", self.options.variant), self.backend.name)
        try:
            write_result(self.out, dataclasses.replace(entry, key=key), result)
        except OSError as e:
            return Status.FAILED, result.render_seconds, f"cannot write its results: {e}"
        return Status.RENDERED, result.render_seconds, ""


def _worker_init(backend_spec: str | None, options: RenderOptions, out: str, threads: int) -> _Worker:
    """Set up a worker process of the batch (see :mod:`compare.workers`): its backend, activated once."""
    # --jobs processes share the CPUs: each measures with its share of them (compare.metrics._parallel).
    os.environ.setdefault("LIGHTGAP_THREADS", str(threads))
    worker = _Worker(backend_spec, options, Path(out))
    worker.activate()
    return worker


def _worker_render(worker: _Worker, entry: Entry) -> tuple[Status, float, str]:
    """Render and write one entry in a worker process: (status, seconds, reason)."""
    return worker.render(entry)


class _Progress:
    """A tqdm bar on a terminal, plain log lines otherwise."""

    def __init__(self, total: int, stream: TextIO | None, enabled: bool | None) -> None:
        self.total, self.done, self.start = total, 0, time.perf_counter()
        tty = bool(stream is not None and hasattr(stream, "isatty") and stream.isatty())
        self.bar = None
        if total and (tty if enabled is None else enabled) and stream is not None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="scene", file=stream, dynamic_ncols=True, leave=True,
                            bar_format="{l_bar}{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}] {postfix}")

    def starting(self, entry: Entry) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(entry.stem, refresh=True)
        else:
            log.info("rendering %s (%s)", entry.stem, entry.source)

    def finished(self, entry: Entry, status: Status, seconds: float, reason: str) -> None:
        self.done += 1
        elapsed = time.perf_counter() - self.start
        eta = elapsed / self.done * (self.total - self.done)
        if self.bar is not None:
            self.bar.update(1)
            if status == Status.FAILED:
                self.bar.write(terminal_safe(f"failed: {entry.stem}: {reason.splitlines()[0] if reason else ''}"))
        else:
            what = f"rendered in {seconds:.1f} s" if status == Status.RENDERED else str(status)
            log.info("[%d/%d] %s: %s (ETA %s)", self.done, self.total, entry.stem, what, duration_text(eta))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def duration_text(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    return f"{seconds // 60} min {seconds % 60:02d} s" if seconds >= 60 else f"{seconds} s"


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    try:
        lock = open(out / LOCK, "w")  # held for the whole run
    except OSError as e:
        raise OutputError(f"{out / LOCK}: {os_reason(e)}") from None
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise BatchError(f"{out} is being written by another lightgap run") from None
        yield
    finally:
        lock.close()


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises KeyboardInterrupt (like Ctrl-C) while a batch runs in the main thread."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: FrameType | None) -> NoReturn:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run_batch(files: Sequence[str | Path], *, out: str | Path = DEFAULT_OUT, options: RenderOptions | None = None,
              sweeps: Sequence[SweepSpec] = (), jobs: int = 1, backend: str | None = None,
              stream: TextIO | None = None, progress: bool | None = None, report: bool = True) -> BatchSummary:
    """Render, measure, cache and report a batch of scenes.

    Parameters
    ----------
    files : sequence of path
        Scene files or directories of them (empty: ``scenes/``).
    out : path
        Output folder (see the module notes for its layout).
    options : RenderOptions, optional
        Quality, spp / target error, variant. Default: preview quality.
    sweeps : sequence of SweepSpec
        Replace the scenes' own sweeps (Cartesian product of these).
    jobs : int
        Scenes rendered in parallel processes (each render already uses
        every core: 1 is usually fastest).
    backend : str, optional
        ``"module:factory"`` of another backend (tests); default Mitsuba.
    stream : text stream, optional
        Where the progress bar goes (a bar only if it is a terminal).
    progress : bool, optional
        Force the bar on or off.
    report : bool
        Write the HTML report.

    Returns
    -------
    BatchSummary

    Raises
    ------
    BatchError
        The output folder is locked by another run.
    """
    t0 = time.perf_counter()
    options = options or RenderOptions()
    out = Path(out)
    if jobs < 1:
        raise BatchError(f"--jobs must be at least 1, got {jobs}")
    summary = BatchSummary(out=out)
    prepare_output(out)
    with _locked(out), _sigterm_as_interrupt():
        manifest = read_manifest(out)
        earlier_names = [str(k).partition("/")[0] for k in manifest.get("entries", {}) or {}]
        stale = clean_temporaries(out, earlier_names)
        if stale:
            log.info("removed %d temporary file(s) left by an interrupted run", len(stale))
        t = time.perf_counter()
        parent = _Worker(backend, options, out)  # the variant and versions that the cache keys name
        versions = parent.activate()
        summary.phases["activate"] = time.perf_counter() - t
        from ..threads import thread_count

        pool = WorkerPool(jobs, _worker_init, (backend, options, str(out), max(1, thread_count() // jobs)),
                          _worker_render)
        try:
            pool.start(1)  # its set-up (imports, the Mitsuba variant) overlaps the planning
            t = time.perf_counter()
            entries = plan(files, options, sweeps=sweeps, variant=versions.get("variant", options.variant),
                           backend=parent.backend.name)
            summary.phases["plan"] = time.perf_counter() - t
            warn_replaced(entries, manifest)
            todo, outcomes = _triage(out, entries, files)
            kept = kept_entries(out, entries, manifest)
            if kept:
                log.info("%d scene point(s) of earlier runs kept (their scenes are not in this run)", len(kept))
            entries = entries + kept
            outcomes.update({e.id: Outcome(e, Status.KEPT) for e in kept})
            t_loop = time.perf_counter()

            def checkpoint() -> None:  # batch.json after every point: a killed run's log shows how far it got
                try:
                    write_manifest(out, entries, outcomes, summary, t0, partial=True)
                except OSError as e:
                    log.warning("batch.json could not be updated: %s: %s", e.filename or out, os_reason(e))

            _render_all(pool, todo, outcomes, stream, progress, checkpoint, summary)
            summary.phases["render"] = time.perf_counter() - t_loop
        finally:
            pool.close(now=summary.interrupted)
        summary.outcomes = [outcomes[e.id] for e in entries if e.id in outcomes]
        # the report and the tables of what is finished: quick, and written atomically
        t = time.perf_counter()
        try:
            rows = build_rows(out, entries, outcomes)
            write_tables(out, rows, options)
            if report:
                from ..report import write_report

                write_report(out, rows, settings=options.to_dict(), read=read_result)
        except KeyboardInterrupt:
            summary.interrupted = True
        except OSError as e:  # a full or read-only disk: the finished results stay as they are
            summary.report_error = f"{e.filename or out}: {os_reason(e)}"
            log.error("the report could not be written: %s", summary.report_error)
        summary.phases["report"] = time.perf_counter() - t
        summary.wall_seconds = time.perf_counter() - t0
        try:
            write_manifest(out, entries, outcomes, summary, t0, partial=False)
        except OSError as e:
            summary.report_error = summary.report_error or f"{e.filename or out}: {os_reason(e)}"
            log.error("the manifest could not be written: %s", summary.report_error)
        clean_temporaries(out, [e.name for e in entries] + earlier_names)
    return summary


def _triage(out: Path, entries: Sequence[Entry], files: Sequence[str | Path]) -> tuple[list[Entry], dict]:
    """(entries to render, outcomes of the invalid and cached ones), logged."""
    if not entries:
        log.warning("no scene files found%s", "" if files else f" in {DEFAULT_SCENES}/")
    todo: list[Entry] = []
    outcomes: dict[str, Outcome] = {}
    for e in entries:
        if e.error is not None:
            outcomes[e.id] = Outcome(e, Status.FAILED, reason=e.error)
        elif is_cached(out, e):
            outcomes[e.id] = Outcome(e, Status.CACHED)
        else:
            todo.append(e)
    log.info("%d scene point(s): %d to render, %d cached, %d invalid", len(entries), len(todo),
             sum(o.status == Status.CACHED for o in outcomes.values()),
             sum(o.status == Status.FAILED for o in outcomes.values()))
    for o in outcomes.values():
        if o.status == Status.FAILED:
            log.error("invalid: %s", o.reason)
    return todo, outcomes


def _render_all(pool: WorkerPool, todo: Sequence[Entry], outcomes: dict, stream: TextIO | None, progress: bool | None,
                checkpoint: Callable[[], None], summary: BatchSummary) -> None:
    """Render ``todo`` in the pool's workers; a point whose worker dies fails alone, with the reason."""
    bar = _Progress(len(todo), stream, progress)
    started: dict[str, float] = {}

    def on_start(e: Entry) -> None:
        started[e.id] = time.perf_counter()
        bar.starting(e)

    def finish(e: Entry, status: Status, seconds: float, reason: str) -> None:
        outcomes[e.id] = Outcome(e, status, seconds, time.perf_counter() - started.get(e.id, time.perf_counter()),
                                 reason)
        bar.finished(e, status, seconds, reason)
        _after_entry(outcomes[e.id])
        checkpoint()

    def on_output(e: Entry, text: str) -> None:
        for line in text.splitlines():
            if line.strip():
                log.info("%s: %s", e.stem, line)

    try:
        pool.run(todo, on_start=on_start, on_done=lambda e, r: finish(e, *r),
                 on_crash=lambda e, reason: finish(e, Status.FAILED, 0.0, reason), on_output=on_output)
    except WorkerInitError as e:
        log.error("%s", e)
    except KeyboardInterrupt:
        summary.interrupted = True
        log.warning("interrupted: the finished scene points are kept; run again to resume")
    finally:
        bar.close()


def _after_entry(outcome: Outcome) -> None:
    if outcome.status == Status.FAILED:
        log.error("failed: %s: %s", outcome.entry.stem, outcome.reason)
