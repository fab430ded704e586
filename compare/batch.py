"""Batch runs: every scene × sweep point rendered, measured, cached and reported.

``lightgap run [FILES...]`` (wired by :mod:`compare.cli` to :func:`add_arguments`
and :func:`run_command`) renders each scene file (default: every scene in
``scenes/``) at each point of its sweep through :func:`compare.pipeline.render_scene`
and writes, under ``--out`` (default ``reports/latest``)::

    DIR/SCENE/SCENE.exr            every layer (multi-layer OpenEXR, see compare.exr)
    DIR/SCENE/SCENE.json           its metrics, per-object table, metadata, cache key
    DIR/SCENE/SCENE@LABEL.exr      … one pair per sweep point
    DIR/SCENE/index.html           the scene's page (viewer, charts), data in DIR/SCENE/data/
    DIR/metrics.json, metrics.csv  every metric of every scene
    DIR/index.html                 the sortable table of scenes
    DIR/batch.json                 the manifest: cache keys, what each run rendered, timings

Only one run may write a folder at a time (a lock file, ``DIR/.lightgap.lock``).

Caching
    Each result is stored with a key: a hash of the scene at that point
    (``scene.digest``: its TOML content and its mesh files), the render
    options, the sweep label, the Mitsuba variant, the backend, the package
    version and the code that renders and measures (:func:`code_fingerprint`:
    the package's sources other than the batch runner, the command line and
    the report, plus the Mitsuba and Dr.Jit versions). A result whose
    ``.json`` holds the same key (and whose ``.exr`` exists) is not rendered
    again; a change to a renderer or a metric renders everything again.

Interruption
    Every file is written to a temporary name in its directory, fsynced and
    renamed (:func:`compare.exr.atomic_file`; the report's thumbnails and
    viewer data, rebuilt from the results when missing, are renamed without
    the fsync); the ``.exr`` of a point is
    written before its ``.json``, so a point is finished exactly when its
    ``.json`` names its key. Ctrl-C (SIGINT) or SIGTERM stops after the files
    of the finished points (and the report of those) are written; a killed
    run leaves at most a hidden temporary file, removed by the next run,
    which resumes where the last one stopped.

Sweeps
    A scene file may declare one sweep (validated by :mod:`compare.scene`)::

        [sweep]
        key = "materials.shiny.exponent"   # any key path
        values = [1, 4, 16, 64, 256]       # any TOML values
        labels = ["n=1", "n=4", "n=16", "n=64", "n=256"]   # optional, distinct

    ``--sweep KEY=V1,V2,...`` (repeatable: the points are the Cartesian
    product) replaces the files' own sweeps; values are TOML values.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import fcntl
import functools
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import signal
import sys
import time
import tomllib
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence, TextIO

from . import __version__
from .errors import SceneError, SceneIssue
from .exr import atomic_file, read_exr, remove_stale_temporaries, write_exr, write_text_atomic
from .text import csv_safe, terminal_safe
from .workers import WorkerInitError, WorkerPool
from .pipeline import (KEY_METRICS, PipelineError, RenderOptions, SceneResult, load_backend, render_scene,
                       to_json)

log = logging.getLogger("compare.batch")

#: Bumped whenever the stored results change meaning; part of every cache key.
CACHE_FORMAT = 2
DEFAULT_OUT = Path("reports") / "latest"
DEFAULT_SCENES = Path("scenes")
MANIFEST = "batch.json"

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130


class BatchError(RuntimeError):
    """The batch cannot run at all (bad arguments, output folder locked by another run or not lightgap's)."""


class OutputError(BatchError):
    """The output folder cannot be written: a file of that name, no permission, read-only, full.

    The message is ``PATH: reason``.
    """


#: The file that marks a folder as a lightgap output folder (lightgap writes and deletes only its own files
#: in a folder it marked, and refuses to write into a non-empty folder it did not mark).
MARKER = ".lightgap"
LOCK = ".lightgap.lock"
#: Suffixes of the files lightgap writes into an output folder (its temporaries end in one of these + .tmp).
OUTPUT_SUFFIXES = (".exr", ".json", ".csv", ".html", ".js", ".png")


# --------------------------------------------------------------------------- sweeps


@dataclass(frozen=True)
class SweepSpec:
    """One swept key path and its values (from ``--sweep`` or a scene's ``[sweep]`` table)."""

    key: str
    values: tuple[Any, ...]
    labels: tuple[str, ...]


def _value_text(value: Any) -> str:
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"))


def default_label(key: str, value: Any) -> str:
    """``materials.shiny.exponent``, 16 → ``exponent=16`` (the last part of the key path)."""
    from .scene import parse_key_path

    last = parse_key_path(key)[-1]
    text = _value_text(value)
    if len(text) > 24:
        text = "#" + hashlib.sha256(text.encode()).hexdigest()[:6]
    return f"{last}={text}"


def _split_top_level(text: str) -> list[str]:
    parts, depth, quote, cur = [], 0, None, []
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur).strip())
    return parts


