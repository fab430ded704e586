"""What a scene page shows of each sweep point: its headline, metrics table, charts and the viewer's description.

:func:`point_context` turns one :class:`~compare.comparison.result.SceneResult`
into what ``templates/scene.html.j2`` prints and what the viewer reads (its
part of the page's JSON); :func:`sweep_plots` draws each metric against the
swept value.  Every label and explanation comes from :mod:`.labels` (the
registries), every number from its formatting rules.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from ..comparison.layers import layer_order
from ..comparison.result import SceneResult
from .charts import convergence_plot, gap_chart, line_plot
from .headline import PART, headline, sentence
from .labels import (
    PARTS,
    grouped_layers,
    is_fraction,
    layer_group_of,
    layer_label,
    metric_label,
    metric_value_text,
    undefined_reason,
)
from .payload import layer_entries
from .pictures import display_ranges

#: Layers the 2×2 view shows, in its order: local, global, the total gap, where it is significant.
GRID = ("local", "global", "gap_total", "significance_gap_total")


def _ordered_metrics(metrics: Mapping[str, Any]) -> list[str]:
    from ..metrics.components import key_names

    first = [k for k in key_names() if k in metrics]
    gaps = [k for k in metrics if k.startswith(("gap.", "ambient_fit")) and k not in first]
    return first + gaps + sorted(k for k in metrics if k not in first and k not in gaps)


def metric_rows(metrics: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Every metric of a point as a table row: title, explanation, value, interval, note, parameters."""
    from ..metrics.components import COMPONENTS

    rows = []
    for key in _ordered_metrics(metrics):
        entry = metrics[key]
        if isinstance(entry, Mapping):
            rows.append(_row(key, key, entry))
        elif isinstance(entry, list):
            spec = next((s for s in COMPONENTS.values() if s.list_name == key), None)
            for i, item in enumerate(entry, start=1):
                if isinstance(item, Mapping):
                    k = item.get("bounce", i)
                    row = _row(f"{key}[{k}]", key, item)
                    if spec is not None:
                        row["title"] = f"{spec.title} {k} ({spec.formula.replace('k', str(k))})"
                    rows.append(row)
    return rows


def _row(label_key: str, key: str, entry: Mapping[str, Any]) -> dict[str, Any]:
    title, help_text = metric_label(key)
    value, interval, note = metric_value_text(key, entry)
    share = entry.get("relmse_share")
    return {"key": label_key, "title": title, "help": help_text, "value": value, "interval": interval, "note": note,
            "undefined": undefined_reason(entry), "parameters": entry.get("parameters"),
            "share": metric_value_text("gap.x", {"value": share, "ci_low": entry.get("relmse_share_ci_low"),
                                                 "ci_high": entry.get("relmse_share_ci_high")})[:2]
            if isinstance(share, (int, float)) else None}


def viewer_point(stem: str, label: str, result: SceneResult) -> tuple[dict[str, Any], dict[str, bytes]]:
    """One point's part of the viewer's JSON (size, display settings, every layer's form and words), its data files."""
    entries, files = layer_entries(stem, result.layers)
    for e in entries:
        e["title"], e["help"] = layer_label(e["name"])
        e["group"] = layer_group_of(e["name"])
    names = [e["name"] for e in entries if e["form"] != "alias"]
    first = next(iter(result.layers.values()))
    keys = [n for n in ("local", "global", "gap_total") if n in names]
    keys += [e["name"] for e in entries if e["kind"] == "signed" and e["name"] not in keys]
    keys += [n for n in ("direct", "local_shadowed", "significance_gap_total") if n in names and n not in keys]
    return {"stem": stem, "label": label, "width": int(first.shape[1]), "height": int(first.shape[0]),
            "display": display_ranges(result.layers), "layers": entries,
            "groups": [[g, [n for n in ns if n in names]] for g, ns in grouped_layers(result.layers)],
            "keys": keys[:9], "grid": [n for n in GRID if n in result.layers],
            "exr": {"file": f"{stem}.exr", "scene": result.scene, "label": result.label}}, files


def point_context(entry: Any, result: SceneResult, viewer: Mapping[str, Any], index: int = 0) -> dict[str, Any]:
    """What the template prints of one point (``viewer``: its part of the viewer's JSON; ``index``: its position)."""
    from ..metrics.components import COMPONENTS, TOTAL

    metrics = result.metrics
    h = headline(metrics)
    part = metrics.get(f"{TOTAL}[{PART}]")
    extra = [(PARTS[PART][0], {k[: -len(f"[{PART}]")]: v for k, v in metrics.items() if k.endswith(f"[{PART}]")})] \
        if isinstance(part, Mapping) and not part.get("undefined") else []
    confidence = ((metrics.get(TOTAL) or {}).get("confidence")
                  or ((metrics.get("gap.relmse") or {}).get("parameters") or {}).get("confidence", 0.95))
    components = [(n, s) for n, s in COMPONENTS.items() if s.list_name is None and n in metrics]
    return {
        "stem": entry.stem, "label": entry.label, "sweep": entry.sweep, "metrics": metrics, "objects": result.objects,
        "headline": h, "sentence": sentence(h), "metric_rows": metric_rows(metrics),
        "components": [{"name": n, "title": s.title, "formula": s.formula, "help": s.help, "colour": s.colour}
                       for n, s in components],
        "layers": layer_order(result.layers), "display": viewer["display"], "metadata": result.metadata,
        "convergence_svg": convergence_plot(result.convergence),
        "gap_svg": gap_chart(metrics, result.objects, extra, chart_id=f"gap-{index}"),
        "width": viewer["width"], "height": viewer["height"], "confidence": confidence,
    }


def _scalar_metrics(points: Sequence[Mapping[str, Any]]) -> list[str]:
    names: list[str] = []
    for p in points:
        for k, v in p["metrics"].items():
            if isinstance(v, Mapping) and isinstance(v.get("value"), (int, float)) and k not in names:
                names.append(k)
    return _ordered_metrics({k: None for k in names})


def _identical(key: str) -> float | None:
    """The value of a metric for identical images (0 for gaps and errors, 1 for ratios), or None."""
    from ..metrics.registry import METRICS

    base = key.partition("[")[0]
    spec = METRICS.get(base)
    if spec is not None:
        v = spec.identical_value
        return v if math.isfinite(v) else None
    return 0.0 if is_fraction(key) or base.startswith(("gap.", "ambient_fit")) else None


def sweep_plots(points: Sequence[Mapping[str, Any]]) -> list[str]:
    """One SVG per metric: its value and interval band at each sweep point, on an axis that does not exaggerate."""
    if len(points) < 2:
        return []
    sweeps = [p.get("sweep") or {} for p in points]
    xs = [s.get("value") for s in sweeps]
    key = sweeps[0].get("key", "")
    xlabel = key if isinstance(key, str) else ", ".join(map(str, key))
    labels = [p["label"] for p in points]
    plots = []
    for name in _scalar_metrics(points):
        ys, lo, hi = [], [], []
        for p in points:
            e = p["metrics"].get(name) or {}
            ys.append(e.get("value"))
            lo.append(e.get("ci_low"))
            hi.append(e.get("ci_high"))
        plots.append(line_plot(metric_label(name)[0], xs, labels, ys, lo, hi, xlabel=xlabel,
                               fraction=is_fraction(name, points[0]["metrics"].get(name)), reference=_identical(name)))
    return plots
