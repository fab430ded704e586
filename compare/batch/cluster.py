"""A batch on a Dask cluster, the client's side: ``lightgap run --scheduler tcp://HOST:8786`` or ``local:N``.

:class:`ClusterPool` is the cluster's counterpart of the supervised
:class:`~compare.batch.workers.WorkerPool`: the run hands it the points that
are not cached and gets each one's outcome back through the same callbacks
(so the progress bar, the manifest and the exit codes are the same). The
protocol with the workers is in :mod:`compare.batch.remote`; here:

- **Connecting.** ``local:N`` starts a ``LocalCluster`` of N worker processes
  (one thread each, bound to 127.0.0.1, no dashboard, no memory limit of
  Dask's own: lightgap's memory checks apply); an address connects to a
  running scheduler (``LIGHTGAP_DASK_TIMEOUT`` seconds, default 10). An
  unreachable scheduler is a :class:`~compare.batch.outcomes.ClusterError`
  naming the address. The run's plugin then prepares every worker; the
  accepted workers' variants name the cache keys, the refused ones are
  reported with the reason (``LIGHTGAP_DASK_WAIT`` seconds, default 60, for a
  first worker to join and be ready).
- **Flow.** At most as many points are submitted as there are accepted
  workers (each renders one at a time), so a worker's death touches the point
  it was rendering and no other; Dask reschedules that point on another
  worker, and after ``distributed.scheduler.allowed-failures`` deaths (3 by
  default) it fails with the reason while the batch goes on. Results are
  fetched straight from the worker that made them, one at a time, and
  written by this process only (:func:`~compare.batch.store.commit_files`,
  or :func:`~compare.batch.store.commit_staged` with ``--shared-fs``), after
  checking that the key the worker filed it under is the one this client
  computes.
- **Faults.** Ctrl-C cancels the outstanding futures (every finished point is
  written already); a scheduler lost mid-run fails the points not finished
  with a message naming it; no accepted worker for ``LIGHTGAP_DASK_WAIT``
  seconds does the same.

Nothing of Dask is imported unless a run names ``--scheduler``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import os
import queue
import re
import signal
import time
import uuid
from collections import Counter, deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..backends import load_backend
from ..errors import InputFileError, SceneError
from ..presets import RenderOptions
from ..rows import Status
from ..scene import Scene
from .outcomes import ClusterError, Done
from .planning import Entry, cache_key
from .points import entry_scene
from .store import ResultMismatch, commit_files, commit_staged, staging_folder
from .workers import WorkerInitError

log = logging.getLogger("compare.batch")

#: The protocols a scheduler address may name.
PROTOCOLS = ("tcp", "tls", "ws", "wss", "ucx")
_HOST_PORT = re.compile(r"^[A-Za-z0-9_.:\[\]-]+:\d{1,5}$")
#: Threads fetching finished points' replies from their workers at once (the writes are this thread's, in turn).
FETCHERS = 4


def _seconds(name: str, default: float) -> float:
    try:
        value = float(os.environ.get(name, "") or default)
    except ValueError:
        return default
    return value if value > 0 else default


@dataclass(frozen=True)
class SchedulerSpec:
    """Where to render: a scheduler's ``address``, or ``local`` worker processes of a LocalCluster."""

    address: str = ""
    local: int = 0

    def __str__(self) -> str:
        return f"local:{self.local}" if self.local else self.address

    @property
    def where(self) -> str:
        return (f"the local Dask cluster ({self.local} worker process{'es' if self.local != 1 else ''})" if self.local
                else f"the Dask scheduler at {self.address}")


