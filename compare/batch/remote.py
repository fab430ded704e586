"""What runs on a Dask worker: the batch's plugin (identity check, variant, readiness) and the task of one point.

The protocol between a client (:mod:`compare.batch.cluster`) and its workers
==========================================================================

1. The client registers a :class:`BatchPlugin` carrying a :class:`Job`: its
   :class:`Identity` (lightgap's version, the code fingerprint of the cache
   keys, the cache format, this protocol, the Mitsuba and Dr.Jit versions), the
   backend, the render options and ``--variant``. Dask runs its ``setup`` on
   every worker, those that join later and those a nanny restarts included.
2. ``setup`` compares the worker's identity with the client's: a worker whose
   code or versions differ is *refused* (a result must not enter the cache
   under the wrong key) and says why. An accepted worker activates its
   backend once (the Mitsuba variant, probed in a subprocess as on one
   machine: ``auto`` picks CUDA only on a worker started with a ``GPU``
   resource, else LLVM, else ``scalar_rgb``), then announces the Dask resource
   ``lightgap-TOKEN`` = 1. Every task asks for one unit of it, so only accepted
   workers render, one point at a time each.
3. The client asks each worker for its :func:`worker_report` (accepted or the
   reason it was refused, its variant and versions) and plans with the
   variants reported.
4. Per point the client submits :func:`render_point` with a
   :class:`PointTask`: the entry, the point's scene as parsed (a few KB) and
   the bytes of its mesh files, so a worker needs no scene file. The worker
   logs a ``lightgap-TOKEN`` event when it starts (the client's progress),
   rebuilds the scene (its digest must be the client's), renders it through
   :class:`~compare.batch.points.PointRenderer` and writes it with
   :func:`~compare.batch.store.write_result` — the single machine's writer —
   into a staging folder: its own scratch folder, or, with ``--shared-fs``,
   the output folder's staging folder, which the client moves into place.
5. The :class:`PointReply` carries the status, the cache key (recomputed with
   the worker's variant), the variant, the timings and either the files'
   bytes (the EXR as written: lossless ZIP-compressed, so what travels is what
   is stored) or where they were staged. The client checks the key against
   its own and writes the files atomically.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import glob
import hashlib
import logging
import os
import shutil
import signal
import tempfile
import threading
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from distributed import get_worker
from distributed.diagnostics.plugin import WorkerPlugin

from .. import __version__
from ..errors import SceneError
from ..presets import RenderOptions
from ..rows import Status
from ..scene import Scene, scene_from_dict
from .planning import CACHE_FORMAT, Entry, code_fingerprint
from .points import PointRenderer
from .store import entry_paths, write_result

logger = logging.getLogger("compare.batch")

#: Bumped whenever the client ↔ worker messages below change meaning.
PROTOCOL = 1


@dataclass(frozen=True)
class Identity:
    """What a result's cache key depends on besides the scene and the options: it must match client and worker."""

    lightgap: str
    code: str
    cache_format: int
    protocol: int
    mitsuba: str
    drjit: str

    @classmethod
    def here(cls) -> Identity:
        return cls(__version__, code_fingerprint(), CACHE_FORMAT, PROTOCOL, _version("mitsuba"), _version("drjit"))

    def differences(self, client: Identity) -> list[str]:
        """What differs from ``client``'s, in words (empty when nothing does)."""
        out = []
        for name, what in (("lightgap", "lightgap version"), ("mitsuba", "Mitsuba version"),
                           ("drjit", "Dr.Jit version"), ("cache_format", "cache format"),
                           ("protocol", "batch protocol"), ("code", "lightgap code (the cache keys' fingerprint)")):
            mine, theirs = getattr(self, name), getattr(client, name)
            if mine != theirs:
                if name == "code":
                    mine, theirs = f"{mine[:12]}…", f"{theirs[:12]}…"
                out.append(f"{what} {mine} here, {theirs} on the client")
        return out


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


