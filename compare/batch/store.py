"""The output folder on disk: results and their hashes, the manifest, the marker, the temporaries.

Layout (see :mod:`compare.batch`): ``DIR/SCENE/STEM.exr`` and ``.json`` per
entry, ``DIR/batch.json`` the manifest, ``DIR/.lightgap`` the marker that
makes a folder lightgap's, ``DIR/.lightgap.lock`` held by the run writing it.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import logging
import os
import shutil
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import atomic_file, remove_stale_temporaries, write_text_atomic
from ..comparison import SceneResult
from ..exr import read_exr, write_exr
from ..jsonable import plain
from ..rows import FINISHED, Point, Status
from .outcomes import BatchError, BatchSummary, Outcome, OutputError
from .planning import Entry

log = logging.getLogger("compare.batch")

DEFAULT_OUT = Path("reports") / "latest"
MANIFEST = "batch.json"
#: The file that marks a folder as a lightgap output folder (lightgap writes and deletes only its own files
#: in a folder it marked, and refuses to write into a non-empty folder it did not mark).
MARKER = ".lightgap"
LOCK = ".lightgap.lock"
#: The folder of ``--shared-fs`` distributed runs: workers write each point there, the run moves it into place.
STAGING = ".lightgap-staging"
#: Suffixes of the files lightgap writes into an output folder (its temporaries end in one of these + .tmp).
OUTPUT_SUFFIXES = (".exr", ".json", ".csv", ".html", ".js", ".png")


# --------------------------------------------------------------------------- results

def entry_paths(out: Path, entry: Point) -> tuple[Path, Path]:
    """(EXR, JSON) paths of an entry (or of a row's point)."""
    folder = out / entry.name
    return folder / f"{entry.stem}.exr", folder / f"{entry.stem}.json"


def file_digest(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def is_cached(out: Path, entry: Entry) -> bool:
    """Whether the finished result of ``entry`` with its current key is on disk, intact.

    The ``.json`` must name the entry's key (or one of its ``alt_keys``) and
    the ``.exr`` must have the size and SHA-256 recorded when it was written: a
    truncated, corrupt or replaced EXR is rendered again.
    """
    return cached_key(out, entry) is not None


def cached_key(out: Path, entry: Entry) -> str | None:
    """The key under which ``entry``'s finished result is on disk, intact (see :func:`is_cached`), or None."""
    exr, js = entry_paths(out, entry)
    if not (exr.is_file() and js.is_file()):
        return None
    try:
        data = json.loads(js.read_text(encoding="utf-8"))
        recorded = data["files"]["exr"]
        key = data.get("cache_key")
        if (key in (entry.key, *entry.alt_keys) and exr.stat().st_size == recorded["bytes"]
                and file_digest(exr) == recorded["sha256"]):
            return str(key)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    return None


def write_result(out: Path, entry: Entry, result: SceneResult) -> None:
    """Write the EXR, then the JSON that marks the entry finished and records the EXR's hash (both atomically)."""
    exr, js = entry_paths(out, entry)
    attrs = result.exr_attributes()
    attrs["lightgap.cache_key"] = entry.key
    write_exr(exr, result.layers, attrs)
    summary = result.summary()
    summary["cache_key"] = entry.key
    summary["source"] = entry.source
    summary["stem"] = entry.stem
    summary["files"] = {"exr": {"name": exr.name, "bytes": exr.stat().st_size, "sha256": file_digest(exr)}}
    write_text_atomic(js, json.dumps(summary, indent=1, sort_keys=True) + "\n")


class ResultMismatch(ValueError):
    """A point's files handed over by a worker do not agree with each other or with the key expected."""


def _checked_record(entry: Entry, json_data: bytes, exr_bytes: int, exr_sha256: str | None) -> dict:
    """The JSON a worker wrote for ``entry``, checked: it names ``entry.key`` and the EXR's size (and hash)."""
    try:
        record = json.loads(json_data.decode("utf-8"))
        recorded = record["files"]["exr"]
        key, size, sha = record.get("cache_key"), recorded["bytes"], recorded["sha256"]
    except (UnicodeDecodeError, ValueError, KeyError, TypeError) as e:
        raise ResultMismatch(f"its JSON is unreadable: {e}") from None
    if key != entry.key:
        raise ResultMismatch(f"its JSON names the cache key {str(key)[:12]}…, not {entry.key[:12]}…")
    if size != exr_bytes or (exr_sha256 is not None and sha != exr_sha256):
        raise ResultMismatch(f"its EXR ({exr_bytes} bytes) is not the one its JSON records ({size} bytes)")
    return record


def commit_files(out: Path, entry: Entry, exr_data: bytes, json_data: bytes) -> None:
    """Write a point's files as a worker made them with :func:`write_result`: the EXR, then the JSON, atomically.

    The bytes are those :func:`write_result` wrote elsewhere (a Dask worker's
    staging folder), so the files are exactly what it would have written here.

    Raises
    ------
    ResultMismatch
        The JSON does not name ``entry.key``, or the EXR is not the one it records.
    OSError
        The folder cannot be written.
    """
    _checked_record(entry, json_data, len(exr_data), hashlib.sha256(exr_data).hexdigest())
    exr, js = entry_paths(out, entry)
    with atomic_file(exr, "wb") as f:
        f.write(exr_data)
    with atomic_file(js, "wb") as f:
        f.write(json_data)


def commit_staged(out: Path, entry: Entry, staged: Path) -> None:
    """Move a point's files written by :func:`write_result` under ``staged`` (in ``out``'s staging folder) into place.

    The EXR is renamed first, then the JSON (both were written atomically and
    fsynced by the worker), so the point is finished when its JSON appears.

    Raises
    ------
    ResultMismatch, OSError
        As :func:`commit_files`.
    """
    s_exr, s_js = entry_paths(staged, entry)
    json_data = s_js.read_bytes()
    _checked_record(entry, json_data, s_exr.stat().st_size, None)
    exr, js = entry_paths(out, entry)
    exr.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.replace(s_exr, exr)
    except OSError as e:
        if e.errno != errno.EXDEV:
            raise
        commit_files(out, entry, s_exr.read_bytes(), json_data)  # another file system: copied
        return
    os.replace(s_js, js)
    fd = os.open(exr.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def staging_folder(out: Path) -> Path:
    """Where Dask workers that share ``out``'s file system write points before this run moves them into place."""
    return out / STAGING


def remove_staging(out: Path) -> list[Path]:
    """Remove the staging folder of ``out`` (what workers of an interrupted distributed run left there)."""
    folder = staging_folder(out)
    if folder.is_symlink() or not folder.is_dir():
        return []
    left = [p for p in folder.rglob("*") if p.is_file()]
    shutil.rmtree(folder, ignore_errors=True)
    return left


def read_result(out: Path, entry: Entry, *, with_layers: bool = True) -> SceneResult:
    """Read a finished entry back (layers from the EXR, the rest from the JSON)."""
    exr, js = entry_paths(out, entry)
    summary = json.loads(js.read_text(encoding="utf-8"))
    layers = read_exr(exr)[0] if with_layers else {}
    return SceneResult.from_files(layers, summary)


# --------------------------------------------------------------------------- the folder


def os_reason(e: OSError) -> str:
    return e.strerror or str(e)


def prepare_output(out: Path) -> None:
    """Make ``out`` a lightgap output folder, or refuse: it must be new, empty, or marked as lightgap's.

    A folder written by an earlier lightgap (it has a ``batch.json`` manifest
    but no marker yet) is adopted.

    Raises
    ------
    OutputError
        ``out`` is a file, or cannot be created or written.
    BatchError
        ``out`` is a non-empty folder that lightgap did not write.
    """
    try:
        if out.exists() and not out.is_dir():
            raise OutputError(f"{out}: not a folder (a file of that name exists)")
        existed = out.is_dir()
        out.mkdir(parents=True, exist_ok=True)
        if (out / MARKER).is_file():
            return
        if existed:
            foreign = sorted(p.name for p in out.iterdir() if p.name != LOCK)
            if foreign and not _written_by_lightgap(out):
                raise BatchError(f"{out}: not a lightgap output folder: it holds {len(foreign)} file(s) or folder(s) "
                                 f"lightgap did not write (e.g. {foreign[0]!r}); give --out a new or empty folder")
        write_text_atomic(out / MARKER, json.dumps({
            "lightgap": __version__,
            "note": "a lightgap output folder: lightgap writes, replaces and deletes only its own files here"}) + "\n")
    except OSError as e:
        raise OutputError(f"{e.filename or out}: {os_reason(e)}") from None


def _written_by_lightgap(out: Path) -> bool:
    """Whether ``out`` holds the manifest of an earlier lightgap run (a folder from before the marker)."""
    try:
        doc = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(doc, dict) and isinstance(doc.get("entries"), dict) and isinstance(doc.get("runs"), list)


def _own_folders(out: Path, names: Sequence[str]) -> list[Path]:
    """The folders of ``out`` that lightgap writes: the root, and per scene its folder, data/ and thumbs/*."""
    folders = [out]
    for name in sorted(set(names)):
        scene = out / name
        folders += [scene, scene / "data", scene / "thumbs"]
        with contextlib.suppress(OSError):
            folders += [p for p in (scene / "thumbs").iterdir() if p.is_dir() and not p.is_symlink()]
    return folders


def clean_temporaries(out: Path, names: Sequence[str]) -> list[Path]:
    """Remove the temporaries of lightgap's own files that an interrupted run left in its own folders."""
    return remove_stale_temporaries(_own_folders(out, names), targets=OUTPUT_SUFFIXES)


# --------------------------------------------------------------------------- the manifest


def read_manifest(out: Path) -> dict:
    """``DIR/batch.json`` as a dict (empty when missing or unreadable)."""
    try:
        doc = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def kept_entries(out: Path, entries: Sequence[Entry], manifest: Mapping[str, Any]) -> list[Entry]:
    """Earlier runs' finished points of the scenes this run was not given, whose files are intact.

    A run given a subset of the scenes keeps the others' results in the folder
    and in the index (as ``kept``: not checked against their scene files in
    this run); a scene this run renders replaces all of its earlier points.
    """
    current = {e.name for e in entries}
    records = manifest.get("entries")
    if not isinstance(records, dict):
        records = {}
    kept = []
    for eid, rec in records.items():
        name, _, stem = str(eid).partition("/")
        if not isinstance(rec, dict) or rec.get("status") not in FINISHED or not stem or name in current:
            continue
        try:
            assignments = tuple((str(k), v) for k, v in rec.get("assignments") or ())
            e = Entry(name, str(rec["source"]), str(rec.get("label", "")), stem, assignments, key=str(rec["key"]),
                      description=str(rec.get("description", "")))
        except (KeyError, TypeError, ValueError):
            continue
        if is_cached(out, e):
            kept.append(e)
    return kept


def warn_replaced(entries: Sequence[Entry], manifest: Mapping[str, Any]) -> None:
    """Say so when a scene replaces the results of another file's scene of the same name in this folder."""
    records = manifest.get("entries")
    if not isinstance(records, dict):
        records = {}
    earlier: dict[str, str] = {}
    for eid, rec in records.items():
        if isinstance(rec, dict) and "/" in str(eid) and isinstance(rec.get("source"), str):
            earlier.setdefault(str(eid).partition("/")[0], rec["source"])
    warned = set()
    for e in entries:
        old = earlier.get(e.name)
        if e.error is None and old is not None and e.name not in warned and not _same_file(old, e.source):
            log.warning("scene %r from %s replaces the results of scene %r from %s in this folder",
                        e.name, e.source, e.name, old)
            warned.add(e.name)


def _same_file(a: str, b: str) -> bool:
    try:
        return Path(a).resolve() == Path(b).resolve()
    except (OSError, ValueError, RuntimeError):
        return a == b


def write_manifest(out: Path, entries: Sequence[Entry], outcomes: Mapping[str, Outcome], summary: BatchSummary,
                   t0: float, *, partial: bool) -> None:
    """``DIR/batch.json``: every entry's key and status, and a log of the runs (what each rendered)."""
    path = out / MANIFEST
    try:
        old = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        old = {}
    runs = [r for r in old.get("runs", []) if not r.get("in_progress")] if isinstance(old.get("runs"), list) else []
    def ids(status: Status) -> list[str]:
        return [o.entry.id for o in outcomes.values() if o.status == status]

    rendered = ids(Status.RENDERED)
    run = {
        "in_progress": partial,
        "interrupted": summary.interrupted,
        "rendered": rendered,
        "cached": ids(Status.CACHED),
        "kept": ids(Status.KEPT),
        "failed": {o.entry.id: o.reason for o in outcomes.values() if o.status == Status.FAILED},
        "render_seconds": sum(o.seconds for o in outcomes.values() if o.status == Status.RENDERED),
        "entry_seconds": {o.entry.id: {"render": o.seconds, "wall": o.wall, **o.detail} for o in outcomes.values()
                          if o.status == Status.RENDERED},
        "phases": dict(summary.phases),
        "wall_seconds": time.perf_counter() - t0,
        "lightgap": __version__,
        "pid": os.getpid(),
    }
    counts = dict(old.get("render_counts", {})) if isinstance(old.get("render_counts"), dict) else {}
    if not partial:
        for eid in rendered:
            counts[eid] = int(counts.get(eid, 0)) + 1
    doc = {
        "entries": {e.id: {"source": e.source, "label": e.label, "stem": e.stem,
                           "key": outcomes[e.id].entry.key if e.id in outcomes else e.key,
                           "assignments": [list(a) for a in e.assignments], "description": e.description,
                           "status": outcomes[e.id].status if e.id in outcomes else "pending"} for e in entries},
        "render_counts": counts,
        "runs": (runs + [run])[-50:],
    }
    write_text_atomic(path, json.dumps(plain(doc, finite=True), indent=1, sort_keys=True) + "\n")
