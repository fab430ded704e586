"""The rows of a batch (one per entry, read once) and the tables written from them: metrics.json, metrics.csv."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from .. import __version__
from ..atomic import atomic_file, write_text_atomic
from ..jsonable import plain
from ..metrics.components import key_names
from ..presets import RenderOptions
from ..rows import Row, Status
from ..scene import sweep_value_text
from ..text import csv_safe
from .outcomes import Outcome
from .planning import Entry
from .store import entry_paths


def build_rows(out: Path, entries: Sequence[Entry], outcomes: Mapping[str, Outcome]) -> list[Row]:
    """One :class:`Row` per entry, each finished entry's ``.json`` read once (unreadable: a failure)."""
    rows = []
    for e in entries:
        o = outcomes.get(e.id)
        if o is None or o.status == Status.FAILED:
            rows.append(Row(e, None if o is None else o.status, o.reason if o is not None else ""))
            continue
        js = entry_paths(out, e)[1]
        try:
            summary = json.loads(js.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            rows.append(Row(e, Status.FAILED, f"cannot read {js}: {err}"))
            continue
        rows.append(Row(e, o.status, "", summary))
    return rows


def _table_entry(out: Path, row: Row) -> dict[str, Any]:
    """A row as ``metrics.json`` lists it."""
    e = row.entry
    d: dict[str, Any] = {"scene": e.name, "label": e.label, "stem": e.stem, "source": e.source, "sweep": e.sweep,
                         "description": e.description, "status": row.state}
    if row.state == "failed":
        d["reason"] = row.reason
    elif row.finished:
        exr, js = entry_paths(out, e)
        d.update(kept=row.kept, exr=str(exr.relative_to(out)), json=str(js.relative_to(out)), page=row.page,
                 metrics=row.metrics, objects=row.objects, render_seconds=row.render_seconds,
                 scene_hash=row.metadata.get("scene_hash"))
    return d


def _metric_columns(rows: Sequence[Row]) -> list[str]:
    names: list[str] = []
    for r in rows:
        for k in r.metrics:
            if k not in names:
                names.append(k)
    first = [k for k in key_names() if k in names]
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


def write_tables(out: Path, rows: Sequence[Row], options: RenderOptions) -> None:
    """``DIR/metrics.json`` and ``DIR/metrics.csv``: every finished and failed entry of ``rows``."""
    done = [r for r in rows if r.finished]
    doc = {
        "lightgap": __version__,
        "settings": options.to_dict(),
        "scenes": [_table_entry(out, r) for r in done],
        "failures": [{"scene": r.entry.name, "label": r.entry.label, "source": r.entry.source, "reason": r.reason}
                     for r in rows if r.state == "failed"],
        "pending": [r.entry.stem for r in rows if r.state == "pending"],
    }
    write_text_atomic(out / "metrics.json", json.dumps(plain(doc, finite=True), indent=1, sort_keys=True) + "\n")
    columns = _metric_columns(done)
    cells = []
    for r in rows:
        e = r.entry
        c: dict[str, Any] = {"scene": e.name, "label": e.label, "status": "kept" if r.kept else r.state,
                             "sweep_key": "", "sweep_value": "", "source": e.source,
                             "render_seconds": r.render_seconds if r.finished else "", "reason": r.reason}
        if e.sweep:
            c["sweep_key"] = json.dumps(e.sweep["key"]) if not isinstance(e.sweep["key"], str) else e.sweep["key"]
            c["sweep_value"] = sweep_value_text(e.sweep["value"])
        for name in columns:
            if name in r.metrics:
                c.update(_flatten_metric(name, r.metrics[name]))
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