def _toml_value(text: str) -> Any:
    return tomllib.loads(f"v = {text}")["v"]


def _short(text: str, limit: int = 60) -> str:
    """``repr`` of a command-line text, shortened for a message."""
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def parse_sweep(text: str) -> SweepSpec:
    """Parse ``KEY=V1,V2,...``; each value is a TOML value (a bare word is taken as a string).

    Examples
    --------
    >>> parse_sweep("materials.white.exponent=1,4,16").values
    (1, 4, 16)
    >>> parse_sweep("lights[0].position=[0,1,0],[0,2,0]").values
    ([0, 1, 0], [0, 2, 0])

    Raises
    ------
    ValueError
        Malformed key path or value list; the message quotes the bad part.
    """
    from .scene import parse_key_path

    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise ValueError(f"--sweep {_short(text)}: expected KEY=V1,V2,... (e.g. materials.white.exponent=1,4,16)")
    parse_key_path(key)
    if parse_key_path(key)[0] in ("name", "sweep"):
        raise ValueError(f"--sweep {_short(text)}: {key!r} cannot be swept")
    try:
        values = tuple(tomllib.loads(f"v = [{rest}]")["v"])
    except RecursionError:
        raise ValueError(f"--sweep {_short(text)}: the values are nested too deeply") from None
    except tomllib.TOMLDecodeError:
        values = []
        for part in _split_top_level(rest):
            if not part:
                raise ValueError(f"--sweep {_short(text)}: empty value in the list") from None
            try:
                values.append(_toml_value(part))
            except RecursionError:
                raise ValueError(f"--sweep {_short(text)}: the values are nested too deeply") from None
            except tomllib.TOMLDecodeError:
                if re.fullmatch(r"[A-Za-z0-9_.+-]+", part):
                    values.append(part)  # a bare word: a string
                else:
                    raise ValueError(f"--sweep {_short(text)}: {part!r} is not a TOML value") from None
        values = tuple(values)
    if not values:
        raise ValueError(f"--sweep {_short(text)}: no values")
    labels = tuple(default_label(key, v) for v in values)
    if len(set(labels)) != len(labels):
        labels = tuple(f"{lab}#{i}" for i, lab in enumerate(labels))
    return SweepSpec(key, values, labels)


def check_sweep_product(sweeps: Sequence[SweepSpec]) -> None:
    """Refuse ``--sweep`` options whose Cartesian product has more points than a scene's sweep may.

    Raises
    ------
    ValueError
        Naming the product's size and :data:`compare.scene.MAX_SWEEP_POINTS`.
    """
    from .scene import MAX_SWEEP_POINTS

    points = math.prod(len(s.values) for s in sweeps) if sweeps else 1
    if points > MAX_SWEEP_POINTS:
        sizes = " × ".join(str(len(s.values)) for s in sweeps)
        raise ValueError(f"--sweep: {sizes} = {points} points per scene, more than {MAX_SWEEP_POINTS} "
                         "(each is a whole scene rendered); sweep fewer values")


# --------------------------------------------------------------------------- planning