@dataclass(frozen=True)
class Job:
    """What the client's plugin tells every worker: who the client is and how to render."""

    token: str
    identity: Identity
    backend: str | None
    options: RenderOptions
    local: bool = False         # the workers of this run's own LocalCluster
    staging: str = ""           # --shared-fs: the output folder's staging folder for this run
    nonce: str = ""             # what the client wrote there (a worker that reads it sees the folder)

    @property
    def resource(self) -> str:
        return resource_name(self.token)

    @property
    def topic(self) -> str:
        return f"lightgap-{self.token}"


def resource_name(token: str) -> str:
    """The Dask resource an accepted worker of run ``token`` announces (each task asks for one unit)."""
    return f"lightgap-{token}"


@dataclass(frozen=True)
class MeshFile:
    """A mesh file a scene names: its name as written in the scene, its SHA-256 and its bytes."""

    name: str
    sha256: str
    data: bytes


@dataclass(frozen=True)
class PointTask:
    """One point to render: the entry and its scene as parsed (and the files it reads)."""

    entry: Entry
    raw: dict
    source: str
    base_dir: str
    digest: str
    files: tuple[MeshFile, ...] = ()


@dataclass
class PointReply:
    """What a worker hands back for one point: the files' bytes (or where they are staged) and how it went."""

    status: Status
    seconds: float = 0.0
    reason: str = ""
    key: str = ""
    variant: str = ""
    worker: str = ""
    exr: bytes | None = None
    json: bytes | None = None
    staged: str = ""
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def size(self) -> int:
        """Bytes of the files that travel (0 when staged on a shared file system)."""
        return len(self.exr or b"") + len(self.json or b"")


# --------------------------------------------------------------------------- the worker's state


@dataclass
class WorkerState:
    """One run's state in one worker process."""

    job: Job
    refused: str = ""
    renderer: PointRenderer | None = None
    versions: dict[str, str] = field(default_factory=dict)
    shared: bool = False
    scratch: str = ""
    gpu: bool = False

    @property
    def variant(self) -> str:
        return self.versions.get("variant", "")


#: Each run's state, by token (a worker may serve several clients' runs over its life).
_STATES: dict[str, WorkerState] = {}
#: One point renders at a time in a worker process, whatever its thread count (the renderers use every core).
_RENDER_LOCK = threading.Lock()
#: The run whose variant the process has active (Mitsuba's variant is global to the process).
_ACTIVE: list[str] = [""]


def prepare_worker(job: Job, *, gpu: bool, local_directory: str) -> WorkerState:
    """Check this worker against the client, activate its backend, find the staging folder (runs once per run)."""
    state = WorkerState(job, gpu=gpu)
    differences = Identity.here().differences(job.identity)
    if differences:
        state.refused = ("its " + "; ".join(differences) + " (a result must not enter the cache under "
                         "another code's key: install the client's lightgap there)")
        return state
    try:
        renderer = PointRenderer(job.backend, job.options)
        state.versions = _activate(renderer, job.options.variant, gpu)
    except Exception as e:  # an unusable variant, a backend that cannot load: this worker cannot render
        state.refused = f"it cannot render: {type(e).__name__}: {e}"
        return state
    state.renderer = renderer
    _ACTIVE[0] = job.token
    if job.staging:
        with contextlib.suppress(OSError, UnicodeDecodeError):
            state.shared = (Path(job.staging) / ".nonce").read_text(encoding="utf-8") == job.nonce
    state.scratch = tempfile.mkdtemp(prefix="lightgap-", dir=_scratch_base(local_directory))
    return state


def _activate(renderer: PointRenderer, requested: str, gpu: bool) -> dict[str, str]:
    """Activate with ``--variant``; ``auto`` takes the GPU only where the worker declares a ``GPU`` resource."""
    if requested != "auto" or gpu or not _machine_has_gpu():
        return renderer.activate(requested)
    from ..errors import VariantError

    try:
        return renderer.activate("llvm_ad_rgb")
    except VariantError:
        return renderer.activate("scalar_rgb")


