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
from typing import TYPE_CHECKING, NoReturn, TextIO

from ..presets import RenderOptions
from ..rows import Status
from ..text import terminal_safe
from .outcomes import BatchError, BatchSummary, Done, Outcome, OutputError
from .planning import DEFAULT_SCENES, Entry, plan
from .points import PointRenderer
from .store import (
    DEFAULT_OUT,
    LOCK,
    cached_key,
    clean_temporaries,
    kept_entries,
    os_reason,
    prepare_output,
    read_manifest,
    read_result,
    remove_staging,
    warn_replaced,
    write_manifest,
    write_result,
)
from .sweeps import SweepSpec
from .tables import build_rows, write_tables
from .workers import WorkerInitError, WorkerPool

if TYPE_CHECKING:
    from ..scene.gltf import GltfOptions
    from .cluster import ClusterPool

log = logging.getLogger("compare.batch")


def _worker_init(backend_spec: str | None, options: RenderOptions, out: str,
                 threads: int) -> tuple[PointRenderer, Path]:
    """Set up a worker process of the batch (see :mod:`compare.workers`): its backend, activated once."""
    # --jobs processes share the CPUs: each measures with its share of them (compare.metrics._parallel).
    os.environ.setdefault("LIGHTGAP_THREADS", str(threads))
    renderer = PointRenderer(backend_spec, options)
    renderer.activate()
    return renderer, Path(out)