@dataclass(frozen=True)
class Entry:
    """One scene at one sweep point: what to render and where it goes.

    Attributes
    ----------
    name : str
        Scene name (its output folder).
    source : str
        The scene file.
    label : str
        Sweep label; ``""`` without a sweep.
    stem : str
        Output file stem: ``SCENE`` or ``SCENE@LABEL`` (file-name safe).
    assignments : tuple of (key, value)
        The sweep point: key paths and the values they take.
    key : str
        Cache key (see the module notes); empty for an invalid entry.
    digest : str
        ``scene.digest`` of the point when it was planned (a worker that finds
        the file changed computes the key of what it rendered).
    error : str or None
        Why this entry cannot be rendered (invalid file or sweep point).
    """

    name: str
    source: str
    label: str = ""
    stem: str = ""
    assignments: tuple[tuple[str, Any], ...] = ()
    key: str = ""
    error: str | None = None
    description: str = ""
    digest: str = ""

    @property
    def id(self) -> str:
        """``NAME/STEM`` (an invalid entry: ``SOURCE::STEM``, which cannot clash with a valid one)."""
        return f"{self.name}/{self.stem}" if self.error is None else f"{self.source}::{self.stem}"

    @property
    def sweep(self) -> dict | None:
        if not self.assignments:
            return None
        if len(self.assignments) == 1:
            k, v = self.assignments[0]
            return {"key": k, "value": v, "label": self.label}
        return {"key": [k for k, _ in self.assignments], "value": [v for _, v in self.assignments],
                "label": self.label}


_SAFE = re.compile(r"[^a-z0-9._=,+-]+")
#: Longest sweep-label part of an output stem (the file names stay well under every file system's limit).
_STEM_LABEL_MAX = 80


def safe_stem(name: str, label: str) -> str:
    """The output stem of a sweep point: ``NAME@LABEL``, unique by construction.

    A label that is already file-name safe (lowercase letters, digits and
    ``. _ = , + -``, at most 80 characters, not starting with a dot) is used
    as it is; any other has its unsafe characters replaced, is shortened, and
    gets ``~`` and the first 8 hex digits of the SHA-256 of the exact label,
    so two different labels never share a stem (``~`` never appears in a
    label used as it is), on case-insensitive file systems too.

    >>> safe_stem("s", "n=16"), safe_stem("s", "a "), safe_stem("s", "a"), safe_stem("s", "A")
    ('s@n=16', 's@a~6583dcd6', 's@a', 's@a~559aead0')
    """
    if not label:
        return name
    text = _SAFE.sub("_", label.lower()).strip("._")[:_STEM_LABEL_MAX] or "point"
    if text != label:
        text += "~" + hashlib.sha256(label.encode("utf-8")).hexdigest()[:8]
    return f"{name}@{text}"


def _load_base(source: str):
    """The scene of a file without its own sweep applied (and that sweep)."""
    from .scene import load_scene

    return load_scene(source)


