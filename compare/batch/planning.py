"""Planning a batch: every entry (scene × sweep point), its output stem and its cache key."""

from __future__ import annotations

import contextlib
import functools
import hashlib
import itertools
import json
import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import SceneError, SceneIssue
from ..presets import RenderOptions
from ..scene import Scene, sweep_value_text
from ..scene.gltf import GltfOptions, is_gltf
from .sweeps import SweepSpec

log = logging.getLogger("compare.batch")

#: Bumped whenever the stored results change meaning; part of every cache key.
CACHE_FORMAT = 2
DEFAULT_SCENES = Path("scenes")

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
    alt_keys : tuple of str
        The keys of the same point under the other variants this run renders
        with (a Dask cluster's workers may differ): a result on disk under any
        of them is current.
    gltf : GltfOptions or None
        How the glTF file ``source`` becomes a scene (``--camera``,
        ``--light-scale``, ...; None for a TOML scene): the workers read the
        file with them. Their effect is in the scene, so ``key`` covers them.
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
    alt_keys: tuple[str, ...] = ()
    gltf: GltfOptions | None = None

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


def load_base(source: str, gltf: GltfOptions | None = None) -> Scene:
    """The scene of a file without its own sweep applied (and that sweep); a glTF file read with ``gltf``."""
    from ..scene import load_scene

    return load_scene(source, gltf=gltf)


def point_scene(source: str, assignments: Sequence[tuple[str, Any]], label: str = "", *,
                base: Scene | None = None, gltf: GltfOptions | None = None) -> Scene:
    """The scene of ``source`` (or the already loaded ``base``; a glTF file read with ``gltf``) at a sweep point.

    Raises
    ------
    SceneError
        The file is invalid, or the point makes it invalid; the issues name the point.
    """
    from ..scene import with_value

    scene = base if base is not None else load_base(source, gltf)
    for key, value in assignments:
        try:
            scene = with_value(scene, key, value)
        except SceneError as e:
            where = f"{source} [sweep point {label or f'{key}={sweep_value_text(value)}'}]"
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

    package = Path(__file__).resolve().parents[1]
    skip = {package / "cli.py", package / "__main__.py", package / "rows.py", package / "text.py"}
    movers = (package / "batch", package / "report")  # they move results around, never make them
    h = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        if path in skip or any(m in path.parents for m in movers):
            continue
        h.update(str(path.relative_to(package)).encode())
        h.update(path.read_bytes())
    for dist in ("mitsuba", "drjit"):
        with contextlib.suppress(metadata.PackageNotFoundError):
            h.update(f"{dist}={metadata.version(dist)}".encode())
    return h.hexdigest()


def cache_key(scene: Scene, options: RenderOptions, label: str, variant: str, backend: str) -> str:
    """Hash of everything a result depends on (see the module notes)."""
    payload = {"format": CACHE_FORMAT, "lightgap": __version__, "code": code_fingerprint(), "scene": scene.digest,
               "options": options.to_dict(), "label": label, "variant": variant, "backend": backend}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest()


def expand_files(files: Sequence[str | Path]) -> tuple[list[Path], list[SceneIssue]]:
    """Scene files from the arguments (directories give their ``*.toml``; default ``scenes/``), and the
    arguments that are none (missing, unreadable, not a regular file: see
    :func:`compare.scene.expand_scene_paths`); a file given twice is listed once."""
    from ..scene import expand_scene_paths

    return expand_scene_paths(list(files) if files else [DEFAULT_SCENES])


def plan(files: Sequence[str | Path], options: RenderOptions, *, sweeps: Sequence[SweepSpec] = (),
         variant: str = "", backend: str = "mitsuba", variants: Sequence[str] = (),
         gltf: GltfOptions | None = None) -> list[Entry]:
    """Every entry (scene × sweep point) of a batch, with its cache key or its error.

    ``variant`` names the key; ``variants``, other variants this run renders
    with, its ``alt_keys``; ``gltf``, how its glTF files are read (its TOML
    files are not affected). Invalid files and invalid sweep points become
    entries with ``error`` set; they do not stop the others.
    """
    others = [v for v in dict.fromkeys(variants) if v != variant]
    entries: list[Entry] = []
    names: dict[str, str] = {}
    paths, issues = expand_files(files)
    for issue in issues:
        entries.append(Entry(name=Path(issue.file).stem or "?", source=issue.file, stem=Path(issue.file).stem,
                             error=str(issue)))
    for path in paths:
        source = str(path)
        read_with = (gltf or GltfOptions()) if is_gltf(path) else None
        try:
            base = load_base(source, read_with)
        except SceneError as e:
            entries.append(Entry(name=path.stem, source=source, stem=path.stem, error=str(e), gltf=read_with))
            continue
        if base.name in names and names[base.name] != source:
            entries.append(Entry(name=base.name, source=source, stem=base.name,
                                 error=f"{source}: name: scene name {base.name!r} is already used by "
                                       f"{names[base.name]}"))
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
            for combo in itertools.product(*[list(zip(s.labels, s.values, strict=True)) for s in specs]):
                label = ",".join(lab for lab, _ in combo)
                points.append((label, tuple((s.key, v) for s, (_, v) in zip(specs, combo, strict=True))))
        for label, assignments in points:
            stem = safe_stem(base.name, label)  # distinct labels give distinct stems
            try:
                scene = point_scene(source, assignments, label, base=base) if assignments else base
            except SceneError as e:
                entries.append(Entry(base.name, source, label, stem, assignments, error=str(e),
                                     description=base.description, gltf=read_with))
                continue
            # the quality preset is applied (and the result validated) when the point is rendered:
            # it is a function of the point's scene and the options, which the key covers
            entries.append(Entry(base.name, source, label, stem, assignments,
                                 key=cache_key(scene, options, label, variant, backend),
                                 description=base.description, digest=scene.digest,
                                 alt_keys=tuple(cache_key(scene, options, label, v, backend) for v in others),
                                 gltf=read_with))
    return entries
