"""Supervised worker processes: a task whose process crashes, aborts or is killed fails alone.

A batch hands every scene point to a :class:`WorkerPool`: N worker processes
(``spawn``), each set up once by an ``init`` function and then given one task
at a time over a pipe. The parent waits on the pipes *and* on the processes'
sentinels, so a worker that dies — a native ``abort()``, a segmentation
fault, ``exit()`` called by a C++ library, the out-of-memory killer's SIGKILL
— is seen at once: its task is reported failed with the reason (the signal
or exit status and the last lines the process printed), a fresh worker takes
its place, and every other task runs. Nothing waits on a dead process.

Each worker's standard output and error (file descriptors 1 and 2, so native
libraries' messages too) go to a file of its own; the parent reads what a task
printed when it ends and hands it to ``on_output``.

Workers ignore SIGINT and SIGTERM (the parent decides what Ctrl-C means, and
kills them when interrupted: every write is atomic) and die with
their parent (Linux ``PR_SET_PDEATHSIG``), so a killed batch leaves no worker
rendering into a folder that the next run may be writing.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing as mp
import os
import shutil
import signal
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from multiprocessing.connection import Connection, wait
from multiprocessing.process import BaseProcess
from types import TracebackType
from typing import Any, Generic, TypeVar

T = TypeVar("T")

#: Seconds a worker told to stop may take before it is terminated, then killed.
STOP_GRACE = 5.0
#: Lines of a dead worker's output quoted in its task's failure reason.
QUOTED_LINES = 3
#: A worker whose set-up failed this many times in a row fails the remaining tasks with the reason.
MAX_INIT_FAILURES = 2


class WorkerInitError(RuntimeError):
    """The workers cannot be set up (their ``init`` failed repeatedly); the message says why."""


@dataclass
class _Worker:
    process: Any
    conn: Connection
    output: str
    ready: bool = False
    task: Any = None
    output_offset: int = 0
    stopping: bool = False


@dataclass
class WorkerPool(Generic[T]):
    """Up to ``processes`` supervised workers running ``work(state, task)``, ``state = init(*initargs)``.

    Parameters
    ----------
    processes : int
        Most workers alive at once (at least 1).
    init : callable
        Module-level function run once in each worker; its return value is
        the worker's state. An exception there fails the worker's start.
    initargs : tuple
        Picklable arguments of ``init``.
    work : callable
        Module-level function ``work(state, task) -> result``; both task and
        result must be picklable. An exception in it is returned to the parent
        as a failure of that task (``on_crash`` with its text).
    """

    processes: int
    init: Callable[..., Any]
    initargs: tuple
    work: Callable[[Any, T], Any]
    _workers: list[_Worker] = field(default_factory=list)
    _folder: str = ""
    _init_failures: int = 0
    _last_init_error: str = ""

    def __post_init__(self) -> None:
        if self.processes < 1:
            raise ValueError(f"a worker pool needs at least 1 process, got {self.processes}")
        self._folder = tempfile.mkdtemp(prefix="lightgap-workers-")
        self._context = mp.get_context("spawn")

    # ---- life cycle

    def start(self, count: int | None = None) -> None:
        """Start workers (up to ``count``, default ``processes``) so their set-up overlaps other work."""
        want = min(self.processes, self.processes if count is None else count)
        while len(self._workers) < want:
            self._spawn()

    def _spawn(self) -> _Worker:
        output = os.path.join(self._folder, f"worker-{len(self._workers)}-{time.monotonic_ns()}.log")
        parent, child = self._context.Pipe(duplex=True)
        process = self._context.Process(target=_worker_main, args=(child, output, self.init, self.initargs,
                                                                   self.work), daemon=True)
        process.start()
        child.close()
        worker = _Worker(process, parent, output)
        self._workers.append(worker)
        return worker

    def close(self, *, now: bool = False) -> None:
        """Stop every worker: ask them to exit (or terminate at once with ``now``), then kill stragglers."""
        for w in self._workers:
            if now or w.task is not None or not w.ready:
                _kill(w.process)
            else:
                with contextlib.suppress(OSError, ValueError):
                    w.conn.send(None)
        deadline = time.monotonic() + STOP_GRACE
        for w in self._workers:
            w.process.join(max(0.0, deadline - time.monotonic()))
            if w.process.is_alive():
                w.process.kill()
                w.process.join(1.0)
            with contextlib.suppress(OSError):
                w.conn.close()
        self._workers.clear()
        shutil.rmtree(self._folder, ignore_errors=True)

    def __enter__(self) -> WorkerPool[T]:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close(now=kind is not None)

    # ---- running tasks

    def run(self, tasks: Sequence[T], *, on_start: Callable[[T], None], on_done: Callable[[T, Any], None],
            on_crash: Callable[[T, str], None], on_output: Callable[[T, str], None] | None = None) -> None:
        """Run every task; each ends in exactly one ``on_done`` or ``on_crash`` call, in completion order.

        ``on_start(task)`` is called when a worker takes a task. A
        KeyboardInterrupt (Ctrl-C, or SIGTERM turned into one by the caller)
        propagates after the callbacks of the finished tasks; the caller then
        closes the pool with ``now=True``.

        Raises
        ------
        WorkerInitError
            Workers failed to start :data:`MAX_INIT_FAILURES` times in a row;
            the tasks not yet finished are reported through ``on_crash`` first.
        """
        pending: deque[T] = deque(tasks)
        self.start(min(self.processes, len(pending)))
        while pending or any(w.task is not None for w in self._workers):
            for w in list(self._workers):
                if w.ready and w.task is None and pending:
                    w.task = pending.popleft()
                    w.output_offset = _size(w.output)
                    on_start(w.task)
                    try:
                        w.conn.send(w.task)
                    except OSError:  # it died while idle (its pipe is closed): the task goes to another
                        pending.appendleft(w.task)
                        w.task = None
                        self._died(w, on_crash)
            busy = [w for w in self._workers if w.task is not None or not w.ready]
            if busy:
                ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
                for w in busy:
                    if w.conn in ready and self._receive(w, on_done, on_crash, on_output):
                        continue
                    if w.process.sentinel in ready or (w.conn in ready and not w.process.is_alive()):
                        self._died(w, on_crash)
            self._replace_dead(len(pending))
            if self._init_failures >= MAX_INIT_FAILURES and not any(w.ready for w in self._workers):
                reason = f"the worker processes cannot start: {self._last_init_error}"
                for task in pending:
                    on_crash(task, reason)
                raise WorkerInitError(reason)

    def _receive(self, w: _Worker, on_done: Callable[[T, Any], None], on_crash: Callable[[T, str], None],
                 on_output: Callable[[T, str], None] | None) -> bool:
        """Read one message of ``w``; False when its pipe is closed (it died)."""
        try:
            kind, payload = w.conn.recv()
        except (EOFError, OSError):
            return False
        if kind == "ready":
            w.ready, self._init_failures = True, 0
        elif kind == "init-failed":
            self._init_failures += 1
            self._last_init_error = payload
            w.stopping = True
        elif kind in ("done", "error"):
            task, w.task = w.task, None
            text = _read_from(w.output, w.output_offset)
            if text and on_output is not None:
                on_output(task, text)
            if kind == "done":
                on_done(task, payload)
            else:
                on_crash(task, payload)
        return True

    def _died(self, w: _Worker, on_crash: Callable[[T, str], None]) -> None:
        w.process.join(1.0)
        if w.task is not None:
            task, w.task = w.task, None
            on_crash(task, death_reason(w.process.exitcode, _read_from(w.output, w.output_offset)))
        elif not w.ready and not w.stopping:
            self._init_failures += 1
            self._last_init_error = death_reason(w.process.exitcode, _read_from(w.output, 0))
        with contextlib.suppress(OSError):
            w.conn.close()
        self._workers.remove(w)

    def _replace_dead(self, pending: int) -> None:
        for w in [w for w in self._workers if w.stopping]:
            _kill(w.process)
            w.process.join(STOP_GRACE)
            self._workers.remove(w)
        alive = len(self._workers)
        if pending and alive < self.processes and self._init_failures < MAX_INIT_FAILURES:
            for _ in range(min(pending, self.processes) - alive):
                self._spawn()


def death_reason(exitcode: int | None, output: str) -> str:
    """Why a worker process ended, in words: the signal or exit status, and the last lines it printed."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        what = f"killed by {name}"
        if -exitcode == signal.SIGKILL:
            what += " (the system's out-of-memory killer sends SIGKILL)"
        elif -exitcode == signal.SIGABRT:
            what += " (a native library aborted)"
    elif exitcode is None:
        what = "stopped answering"
    else:
        what = f"exited with status {exitcode}"
    lines = [line.strip() for line in output.splitlines() if line.strip()][-QUOTED_LINES:]
    said = f"; its last output: {' | '.join(lines)}" if lines else ""
    return f"the worker process died while rendering it ({what}{said})"