def _machine_has_gpu() -> bool:
    return os.path.exists("/dev/nvidiactl") or bool(glob.glob("/dev/nvidia[0-9]*"))


def _scratch_base(local_directory: str) -> str | None:
    """A memory-backed folder for the files that travel, when there is one; else the worker's own folder."""
    shm = "/dev/shm"
    if os.path.isdir(shm) and os.access(shm, os.W_OK):
        return shm
    return local_directory if local_directory and os.path.isdir(local_directory) else None


def worker_report(token: str) -> dict[str, Any]:
    """This worker's answer for run ``token`` (what ``Client.run`` collects): ready, refused (why), variant."""
    state = _STATES.get(token)
    if state is None:
        return {"ready": False}
    return {"ready": True, "refused": state.refused, "variant": state.variant, "versions": dict(state.versions),
            "shared": state.shared, "gpu": state.gpu, "pid": os.getpid()}


class BatchPlugin(WorkerPlugin):
    """Prepares a worker for one run (see the module notes) and announces it ready with the run's resource."""

    def __init__(self, job: Job) -> None:
        self.job = job

    async def setup(self, worker: Any) -> None:
        if self.job.local:
            _ignore_interrupts()  # Ctrl-C at the terminal is the client's to handle: it stops its own workers
        gpu = float(worker.state.total_resources.get("GPU", 0)) > 0
        state = await asyncio.to_thread(prepare_worker, self.job, gpu=gpu,
                                        local_directory=str(getattr(worker, "local_directory", "") or ""))
        _STATES[self.job.token] = state
        if state.refused:
            logger.warning("lightgap: this worker is refused for the batch of %s: %s", self.job.token, state.refused)
            return
        await worker.set_resources(**{self.job.resource: 1})
        _reconsider_waiting_tasks(worker)

    async def teardown(self, worker: Any) -> None:
        state = _STATES.pop(self.job.token, None)
        if state is None:
            return
        if not state.refused:
            with contextlib.suppress(Exception):
                await worker.set_resources(**{self.job.resource: 0})
        if state.scratch:
            shutil.rmtree(state.scratch, ignore_errors=True)


def _reconsider_waiting_tasks(worker: Any) -> None:
    """Have the scheduler look again at the tasks that found no worker with this run's resource.

    Dask's scheduler re-examines its ``no-worker`` tasks when a worker joins or
    starts running, not when a worker announces a resource; a point waiting for
    a worker (every one of them restarted after a crash) would wait forever. A
    pause and resume right away is such a start (nothing runs here yet).
    """
    from distributed.core import Status as DaskStatus

    with contextlib.suppress(Exception):
        if worker.status == DaskStatus.running:
            worker.status = DaskStatus.paused
            worker.status = DaskStatus.running


def _ignore_interrupts() -> None:
    with contextlib.suppress(ValueError, OSError):  # only the main thread may set handlers
        signal.signal(signal.SIGINT, signal.SIG_IGN)


# --------------------------------------------------------------------------- one point


def render_point(token: str, task: PointTask) -> PointReply:
    """Render one point on this worker and hand back its files (see the module notes)."""
    state = _STATES.get(token)
    if state is None or state.renderer is None:
        raise RuntimeError(f"this worker was not prepared for the batch {token}: "
                           f"{state.refused if state is not None else 'its plugin did not run'}")
    worker = get_worker()
    with contextlib.suppress(Exception):
        worker.log_event(state.job.topic, {"id": task.entry.id})
    with _RENDER_LOCK:
        if _ACTIVE[0] != token:  # another run's variant was made active since: make this one's active again
            state.renderer.backend.activate(state.variant or state.job.options.variant)
            _ACTIVE[0] = token
        return _render(state, task, worker.address)


