"""A batch's results as the index, the scene pages and the tables read them: one typed row per scene point.

These are the only batch types the report imports: what happened to a point
(:class:`Status`) and its row (:class:`Row`), whose ``entry`` is anything with
the fields of :class:`Point` (the batch's ``Entry`` is one).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from types import MappingProxyType
from typing import Any, Protocol


class Status(StrEnum):
    """What happened to a scene point in a run (its ``status`` in ``batch.json``, the tables and the report)."""

    RENDERED = "rendered"  # rendered and measured in this run
    CACHED = "cached"      # its result on disk is current (same cache key, intact files): not rendered again
    KEPT = "kept"          # an earlier run's result of a scene this run was not given: kept, not checked again
    FAILED = "failed"      # invalid, or its render failed (the reason says which and why)


#: The statuses whose result files are on disk and shown.
FINISHED = (Status.RENDERED, Status.CACHED, Status.KEPT)


class Point(Protocol):
    """What a row says of its scene point (the fields of ``compare.batch.Entry`` the report reads)."""

    @property
    def name(self) -> str: ...
    @property
    def label(self) -> str: ...
    @property
    def stem(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def key(self) -> str: ...
    @property
    def sweep(self) -> dict | None: ...


@dataclass(frozen=True)
class Row:
    """One entry as the index, the scene pages and the tables show it: what happened, and its results.

    Built once per run by :func:`compare.batch.tables.build_rows`, which reads
    each finished entry's ``.json`` (its summary) once for every reader.

    Attributes
    ----------
    entry : Point
        The scene point (name, label, stem, source, description, sweep).
    status : Status or None
        What happened to it in this run; None when the run stopped before it.
    reason : str
        Why it failed (its error, or why its results cannot be read).
    summary : Mapping
        Its ``.json`` when finished: ``metrics``, ``objects``, ``metadata``.
    """

    entry: Point
    status: Status | None
    reason: str = ""
    summary: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def state(self) -> str:
        """``"ok"`` (its results are shown), ``"failed"`` or ``"pending"`` (not reached)."""
        if self.status is None:
            return "pending"
        return "failed" if self.status == Status.FAILED else "ok"

    @property
    def finished(self) -> bool:
        return self.state == "ok"

    @property
    def kept(self) -> bool:
        return self.status == Status.KEPT

    @property
    def cached(self) -> bool:
        return self.status == Status.CACHED

    @property
    def metrics(self) -> Mapping[str, Any]:
        return self.summary.get("metrics", {}) or {}

    @property
    def objects(self) -> list:
        return list(self.summary.get("objects", []) or [])

    @property
    def metadata(self) -> Mapping[str, Any]:
        return self.summary.get("metadata", {}) or {}

    @property
    def render_seconds(self) -> float | None:
        return (self.metadata.get("timings") or {}).get("total")

    @property
    def resolution(self) -> list | None:
        return (self.metadata.get("render") or {}).get("resolution")

    @property
    def page(self) -> str:
        """The scene's page, relative to the output folder."""
        return f"{self.entry.name}/index.html"