def _kill(process: BaseProcess) -> None:
    """SIGKILL: a worker killed mid-write leaves at most a temporary file (every write is atomic)."""
    with contextlib.suppress(OSError, AttributeError, ValueError):
        if process.is_alive():
            process.kill()


def _size(path: str) -> int:
    try:
        return os.path.getsize(path)
    except OSError:
        return 0


def _read_from(path: str, offset: int, limit: int = 1 << 16) -> str:
    """What a worker printed since ``offset`` (at most the last ``limit`` bytes)."""
    try:
        with open(path, "rb") as f:
            end = f.seek(0, os.SEEK_END)
            f.seek(max(offset, end - limit))
            return f.read().decode("utf-8", errors="replace")
    except OSError:
        return ""


# --------------------------------------------------------------------------- in the worker


def _die_with_parent() -> None:
    """Ask Linux to SIGKILL this process when its parent dies (no orphan keeps writing results)."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)
        if os.getppid() == 1:  # the parent died before the call
            os._exit(1)


def _worker_main(conn: Connection, output: str, init: Callable[..., Any], initargs: tuple,
                 work: Callable[[Any, Any], Any]) -> None:
    """A worker's life: set up once, then one task at a time until told to stop (``None``) or orphaned."""
    _die_with_parent()
    # the parent decides what Ctrl-C and SIGTERM mean (it stops its workers with SIGKILL when interrupted)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    fd = os.open(output, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    sys.stdout.flush()
    sys.stderr.flush()
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    try:
        state = init(*initargs)
    except BaseException as e:  # reported to the parent, which decides
        conn.send(("init-failed", f"{type(e).__name__}: {e}"))
        return
    conn.send(("ready", None))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            result = work(state, task)
        except Exception as e:  # one task's failure is that task's
            sys.stdout.flush()
            sys.stderr.flush()
            conn.send(("error", f"{type(e).__name__}: {e}"))
            continue
        sys.stdout.flush()
        sys.stderr.flush()
        conn.send(("done", result))