def parse_scheduler(text: str) -> SchedulerSpec:
    """``--scheduler``'s value: ``local:N`` or an address (``tcp://HOST:PORT``; ``HOST:PORT`` means tcp).

    Raises
    ------
    ValueError
        ``--scheduler: …`` saying what is wrong.
    """
    text = text.strip()
    if text.startswith("local:") or text == "local":
        count = text.partition(":")[2]
        if not count.isdigit() or int(count) < 1 or int(count) > 1024:
            raise ValueError(f"--scheduler: {text!r}: local:N needs a worker count N from 1 to 1024")
        return SchedulerSpec(local=int(count))
    protocol, sep, rest = text.partition("://")
    if not sep:
        protocol, rest = "tcp", text
    if protocol not in PROTOCOLS or not _HOST_PORT.match(rest):
        raise ValueError(f"--scheduler: {text!r} is neither local:N nor a scheduler address such as "
                         "tcp://HOST:8786")
    return SchedulerSpec(address=f"{protocol}://{rest}")


class ClusterLostError(WorkerInitError):
    """The cluster went away mid-run (the scheduler lost, or no worker left); the message names it."""


@dataclass
class _Flight:
    future: Any
    entry: Entry
    scene: Scene
    submitted: float
    started: bool = False
    done: bool = False      # its task finished (its reply is being fetched)