def _render(state: WorkerState, task: PointTask, address: str) -> PointReply:
    assert state.renderer is not None
    reply = PointReply(Status.FAILED, variant=state.variant, worker=address)
    t0 = time.perf_counter()
    try:
        scene = task_scene(task, state.scratch)
    except SceneError as e:
        reply.reason = str(e)
        return reply
    t_scene = time.perf_counter()
    rendered = state.renderer.render(task.entry, scene)
    t1 = time.perf_counter()
    reply.seconds, reply.reason, reply.key = rendered.seconds, rendered.reason, rendered.key
    if rendered.result is None:
        return reply
    entry = dataclasses.replace(task.entry, key=rendered.key)
    root = Path(state.job.staging if state.shared else tempfile.mkdtemp(dir=state.scratch))
    try:
        write_result(root, entry, rendered.result)  # what one machine's worker does too (the EXR encoded)
        t2 = time.perf_counter()
        if state.shared:
            reply.staged = str(root)
        else:
            exr, js = entry_paths(root, entry)
            reply.exr, reply.json = exr.read_bytes(), js.read_bytes()
    except OSError as e:
        reply.reason = f"the worker cannot write its results: {e}"
        return reply
    finally:
        if not state.shared:
            shutil.rmtree(root, ignore_errors=True)
    reply.status = Status.RENDERED
    t3 = time.perf_counter()
    reply.timings = {"scene": t_scene - t0, "render": t1 - t_scene, "write": t2 - t1, "read": t3 - t2,
                     "pack": t3 - t1}
    return reply


def task_scene(task: PointTask, scratch: str) -> Scene:
    """The point's scene rebuilt on this worker (its mesh files from the task where this worker lacks them)."""
    base = Path(task.base_dir)
    if task.files and not all(_present(base, f) for f in task.files):
        base = _materialize(task.files, Path(scratch or tempfile.gettempdir()))
    scene = scene_from_dict(task.raw, source=task.source, base_dir=base)
    if scene.digest != task.digest:
        raise SceneError.single(task.source, "", "the scene reads differently on this worker than on the client "
                                                 f"(digest {scene.digest[:12]}…, not {task.digest[:12]}…)")
    return scene


_SHA_CACHE: dict[tuple[str, int, int], str] = {}


def _present(base: Path, f: MeshFile) -> bool:
    """Whether the scene's folder here holds the mesh file, with the same bytes (a shared or copied tree)."""
    try:
        path = os.path.realpath(os.path.join(base, f.name))
        st = os.stat(path)
        key = (path, st.st_size, st.st_mtime_ns)
        if key not in _SHA_CACHE:
            with open(path, "rb") as fh:
                _SHA_CACHE[key] = hashlib.sha256(fh.read()).hexdigest()
        return _SHA_CACHE[key] == f.sha256
    except (OSError, ValueError):
        return False


def _materialize(files: tuple[MeshFile, ...], scratch: Path) -> Path:
    """Write the mesh files into a folder laid out as the scene names them; returns the scene's folder there."""
    names = [os.path.normpath(f.name) for f in files]
    absolute = [f.name for f, n in zip(files, names, strict=True) if os.path.isabs(n)]
    if absolute:
        raise SceneError.single("<worker>", "objects.file", f"mesh file {absolute[0]!r} is not on this worker (an "
                                "absolute path: name it relative to the scene file, or share the files)")
    depth = max(_leading_parents(n) for n in names)
    tag = hashlib.sha256("".join(f"{n}\0{f.sha256}\0" for f, n in zip(files, names, strict=True)).encode())
    root = scratch / "meshes" / tag.hexdigest()[:16]
    base = root.joinpath(*(["up"] * depth))
    for f, n in zip(files, names, strict=True):
        path = Path(os.path.normpath(base / n))
        if path.is_file() and path.stat().st_size == len(f.data):
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_bytes(f.data)
        os.replace(tmp, path)
    base.mkdir(parents=True, exist_ok=True)
    return base


def _leading_parents(name: str) -> int:
    """How many ``..`` a normalised relative path starts with (how far above the scene's folder it reaches)."""
    parts = Path(name).parts
    n = 0
    while n < len(parts) and parts[n] == "..":
        n += 1
    return n