def _worker_render(state: tuple[PointRenderer, Path], entry: Entry) -> Done:
    """Render and write one entry in a worker process."""
    renderer, out = state
    rendered = renderer.render(entry)
    if rendered.result is None:
        return Done(rendered.status, rendered.seconds, rendered.reason)
    try:
        write_result(out, dataclasses.replace(entry, key=rendered.key), rendered.result)
    except OSError as e:
        return Done(Status.FAILED, rendered.seconds, f"cannot write its results: {e}")
    return Done(Status.RENDERED, rendered.seconds, key=rendered.key)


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
              stream: TextIO | None = None, progress: bool | None = None, report: bool = True,
              scheduler: str | None = None, shared_fs: bool = False,
              gltf: GltfOptions | None = None) -> BatchSummary:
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
    scheduler : str, optional
        Render on a Dask cluster instead of local processes: ``"local:N"`` (a
        ``LocalCluster`` of N worker processes) or a scheduler's address
        (``"tcp://HOST:8786"``); see :mod:`compare.batch.cluster`.
    shared_fs : bool
        With ``scheduler``: the workers see ``out`` at the same path, write each
        point into a staging folder there, and this process moves it into place.
    gltf : GltfOptions, optional
        How the glTF files of the batch are read (``--camera``, ``--light-scale``,
        ...; default: the defaults); each entry carries them to its worker.

    Returns
    -------
    BatchSummary

    Raises
    ------
    BatchError
        The output folder is locked by another run.
    ClusterError
        The Dask scheduler cannot be reached, or no worker of it can render.
    """
    t0 = time.perf_counter()
    options = options or RenderOptions()
    out = Path(out)
    if jobs < 1:
        raise BatchError(f"--jobs must be at least 1, got {jobs}")
    if shared_fs and not scheduler:
        raise BatchError("--shared-fs needs --scheduler (it says the Dask workers see the output folder)")
    summary = BatchSummary(out=out)
    prepare_output(out)
    with _locked(out), _sigterm_as_interrupt():
        manifest = read_manifest(out)
        earlier_names = [str(k).partition("/")[0] for k in manifest.get("entries", {}) or {}]
        stale = clean_temporaries(out, earlier_names) + remove_staging(out)
        if stale:
            log.info("removed %d temporary file(s) left by an interrupted run", len(stale))
        t = time.perf_counter()
        pool, variants, backend_name = _open_pool(backend, options, out, jobs, scheduler, shared_fs)
        summary.phases["activate"] = time.perf_counter() - t
        try:
            pool.start(1)  # its set-up (imports, the Mitsuba variant) overlaps the planning
            t = time.perf_counter()
            entries = plan(files, options, sweeps=sweeps, variant=variants[0], variants=variants[1:],
                           backend=backend_name, gltf=gltf)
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
        remove_staging(out)
    return summary


def _open_pool(backend: str | None, options: RenderOptions, out: Path, jobs: int, scheduler: str | None,
               shared_fs: bool) -> tuple[WorkerPool | ClusterPool, list[str], str]:
    """The workers of this run, the variants they render with (the cache keys name them), the backend's name.

    On one machine the variant is this process's (the pool's workers choose
    the same); on a Dask cluster, every variant the accepted workers report.
    """
    if scheduler:
        from .cluster import ClusterPool, parse_scheduler

        pool = ClusterPool(parse_scheduler(scheduler), backend=backend, options=options, out=out,
                           shared_fs=shared_fs)
        try:
            return pool, pool.connect(), pool.backend_name
        except BaseException:
            pool.close(now=True)
            raise
    from ..threads import thread_count

    parent = PointRenderer(backend, options)  # the variant and versions that the cache keys name
    variant = parent.variant
    return (WorkerPool(jobs, _worker_init, (backend, options, str(out), max(1, thread_count() // jobs)),
                       _worker_render), [variant], parent.backend.name)


def _triage(out: Path, entries: Sequence[Entry], files: Sequence[str | Path]) -> tuple[list[Entry], dict]:
    """(entries to render, outcomes of the invalid and cached ones), logged."""
    if not entries:
        log.warning("no scene files found%s", "" if files else f" in {DEFAULT_SCENES}/")
    todo: list[Entry] = []
    outcomes: dict[str, Outcome] = {}
    for e in entries:
        if e.error is not None:
            outcomes[e.id] = Outcome(e, Status.FAILED, reason=e.error)
        elif (found := cached_key(out, e)) is not None:  # the key on disk: one of the variants this run renders with
            outcomes[e.id] = Outcome(dataclasses.replace(e, key=found), Status.CACHED)
        else:
            todo.append(e)
    log.info("%d scene point(s): %d to render, %d cached, %d invalid", len(entries), len(todo),
             sum(o.status == Status.CACHED for o in outcomes.values()),
             sum(o.status == Status.FAILED for o in outcomes.values()))
    for o in outcomes.values():
        if o.status == Status.FAILED:
            log.error("invalid: %s", o.reason)
    return todo, outcomes


def _render_all(pool: WorkerPool | ClusterPool, todo: Sequence[Entry], outcomes: dict, stream: TextIO | None,
                progress: bool | None, checkpoint: Callable[[], None], summary: BatchSummary) -> None:
    """Render ``todo`` in the pool's workers; a point whose worker dies fails alone, with the reason."""
    bar = _Progress(len(todo), stream, progress)
    started: dict[str, float] = {}

    def on_start(e: Entry) -> None:
        started[e.id] = time.perf_counter()
        bar.starting(e)

    def finish(e: Entry, done: Done) -> None:
        wall = time.perf_counter() - started.get(e.id, time.perf_counter())
        written = dataclasses.replace(e, key=done.key) if done.key and done.key != e.key else e
        outcomes[e.id] = Outcome(written, done.status, done.seconds, wall, done.reason, dict(done.detail))
        bar.finished(e, done.status, done.seconds, done.reason)
        _after_entry(outcomes[e.id])
        checkpoint()

    def on_output(e: Entry, text: str) -> None:
        for line in text.splitlines():
            if line.strip():
                log.info("%s: %s", e.stem, line)

    try:
        pool.run(todo, on_start=on_start, on_done=finish,
                 on_crash=lambda e, reason: finish(e, Done(Status.FAILED, 0.0, reason)), on_output=on_output)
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