class ClusterPool:
    """The points of a run rendered on a Dask cluster (see the module notes); the interface of ``WorkerPool``."""

    def __init__(self, spec: SchedulerSpec, *, backend: str | None, options: RenderOptions, out: Path,
                 shared_fs: bool = False) -> None:
        self.spec = spec
        self.backend_spec = backend
        self.options = options
        self.out = Path(out)
        self.shared_fs = shared_fs
        self.backend_name = load_backend(backend).name
        self.token = uuid.uuid4().hex[:16]
        self.client: Any = None
        self.cluster: Any = None
        self.job: Any = None
        self.reports: dict[str, dict] = {}
        self._events: queue.Queue[tuple[str, str, Any]] = queue.Queue()
        self._flying: dict[str, _Flight] = {}
        self._by_id: dict[str, str] = {}
        self._pool: Any = None
        self._slots = (0, -1.0)
        self._quiet: list[tuple[logging.Logger, list[logging.Handler], bool]] = []

    # ---- connecting

    def connect(self) -> list[str]:
        """Connect, prepare the workers; the variants the accepted ones render with (the most common first).

        Raises
        ------
        ClusterError
            The scheduler cannot be reached, no worker joins, or every worker is refused.
        """
        try:
            from .remote import BatchPlugin, Identity, Job
        except ImportError as e:
            raise ClusterError(f"--scheduler needs Dask's distributed package (pip install 'dask[distributed]'): "
                               f"{e}") from None
        self._quiet_dask()
        self._open_client()
        staging, nonce = "", ""
        if self.shared_fs:
            staging, nonce = self._prepare_staging()
        self.job = Job(self.token, Identity.here(), self.backend_spec, self.options, local=bool(self.spec.local),
                       staging=staging, nonce=nonce)
        self.client.subscribe_topic(self.job.topic, self._on_event)
        try:
            answers = self.client.register_plugin(BatchPlugin(self.job), name=f"lightgap-batch-{self.token}")
        except Exception as e:
            raise ClusterError(f"{self.spec.where}: the workers cannot be prepared: {_text(e)}") from None
        self.reports = self._wait_for_workers(answers if isinstance(answers, Mapping) else {})
        accepted = {a: r for a, r in self.reports.items() if r.get("accepted")}
        counts = Counter(r["variant"] for r in accepted.values())
        log.info("%s: %d worker(s) ready (%s)", self.spec.where, len(accepted),
                 ", ".join(f"{v} ×{n}" for v, n in counts.most_common()))
        for address, r in sorted(accepted.items()):
            if r["variant"] == "scalar_rgb" and self.options.variant == "auto":
                log.warning("worker %s renders with Mitsuba's scalar_rgb variant (much slower): %s", address,
                            r.get("versions", {}).get("variant_reason", "no libLLVM >= 17 there"))
            if self.shared_fs and not r.get("shared"):
                log.warning("worker %s does not see %s: its results travel over the network", address, self.out)
        return [v for v, _ in counts.most_common()]

    def _open_client(self) -> None:
        import dask
        from distributed import Client

        direct = dask.config.get("distributed.client.direct-to-workers", None)
        # results travel from the worker that made them to this client, not through the scheduler
        direct = True if direct is None else bool(direct)
        timeout = _seconds("LIGHTGAP_DASK_TIMEOUT", 10.0)
        try:
            if self.spec.local:
                self.cluster = self._local_cluster()
                self.client = Client(self.cluster, direct_to_workers=direct, set_as_default=False)
            else:
                self.client = Client(self.spec.address, timeout=timeout, direct_to_workers=direct,
                                     set_as_default=False)
        except (OSError, TimeoutError, ValueError, RuntimeError) as e:
            raise ClusterError(f"cannot {'start' if self.spec.local else 'reach'} {self.spec.where}: "
                               f"{_text(e)}") from None

    def _local_cluster(self) -> Any:
        from distributed import LocalCluster

        from ..threads import thread_count

        threads = max(1, thread_count() // self.spec.local)  # as --jobs: each render measures with its share
        with _interrupts_ignored():  # the workers start ignoring Ctrl-C: the client stops them
            return LocalCluster(n_workers=self.spec.local, threads_per_worker=1, processes=True, host="127.0.0.1",
                                dashboard_address=None, memory_limit=0, silence_logs=logging.CRITICAL,
                                env={"LIGHTGAP_THREADS": os.environ.get("LIGHTGAP_THREADS", str(threads))})

    def _prepare_staging(self) -> tuple[str, str]:
        folder = staging_folder(self.out.resolve()) / self.token
        nonce = uuid.uuid4().hex
        try:
            folder.mkdir(parents=True, exist_ok=True)
            (folder / ".nonce").write_text(nonce, encoding="utf-8")
        except OSError as e:
            raise ClusterError(f"{folder}: cannot make the staging folder of --shared-fs: {e}") from None
        return str(folder), nonce

    def _wait_for_workers(self, answers: Mapping[str, Any]) -> dict[str, dict]:
        """Every worker's report, once at least one is accepted and the others have answered (or the wait ends)."""
        from .remote import worker_report

        wait = _seconds("LIGHTGAP_DASK_WAIT", 60.0)
        deadline = time.monotonic() + wait
        reports: dict[str, dict] = {}
        while True:
            try:
                raw = self.client.run(worker_report, self.token, on_error="return")
            except Exception as e:
                raise ClusterError(f"{self.spec.where}: the workers cannot be asked: {_text(e)}") from None
            reports = {a: _report(a, r, answers.get(a)) for a, r in raw.items()}
            accepted = [a for a, r in reports.items() if r.get("accepted")]
            waiting = [a for a, r in reports.items() if r.get("waiting")]
            if accepted and (not waiting or time.monotonic() > deadline):
                break
            if reports and not accepted and not waiting:
                raise ClusterError(f"no worker of {self.spec.where} can render this batch: "
                                   + "; ".join(f"{a}: {r['reason']}" for a, r in sorted(reports.items())))
            if time.monotonic() > deadline:
                what = "no worker joined" if not reports else "no worker was ready"
                raise ClusterError(f"{what} {self.spec.where} within {wait:.0f} s (LIGHTGAP_DASK_WAIT)")
            time.sleep(0.1)
        for address, r in sorted(reports.items()):
            if not r.get("accepted") and not r.get("waiting"):
                log.warning("worker %s is refused: %s", address, r["reason"])
        return reports

    # ---- running

    def start(self, count: int | None = None) -> None:
        """Nothing to start: the workers were prepared by :meth:`connect` (``WorkerPool``'s interface)."""

    def run(self, tasks: Sequence[Entry], *, on_start: Callable[[Entry], None],
            on_done: Callable[[Entry, Done], None], on_crash: Callable[[Entry, str], None],
            on_output: Callable[[Entry, str], None] | None = None) -> None:
        """Render every task on the cluster; each ends in exactly one ``on_done`` or ``on_crash`` call.

        Results are fetched in background threads (a fetch waits while Dask
        recomputes a result whose worker died before it was fetched) and
        written here, in this thread, one at a time.

        Raises
        ------
        ClusterLostError
            The scheduler was lost, or no worker was left for ``LIGHTGAP_DASK_WAIT``
            seconds; the points not finished are reported through ``on_crash`` first.
        """
        pending: deque[Entry] = deque(tasks)
        idle_since: float | None = None
        wait = _seconds("LIGHTGAP_DASK_WAIT", 60.0)
        while pending or self._flying:
            lost = self._lost()
            slots = 0 if lost else self._slot_count()
            idle_since = None if slots else (idle_since or time.monotonic())
            if lost or (idle_since is not None and time.monotonic() - idle_since > wait):
                reason = lost or (f"no worker of {self.spec.where} was left to render it for {wait:.0f} s "
                                  "(LIGHTGAP_DASK_WAIT)")
                self._fail_all(pending, on_crash, reason)
                raise ClusterLostError(reason)
            while pending and sum(not f.done for f in self._flying.values()) < slots:
                self._submit(pending.popleft(), on_crash)
            try:
                kind, key, payload = self._events.get(timeout=0.25)
            except queue.Empty:
                continue
            flight = self._flying.get(self._by_id.get(key, "") if kind == "start" else key)
            if flight is None:
                continue
            if not flight.started:
                flight.started = True
                on_start(flight.entry)
            if kind == "done" and not flight.done:
                flight.done = True
                self._fetcher().submit(self._fetch, flight)
            elif kind == "fetched":
                del self._flying[key]
                self._by_id.pop(flight.entry.id, None)
                if isinstance(payload, BaseException):
                    on_crash(flight.entry, self._failure(payload))
                else:
                    reply, fetch = payload
                    on_done(flight.entry, self._commit(flight.entry, flight, reply, fetch))

    def _submit(self, entry: Entry, on_crash: Callable[[Entry, str], None]) -> None:
        from .remote import PointTask, render_point

        try:
            scene = entry_scene(entry)  # as planned, unless the file changed since: its key then is the new one's
            files = _mesh_files(scene)
        except SceneError as e:
            on_crash(entry, str(e))
            return
        except (OSError, InputFileError) as e:
            on_crash(entry, f"cannot read its mesh files: {e}")
            return
        task = PointTask(entry, _thaw(scene.raw), str(scene.source), str(scene.base_dir), scene.digest, files)
        future = self.client.submit(render_point, self.token, task, key=f"lightgap-{entry.stem}-{uuid.uuid4().hex}",
                                    resources={self.job.resource: 1}, pure=False)
        self._flying[future.key] = _Flight(future, entry, scene, time.perf_counter())
        self._by_id[entry.id] = future.key
        future.add_done_callback(lambda f: self._events.put(("done", f.key, None)))

    def _fetcher(self) -> Any:
        if self._pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self._pool = ThreadPoolExecutor(max_workers=FETCHERS, thread_name_prefix="lightgap-fetch")
        return self._pool

    def _fetch(self, flight: _Flight) -> None:
        """In a fetcher thread: the reply of a finished point (straight from its worker), handed to the main thread."""
        t = time.perf_counter()
        try:
            payload: Any = (flight.future.result(), time.perf_counter() - t)
        except BaseException as e:  # the point's failure (KilledWorker, cancelled, the scheduler lost)
            payload = e
        self._events.put(("fetched", flight.future.key, payload))

    def _commit(self, entry: Entry, flight: _Flight, reply: Any, fetch: float) -> Done:
        """Check a worker's reply and write its files here (the only writer of the output folder)."""
        if reply.status != Status.RENDERED:
            return Done(Status.FAILED, reply.seconds, reply.reason or f"it failed on worker {reply.worker}")
        expected = cache_key(flight.scene, self.options, entry.label, reply.variant, self.backend_name)
        if reply.key != expected:
            return Done(Status.FAILED, reply.seconds,
                        f"worker {reply.worker} filed it under the cache key {reply.key[:12]}…, not {expected[:12]}… "
                        "as this client computes it: refused (different lightgap code there?)")
        written = dataclasses.replace(entry, key=expected)
        t = time.perf_counter()
        try:
            if reply.staged:
                commit_staged(self.out, written, Path(reply.staged))
            else:
                commit_files(self.out, written, reply.exr or b"", reply.json or b"")
        except ResultMismatch as e:
            return Done(Status.FAILED, reply.seconds, f"the files of worker {reply.worker} are refused: {e}")
        except OSError as e:
            return Done(Status.FAILED, reply.seconds, f"cannot write its results: {e}")
        commit = time.perf_counter() - t
        turnaround = time.perf_counter() - flight.submitted
        # what the distributed path adds to a point over one machine's worker (which renders and writes it too):
        # the submit and scheduling, the scene rebuilt, the files read back, the transfer, the checks and writes here
        made = reply.timings.get("render", 0.0) + reply.timings.get("write", 0.0)
        detail = {"worker": reply.worker, "variant": reply.variant, "bytes": reply.size, "fetch": fetch,
                  "commit": commit, "turnaround": turnaround, "overhead": max(0.0, turnaround - made),
                  **{f"worker_{k}": v for k, v in reply.timings.items()}}
        return Done(Status.RENDERED, reply.seconds, key=expected, detail=detail)

    def _failure(self, e: BaseException) -> str:
        from distributed.scheduler import KilledWorker

        if isinstance(e, KilledWorker):
            last = getattr(getattr(e, "last_worker", None), "address", "?")
            tries = int(getattr(e, "allowed_failures", 0) or 0) + 1
            return (f"the Dask workers died while rendering it ({tries} tries, the last on {last}: a native crash, "
                    "or the out-of-memory killer's SIGKILL; distributed.scheduler.allowed-failures bounds the tries)")
        lost = self._lost()
        if lost:
            return lost
        if type(e).__name__.endswith("CancelledError"):
            return f"cancelled by {self.spec.where}"
        return f"{type(e).__name__}: {e}"

    def _fail_all(self, pending: deque[Entry], on_crash: Callable[[Entry, str], None], reason: str) -> None:
        for key, flight in list(self._flying.items()):
            del self._flying[key]
            with contextlib.suppress(Exception):
                flight.future.cancel()
            on_crash(flight.entry, reason)
        while pending:
            on_crash(pending.popleft(), reason)

    def _lost(self) -> str:
        """Why the cluster is gone (empty while it is there)."""
        status = getattr(self.client, "status", "closed")
        if status in ("running", "newly-created"):
            return ""
        return (f"lost the connection to {self.spec.where} mid-run: not rendered (the finished points are kept; "
                "run again to render the rest)")

    def _slot_count(self) -> int:
        """Workers that announced this run's resource (refreshed at most once a second)."""
        n, at = self._slots
        now = time.monotonic()
        if now - at < 1.0:
            return n
        try:
            try:
                info = self.client.scheduler_info(n_workers=-1)
            except TypeError:  # an older distributed: every worker, always
                info = self.client.scheduler_info()
        except Exception:
            return 0
        res = self.job.resource
        n = sum(1 for w in (info.get("workers") or {}).values() if float((w.get("resources") or {}).get(res, 0)) > 0)
        self._slots = (n, now)
        return n

    def _on_event(self, event: Any) -> None:
        """A worker started a point (in the client's event loop thread: handed to the main thread)."""
        with contextlib.suppress(Exception):
            self._events.put(("start", str(event[1]["id"]), None))

    # ---- closing

    def close(self, *, now: bool = False) -> None:
        """Cancel what is still outstanding, let the workers go (the run's plugin removed), stop a LocalCluster."""
        client, self.client = self.client, None
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
        if client is not None:
            with contextlib.suppress(Exception):
                if self._flying:
                    client.cancel([f.future for f in self._flying.values()], force=True)
            self._flying.clear()
            if not self.spec.local and getattr(client, "status", "") == "running":
                with contextlib.suppress(Exception):
                    client.unregister_worker_plugin(f"lightgap-batch-{self.token}")
            with contextlib.suppress(Exception):
                client.close(timeout=5)
        cluster, self.cluster = self.cluster, None
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close(timeout=5)
        for logger, handlers, propagate in self._quiet:
            logger.handlers, logger.propagate = handlers, propagate
        self._quiet.clear()

    def _quiet_dask(self) -> None:
        """Dask's own log lines (reconnect attempts, worker restarts, their tracebacks) stay off the terminal.

        Dask gives several of its loggers a handler of its own (and no
        propagation): every logger of Dask, Tornado and asyncio is left without
        handlers and without propagation for the run (``LIGHTGAP_DEBUG=1``
        leaves them be).
        """
        if os.environ.get("LIGHTGAP_DEBUG", "").strip() not in ("", "0"):
            return
        names = [n for n in list(logging.Logger.manager.loggerDict)
                 if n.split(".")[0] in ("distributed", "dask", "tornado", "asyncio", "bokeh")]
        for name in sorted(set(names) | {"distributed", "tornado", "asyncio"}):
            logger = logging.getLogger(name)
            self._quiet.append((logger, list(logger.handlers), logger.propagate))
            logger.handlers = [logging.NullHandler()]
            logger.propagate = False

# --------------------------------------------------------------------------- helpers


def _report(address: str, raw: Any, answer: Any) -> dict:
    """A worker's report as the client reads it: ``accepted``, or ``waiting``, or the ``reason`` it cannot render."""
    if isinstance(raw, BaseException):
        why = _text(raw)
        if isinstance(answer, Mapping) and answer.get("status") == "error":
            why = _text(answer.get("exception")) or why
        return {"reason": f"it cannot run lightgap's batch code (is the same lightgap installed there?): {why}"}
    if not isinstance(raw, Mapping) or not raw.get("ready"):
        if isinstance(answer, Mapping) and answer.get("status") == "error":
            return {"reason": f"its set-up failed: {_text(answer.get('exception'))}"}
        return {"waiting": True, "reason": "still setting up"}
    if raw.get("refused"):
        return {"reason": str(raw["refused"])}
    return {"accepted": True, **dict(raw)}


def _text(e: Any) -> str:
    text = str(e).strip().splitlines()[0] if str(e).strip() else ""
    return f"{type(e).__name__}: {text}" if isinstance(e, BaseException) and text else (text or type(e).__name__)


def _thaw(value: Any) -> Any:
    """A scene's parsed table as plain dicts (its read-only mappings do not pickle)."""
    if isinstance(value, Mapping):
        return {k: _thaw(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(_thaw(v) for v in value)
    return value


def _file_names(value: Any) -> Iterator[str]:
    """Every ``file = "..."`` of a scene's table (the mesh files its shapes read)."""
    if isinstance(value, Mapping):
        for k, v in value.items():
            if k == "file" and isinstance(v, str):
                yield v
            else:
                yield from _file_names(v)
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _file_names(v)


def _mesh_files(scene: Scene) -> tuple:
    """The mesh files of ``scene``, with their bytes (a worker without them writes them into its scratch folder)."""
    import hashlib

    from ..limits import mesh_file_max_bytes, read_regular_file
    from .remote import MeshFile

    files = []
    for name in dict.fromkeys(_file_names(scene.raw)):
        path = os.path.realpath(os.path.join(scene.base_dir, name))
        data = read_regular_file(Path(path), mesh_file_max_bytes(), what="a mesh file")
        files.append(MeshFile(name, hashlib.sha256(data).hexdigest(), data))
    return tuple(files)


@contextlib.contextmanager
def _interrupts_ignored() -> Iterator[None]:
    """SIGINT ignored while worker processes are spawned (they inherit it), when this is the main thread."""
    try:
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
