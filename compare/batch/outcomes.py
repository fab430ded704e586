"""What happened to each entry of a run, and the run's summary; the errors that stop a batch."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ..rows import Status

if TYPE_CHECKING:
    from .planning import Entry


class BatchError(RuntimeError):
    """The batch cannot run at all (bad arguments, output folder locked by another run or not lightgap's)."""


class OutputError(BatchError):
    """The output folder cannot be written: a file of that name, no permission, read-only, full.

    The message is ``PATH: reason``.
    """


class ClusterError(BatchError):
    """The Dask cluster cannot be used: the scheduler unreachable, no worker, every worker refused.

    The message names the scheduler's address and says why.
    """


@dataclass(frozen=True)
class Done:
    """How one entry's render ended, as a worker (a pool process or a Dask worker) reports it.

    ``key`` is the cache key of what was written (the planned one unless the
    scene file changed since planning, or a Dask worker rendered it with
    another variant); ``detail`` what the distributed path measured (bytes,
    seconds of each step), kept in ``batch.json``.
    """

    status: Status
    seconds: float = 0.0
    reason: str = ""
    key: str = ""
    detail: dict = field(default_factory=dict)


@dataclass
class Outcome:
    """What happened to one entry in this run."""

    entry: Entry
    status: Status
    seconds: float = 0.0           # render (+ measure) time, as the pipeline reports it
    wall: float = 0.0              # wall time of the whole entry, writing included
    reason: str = ""
    detail: dict = field(default_factory=dict)  # the distributed path's measurements (see Done)


@dataclass
class BatchSummary:
    """The outcome of :func:`run_batch`.

    Attributes
    ----------
    out : Path
        The output folder.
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

    out: Path
    outcomes: list[Outcome] = field(default_factory=list)
    interrupted: bool = False
    report_error: str = ""
    wall_seconds: float = 0.0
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