def point_scene(source: str, assignments: Sequence[tuple[str, Any]], label: str = "", *, base=None):
    """The scene of ``source`` (or the already loaded ``base``) at a sweep point.

    Raises
    ------
    SceneError
        The file is invalid, or the point makes it invalid; the issues name the point.
    """
    from .scene import with_value

    scene = base if base is not None else _load_base(source)
    for key, value in assignments:
        try:
            scene = with_value(scene, key, value)
        except SceneError as e:
            where = f"{source} [sweep point {label or f'{key}={_value_text(value)}'}]"
            raise SceneError([SceneIssue(where, i.path if i.path != "sweep.key" else key, i.message)
                              for i in e.issues]) from None
    return scene


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Hash of the code a result depends on: the package sources that render and measure, and Mitsuba's version.

    The batch runner, the command line and the report only move results around,
    so changing them keeps the cache.
    """
    from importlib import metadata

    package = Path(__file__).resolve().parent
    skip = {package / "batch.py", package / "cli.py", package / "__main__.py"}
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        if path in skip or (package / "report") in path.parents:
            continue
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    for dist in ("mitsuba", "drjit"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            h.update(f"{dist}={metadata.version(dist)}".encode())
    return h.hexdigest()


def cache_key(scene, options: RenderOptions, label: str, variant: str, backend: str) -> str:
    """Hash of everything a result depends on (see the module notes)."""
    payload = {"format": CACHE_FORMAT, "lightgap": __version__, "code": code_fingerprint(), "scene": scene.digest,
               "options": options.to_dict(), "label": label, "variant": variant, "backend": backend}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def expand_files(files: Sequence[str | Path]) -> tuple[list[Path], list[SceneIssue]]:
    """Scene files from the arguments (directories give their ``*.toml``; default ``scenes/``), and the
    arguments that are none (missing, unreadable, not a regular file: see
    :func:`compare.scene.expand_scene_paths`); a file given twice is listed once."""
    from .scene import expand_scene_paths

    return expand_scene_paths(list(files) if files else [DEFAULT_SCENES])


def plan(files: Sequence[str | Path], options: RenderOptions, *, sweeps: Sequence[SweepSpec] = (),
         variant: str = "", backend: str = "mitsuba") -> list[Entry]:
    """Every entry (scene × sweep point) of a batch, with its cache key or its error.

    Invalid files and invalid sweep points become entries with ``error`` set;
    they do not stop the others.
    """
    entries: list[Entry] = []
    names: dict[str, str] = {}
    paths, issues = expand_files(files)
    for issue in issues:
        entries.append(Entry(name=Path(issue.file).stem or "?", source=issue.file, stem=Path(issue.file).stem,
                             error=str(issue)))
    for path in paths:
        source = str(path)
        try:
            base = _load_base(source)
        except SceneError as e:
            entries.append(Entry(name=path.stem, source=source, stem=path.stem, error=str(e)))
            continue
        if base.name in names and names[base.name] != source:
            entries.append(Entry(name=base.name, source=source, stem=base.name,
                                 error=f"{source}: name: scene name {base.name!r} is already used by {names[base.name]}"))
            continue
        names[base.name] = source
        for warning in base.warnings:
            log.warning("%s: %s: %s", warning.file, warning.path, warning.message)
        if sweeps:
            specs = list(sweeps)
        elif base.sweep is not None:
            specs = [SweepSpec(base.sweep.key, tuple(base.sweep.values), tuple(base.sweep.labels))]
        else:
            specs = []
        points: list[tuple[str, tuple[tuple[str, Any], ...]]] = [("", ())]
        if specs:
            points = []
            for combo in itertools.product(*[list(zip(s.labels, s.values)) for s in specs]):
                label = ",".join(lab for lab, _ in combo)
                points.append((label, tuple((s.key, v) for s, (_, v) in zip(specs, combo))))
        for label, assignments in points:
            stem = safe_stem(base.name, label)  # distinct labels give distinct stems
            try:
                scene = point_scene(source, assignments, label, base=base) if assignments else base
            except SceneError as e:
                entries.append(Entry(base.name, source, label, stem, assignments, error=str(e),
                                     description=base.description))
                continue
            # the quality preset is applied (and the result validated) when the point is rendered:
            # it is a function of the point's scene and the options, which the key covers
            entries.append(Entry(base.name, source, label, stem, assignments,
                                 key=cache_key(scene, options, label, variant, backend),
                                 description=base.description, digest=scene.digest))
    return entries


# --------------------------------------------------------------------------- results on disk


def entry_paths(out: Path, entry: Entry) -> tuple[Path, Path]:
    """(EXR, JSON) paths of an entry."""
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

    The ``.json`` must name the entry's key and the ``.exr`` must have the size
    and SHA-256 recorded when it was written: a truncated, corrupt or replaced
    EXR is rendered again.
    """
    exr, js = entry_paths(out, entry)
    if not (exr.is_file() and js.is_file()):
        return False
    try:
        data = json.loads(js.read_text(encoding="utf-8"))
        recorded = data["files"]["exr"]
        return (data.get("cache_key") == entry.key and exr.stat().st_size == recorded["bytes"]
                and file_digest(exr) == recorded["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return False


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


def read_result(out: Path, entry: Entry, *, with_layers: bool = True) -> SceneResult:
    """Read a finished entry back (layers from the EXR, the rest from the JSON)."""
    exr, js = entry_paths(out, entry)
    summary = json.loads(js.read_text(encoding="utf-8"))
    layers = read_exr(exr)[0] if with_layers else {}
    return SceneResult.from_files(layers, summary)


# --------------------------------------------------------------------------- rendering


class Status(StrEnum):
    """What happened to a scene point in a run (its ``status`` in ``batch.json``, the tables and the report)."""

    RENDERED = "rendered"  # rendered and measured in this run
    CACHED = "cached"      # its result on disk is current (same cache key, intact files): not rendered again
    KEPT = "kept"          # an earlier run's result of a scene this run was not given: kept, not checked again
    FAILED = "failed"      # invalid, or its render failed (the reason says which and why)


#: The statuses whose result files are on disk and shown.
FINISHED = (Status.RENDERED, Status.CACHED, Status.KEPT)


@dataclass
class Outcome:
    """What happened to one entry in this run."""

    entry: Entry
    status: Status
    seconds: float = 0.0           # render (+ measure) time, as the pipeline reports it
    wall: float = 0.0              # wall time of the whole entry, writing included
    reason: str = ""


@dataclass
class BatchSummary:
    """The outcome of :func:`run_batch`.

    Attributes
    ----------
    outcomes : list of Outcome
        One per entry, in plan order (entries not reached when interrupted are absent).
    interrupted : bool
        Stopped by Ctrl-C / SIGTERM.
    report_error : str
        ``PATH: reason`` when the tables or the report could not be written
        (the results themselves are kept).
    wall_seconds : float
        Wall time of the whole run, planning and report included.
    phases : dict of str to float
        Seconds spent activating the renderers, planning, in the render loop
        (writing the results included) and writing the report.
    """

    outcomes: list[Outcome] = field(default_factory=list)
    interrupted: bool = False
    report_error: str = ""
    wall_seconds: float = 0.0
    out: Path = DEFAULT_OUT
    phases: dict[str, float] = field(default_factory=dict)

    def of(self, status: Status) -> list[Outcome]:
        return [o for o in self.outcomes if o.status == status]

    @property
    def rendered(self) -> int:
        return len(self.of(Status.RENDERED))

    @property
    def cached(self) -> int:
        return len(self.of(Status.CACHED))

    @property
    def kept(self) -> int:
        return len(self.of(Status.KEPT))

    @property
    def failed(self) -> int:
        return len(self.of(Status.FAILED))

    @property
    def render_seconds(self) -> float:
        return sum(o.seconds for o in self.of(Status.RENDERED))

    @property
    def ok(self) -> bool:
        return not self.interrupted and self.failed == 0 and not self.report_error


class _Worker:
    """Renders entries in this process (one per batch, or one per pool process)."""

    def __init__(self, backend_spec: str | None, options: RenderOptions, out: Path):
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
            scene = point_scene(entry.source, entry.assignments, entry.label) if entry.assignments else _load_base(entry.source)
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
        except Exception as e:  # noqa: BLE001 - one failing scene must not stop the others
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

    def __init__(self, total: int, stream: TextIO | None, enabled: bool | None):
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
            log.info("[%d/%d] %s: %s (ETA %s)", self.done, self.total, entry.stem, what, _duration(eta))

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "?"
    seconds = int(round(seconds))
    return f"{seconds // 60} min {seconds % 60:02d} s" if seconds >= 60 else f"{seconds} s"


def _os_reason(e: OSError) -> str:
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
        raise OutputError(f"{e.filename or out}: {_os_reason(e)}") from None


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


def _clean_temporaries(out: Path, names: Sequence[str]) -> list[Path]:
    """Remove the temporaries of lightgap's own files that an interrupted run left in its own folders."""
    return remove_stale_temporaries(_own_folders(out, names), targets=OUTPUT_SUFFIXES)


@contextlib.contextmanager
def _locked(out: Path):
    try:
        lock = open(out / LOCK, "w")  # noqa: SIM115 - held for the whole run
    except OSError as e:
        raise OutputError(f"{out / LOCK}: {_os_reason(e)}") from None
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise BatchError(f"{out} is being written by another lightgap run") from None
        yield
    finally:
        lock.close()


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """SIGTERM raises KeyboardInterrupt (like Ctrl-C) while a batch runs in the main thread."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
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
        stale = _clean_temporaries(out, earlier_names)
        if stale:
            log.info("removed %d temporary file(s) left by an interrupted run", len(stale))
        t = time.perf_counter()
        parent = _Worker(backend, options, out)  # the variant and versions that the cache keys name
        versions = parent.activate()
        summary.phases["activate"] = time.perf_counter() - t
        from .metrics._parallel import thread_count

        pool = WorkerPool(jobs, _worker_init, (backend, options, str(out), max(1, thread_count() // jobs)),
                          _worker_render)
        try:
            pool.start(1)  # its set-up (imports, the Mitsuba variant) overlaps the planning
            t = time.perf_counter()
            entries = plan(files, options, sweeps=sweeps, variant=versions.get("variant", options.variant),
                           backend=parent.backend.name)
            summary.phases["plan"] = time.perf_counter() - t
            _warn_replaced(entries, manifest)
            todo, outcomes = _triage(out, entries, files)
            kept = kept_entries(out, entries, manifest)
            if kept:
                log.info("%d scene point(s) of earlier runs kept (their scenes are not in this run)", len(kept))
            entries = entries + kept
            outcomes.update({e.id: Outcome(e, Status.KEPT) for e in kept})
            t_loop = time.perf_counter()

            def checkpoint() -> None:  # batch.json after every point: a killed run's log shows how far it got
                try:
                    _write_manifest(out, entries, outcomes, summary, t0, partial=True)
                except OSError as e:
                    log.warning("batch.json could not be updated: %s: %s", e.filename or out, _os_reason(e))

            _render_all(pool, todo, outcomes, stream, progress, checkpoint, summary)
            summary.phases["render"] = time.perf_counter() - t_loop
        finally:
            pool.close(now=summary.interrupted)
        summary.outcomes = [outcomes[e.id] for e in entries if e.id in outcomes]
        # the report and the tables of what is finished: quick, and written atomically
        t = time.perf_counter()
        try:
            write_tables(out, entries, outcomes, options)
            if report:
                from . import report as _report

                _report.write_report(out, entries, outcomes, options=options, read=read_result)
        except KeyboardInterrupt:
            summary.interrupted = True
        except OSError as e:  # a full or read-only disk: the finished results stay as they are
            summary.report_error = f"{e.filename or out}: {_os_reason(e)}"
            log.error("the report could not be written: %s", summary.report_error)
        summary.phases["report"] = time.perf_counter() - t
        summary.wall_seconds = time.perf_counter() - t0
        try:
            _write_manifest(out, entries, outcomes, summary, t0, partial=False)
        except OSError as e:
            summary.report_error = summary.report_error or f"{e.filename or out}: {_os_reason(e)}"
            log.error("the manifest could not be written: %s", summary.report_error)
        _clean_temporaries(out, [e.name for e in entries] + earlier_names)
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


def _render_all(pool: WorkerPool, todo: Sequence[Entry], outcomes: dict, stream, progress,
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
    records = manifest.get("entries") if isinstance(manifest.get("entries"), dict) else {}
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


def _warn_replaced(entries: Sequence[Entry], manifest: Mapping[str, Any]) -> None:
    """Say so when a scene replaces the results of another file's scene of the same name in this folder."""
    records = manifest.get("entries") if isinstance(manifest.get("entries"), dict) else {}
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


def _write_manifest(out: Path, entries, outcomes: Mapping[str, Outcome], summary: BatchSummary, t0: float,
                    *, partial: bool) -> None:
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
        "entry_seconds": {o.entry.id: {"render": o.seconds, "wall": o.wall} for o in outcomes.values()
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
        "entries": {e.id: {"source": e.source, "label": e.label, "stem": e.stem, "key": e.key,
                           "assignments": [list(a) for a in e.assignments], "description": e.description,
                           "status": outcomes[e.id].status if e.id in outcomes else "pending"} for e in entries},
        "render_counts": counts,
        "runs": (runs + [run])[-50:],
    }
    write_text_atomic(path, json.dumps(to_json(doc), indent=1, sort_keys=True) + "\n")


# --------------------------------------------------------------------------- tables


def _rows(out: Path, entries: Sequence[Entry], outcomes: Mapping[str, Outcome]) -> list[dict]:
    rows = []
    for e in entries:
        o = outcomes.get(e.id)
        row: dict[str, Any] = {"scene": e.name, "label": e.label, "stem": e.stem, "source": e.source,
                               "sweep": e.sweep, "description": e.description}
        if o is None:
            row["status"] = "pending"
        elif o.status == Status.FAILED:
            row["status"], row["reason"] = "failed", o.reason
        else:
            exr, js = entry_paths(out, e)
            try:
                summary = json.loads(js.read_text(encoding="utf-8"))
            except (OSError, ValueError) as err:
                row["status"], row["reason"] = "failed", f"cannot read {js}: {err}"
                rows.append(row)
                continue
            row.update(status="ok", kept=o.status == Status.KEPT, exr=str(exr.relative_to(out)),
                       json=str(js.relative_to(out)),
                       page=f"{e.name}/index.html", metrics=summary.get("metrics", {}),
                       objects=summary.get("objects", []),
                       render_seconds=summary.get("metadata", {}).get("timings", {}).get("total"),
                       scene_hash=summary.get("metadata", {}).get("scene_hash"))
        rows.append(row)
    return rows


def _metric_columns(rows: Sequence[Mapping]) -> list[str]:
    names: list[str] = []
    for r in rows:
        for k in r.get("metrics", {}):
            if k not in names:
                names.append(k)
    first = [k for k in KEY_METRICS if k in names]
    return first + [k for k in names if k not in first]


def _flatten_metric(name: str, value: Any) -> dict[str, Any]:
    """One metric as CSV cells: ``name``, ``name.ci_low``, ``name.ci_high`` (lists: ``name[i]``)."""
    cells: dict[str, Any] = {}
    if isinstance(value, list):
        for i, v in enumerate(value, start=1):
            label = v.get("bounce", i) if isinstance(v, Mapping) else i
            cells.update(_flatten_metric(f"{name}[{label}]", v))
        return cells
    if isinstance(value, Mapping):
        if "value" in value:
            cells[name] = value["value"]
            for k in ("ci_low", "ci_high"):
                if k in value:
                    cells[f"{name}.{k}"] = value[k]
        return cells
    cells[name] = value
    return cells


def write_tables(out: Path, entries: Sequence[Entry], outcomes: Mapping[str, Outcome],
                 options: RenderOptions) -> list[dict]:
    """``DIR/metrics.json`` and ``DIR/metrics.csv`` for the finished and failed entries."""
    rows = _rows(out, entries, outcomes)
    done = [r for r in rows if r["status"] == "ok"]
    doc = {
        "lightgap": __version__,
        "settings": options.to_dict(),
        "scenes": [{k: v for k, v in r.items() if k != "objects"} | {"objects": r.get("objects", [])} for r in done],
        "failures": [{"scene": r["scene"], "label": r["label"], "source": r["source"], "reason": r["reason"]}
                     for r in rows if r["status"] == "failed"],
        "pending": [r["stem"] for r in rows if r["status"] == "pending"],
    }
    write_text_atomic(out / "metrics.json", json.dumps(to_json(doc), indent=1, sort_keys=True) + "\n")
    columns = _metric_columns(done)
    cells = []
    for r in rows:
        c: dict[str, Any] = {"scene": r["scene"], "label": r["label"],
                             "status": "kept" if r.get("kept") else r["status"],
                             "sweep_key": "", "sweep_value": "", "source": r["source"],
                             "render_seconds": r.get("render_seconds", ""), "reason": r.get("reason", "")}
        if r.get("sweep"):
            c["sweep_key"] = json.dumps(r["sweep"]["key"]) if not isinstance(r["sweep"]["key"], str) else r["sweep"]["key"]
            c["sweep_value"] = _value_text(r["sweep"]["value"])
        for name in columns:
            if name in r.get("metrics", {}):
                c.update(_flatten_metric(name, r["metrics"][name]))
        cells.append(c)
    header = ["scene", "label", "status", "sweep_key", "sweep_value", "source", "render_seconds"]
    for c in cells:
        for k in c:
            if k not in header and k != "reason":
                header.append(k)
    header.append("reason")
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n", restval="")
    w.writeheader()
    for c in cells:  # text from scene files (names, labels, reasons) must not run as a spreadsheet formula
        w.writerow({k: ("" if v is None else csv_safe(v)) for k, v in c.items()})
    with atomic_file(out / "metrics.csv", "w") as f:
        f.write(buf.getvalue())
    return rows


# --------------------------------------------------------------------------- command line


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``lightgap run`` to ``parser``."""
    parser.add_argument("files", nargs="*", metavar="FILE",
                        help=f"scene files or directories of them (default: every scene in {DEFAULT_SCENES}/)")
    parser.add_argument("--quality", choices=("preview", "final"), default="preview",
                        help="preview: at most 160 px on the long side, few samples (default); "
                             "final: the scenes' own [render] settings")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--spp", type=int, default=None, metavar="N",
                       help="reference samples per pixel per pass (overrides the preset and the scenes)")
    group.add_argument("--target-error", type=float, default=None, metavar="X",
                       help="render reference passes until their relative standard error is below X")
    parser.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2,...",
                        help="sweep a scene key path over TOML values, e.g. materials.white.exponent=1,4,16 "
                             "(repeat for a Cartesian product; replaces the scenes' own [sweep])")
    parser.add_argument("--out", default=str(DEFAULT_OUT), metavar="DIR",
                        help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="scenes rendered in parallel processes (default 1: each render uses every core)")
    parser.add_argument("--variant", default="auto", help="Mitsuba variant (default: auto)")
    parser.add_argument("--no-report", action="store_true", help="write the EXR and metrics files only")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    parser.add_argument("--backend", default=None, help=argparse.SUPPRESS)  # module:factory, for tests


class _TerminalFormatter(logging.Formatter):
    """Log lines with every control character of scene text (names, paths, reasons) made visible."""

    def format(self, record: logging.LogRecord) -> str:
        return terminal_safe(super().format(record))


def run_command(args: argparse.Namespace, *, stream: TextIO | None = None) -> int:
    """Run ``lightgap run`` with parsed ``args``; returns the exit code.

    0: every scene point rendered or cached; 1: some failed (each reported
    with its reason) or a file given does not exist; 2: bad arguments or no
    scene files at all; 130: interrupted (the finished points are kept).
    """
    stream = stream if stream is not None else sys.stderr
    handler = logging.StreamHandler(stream)
    handler.setFormatter(_TerminalFormatter("lightgap: %(message)s"))
    root = logging.getLogger("compare")
    old_level = root.level
    root.addHandler(handler)
    root.setLevel(logging.WARNING if getattr(args, "quiet", False) else logging.INFO)
    try:
        try:
            options = RenderOptions(quality=args.quality, spp=args.spp, target_error=args.target_error,
                                    variant=args.variant)
            sweeps = [parse_sweep(s) for s in args.sweep]
            check_sweep_product(sweeps)
        except ValueError as e:
            log.error("%s", e)
            return EXIT_USAGE
        files = list(args.files)
        found, issues = expand_files(files)
        if not found:  # nothing to render at all: a usage error, and no output folder is made
            for issue in issues:
                log.error("%s", issue)
            log.error("no scene files to render%s", "" if files else f" (looked in {DEFAULT_SCENES}/)")
            return EXIT_USAGE
        try:
            summary = run_batch(files, out=args.out,
                                options=options, sweeps=sweeps, jobs=args.jobs, backend=args.backend,
                                stream=stream, report=not args.no_report)
        except OutputError as e:
            log.error("%s", e)
            return EXIT_FAILED
        except BatchError as e:
            log.error("%s", e)
            return EXIT_USAGE
        if not summary.outcomes and not summary.interrupted:
            log.error("no scene files to render%s", "" if files else f" (looked in {DEFAULT_SCENES}/)")
            return EXIT_USAGE
        kept = f", {summary.kept} kept from earlier runs" if summary.kept else ""
        log.info("%d rendered, %d cached%s, %d failed in %s (render time %s); report: %s",
                 summary.rendered, summary.cached, kept, summary.failed, _duration(summary.wall_seconds),
                 _duration(summary.render_seconds), Path(args.out) / "index.html")
        if summary.interrupted:
            return EXIT_INTERRUPTED
        return EXIT_OK if summary.ok else EXIT_FAILED
    finally:
        root.removeHandler(handler)
        root.setLevel(old_level)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m compare.batch``: the same as ``lightgap run``."""
    parser = argparse.ArgumentParser(prog="lightgap run", description="render, compare and report a batch of scenes")
    add_arguments(parser)
    return run_command(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
