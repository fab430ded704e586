"""The HTML report of a batch: an index of scenes × metrics and one interactive page per scene.

Everything is self-contained and works from ``file://`` without a network:
the pages inline their CSS and JavaScript (``static/``), charts are inline
SVG (:mod:`.charts`), thumbnails are sibling PNG files (:mod:`.pictures`), and the float data of the
viewer is a sibling ``.js`` file per sweep point (loaded by a ``<script>``
tag: ``fetch()`` of local files fails under ``file://``) holding every layer
as base64 little-endian Float32 (radiance, depth), Float16 (standard errors,
normals) or Uint32 (object ids).

Every text that comes from a scene file (description, names, sweep labels)
is HTML-escaped (Jinja2 autoescape, :func:`html.escape` in the SVG); JSON
inside ``<script>`` is escaped with :func:`script_json` so that no
``</script>`` can end it.

Display model (stated on every page, the same in Python and in the viewer):
radiance × 2^exposure → tone mapper (clip, Reinhard x/(1+x), or ACES:
Narkowicz's fit on 0.6·x, as :class:`compare.metrics.DisplayModel`) → sRGB
transfer function (IEC 61966-2-1) → 8 bits. Thumbnails use ACES and an
automatic exposure that maps the 99th percentile of the global image's
luminance to 1. Signed layers (gaps) show the Rec. 709 luminance through a
blue–white–red map symmetric about 0; standard errors and depth through
magma (:mod:`compare.metrics.colourmaps`).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from ..atomic import write_bytes_atomic, write_text_atomic
from ..comparison.layers import layer_order
from ..comparison.result import SceneResult
from ..rows import Row, Status
from ..text import page_safe
from .charts import convergence_plot, fmt, gap_chart, line_plot, pct
from .pictures import (
    PALETTE,
    TONE_MAPPERS,
    colour_tables,
    data_script,
    display_ranges,
    encode_png,
    layer_picture,
    script_json,
    viewer_data,
)

log = logging.getLogger("compare.report")

__all__ = ["write_report", "write_scene_page", "write_index", "report_source_digest", "script_json", "encode_png",
           "gap_chart", "line_plot", "convergence_plot", "layer_picture", "viewer_data", "display_ranges"]

def _vocabulary() -> dict[str, Any]:
    """What the pages say of metrics and components, read from the registries when a report is written."""
    from ..metrics import COMPONENTS, help_texts, key_names, map_ranges, titles

    return {"metric_titles": titles(), "metric_help": help_texts(), "key_metrics": list(key_names()),
            "gap_components": ["gap.total"] + [n for n, s in COMPONENTS.items() if s.additive],
            "metric_map_ranges": map_ranges()}


# --------------------------------------------------------------------------- pages


@functools.lru_cache(maxsize=1)
def _templates():
    """The Jinja2 environment (autoescape on), compiled once per process (a memo, never mutated after)."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("compare.report", "templates"),
                             autoescape=True, trim_blocks=True, lstrip_blocks=True,
                             undefined=jinja2.StrictUndefined)
    # every value a template prints: bidi and control characters of scene text made visible (then autoescaped)
    # (Markup — the inlined CSS and JavaScript, the SVG charts — is ours, or made safe where it was built)
    env.finalize = lambda value: page_safe(value) if isinstance(value, str) and not hasattr(value, "__html__") \
        else value
    env.filters["fmt"] = fmt
    env.filters["pct"] = pct
    env.filters["script_json"] = lambda v: __import__("markupsafe").Markup(script_json(v))
    env.globals["undefined"] = undefined_reason
    env.globals["undefined_metrics"] = undefined_metrics
    return env


def _static(name: str) -> str:
    return resources.files("compare.report").joinpath("static", name).read_text(encoding="utf-8")


def _inline_static(name: str):
    from markupsafe import Markup

    text = _static(name)
    # inline code must not contain an end tag of its element
    if "</script" in text.lower() or "</style" in text.lower():
        raise ValueError(f"static/{name} contains an end tag and cannot be inlined")
    return Markup(text)


def report_source_digest() -> str:
    """Hash of the templates and static files (a changed report regenerates every page)."""
    h = hashlib.sha256()
    for module in sorted(Path(__file__).parent.glob("*.py")):
        h.update(module.read_bytes())
    base = resources.files("compare.report")
    for folder in ("templates", "static"):
        for item in sorted(base.joinpath(folder).iterdir(), key=lambda p: p.name):
            if item.is_file():
                h.update(item.name.encode())
                h.update(item.read_bytes())
    return h.hexdigest()


def undefined_reason(entry: Any) -> str | None:
    """Why a metric's value is undefined (``undefined``, or ``parameters.undefined``), or None."""
    if not isinstance(entry, Mapping):
        return None
    why = entry.get("undefined")
    if why is None and isinstance(entry.get("parameters"), Mapping):
        why = entry["parameters"].get("undefined")
    return str(why) if why else None


def undefined_metrics(metrics: Mapping[str, Any]) -> dict[str, list[str]]:
    """Reason → the metrics it leaves undefined (the scene page states each once)."""
    out: dict[str, list[str]] = {}
    for name, entry in metrics.items():
        why = undefined_reason(entry)
        if why is not None:
            out.setdefault(why, []).append(name)
    return out


def _metric_value(m: Mapping[str, Any], name: str) -> Any:
    e = m.get(name)
    return e.get("value") if isinstance(e, Mapping) else (e if isinstance(e, (int, float)) else None)


def _ordered_metrics(metrics: Mapping[str, Any]) -> list[str]:
    first = [k for k in _vocabulary()["key_metrics"] if k in metrics]
    gaps = [k for k in metrics if k.startswith(("gap.", "ambient_fit")) and k not in first]
    return first + gaps + sorted(k for k in metrics if k not in first and k not in gaps)


def _scalar_metrics(points: Sequence[Mapping[str, Any]]) -> list[str]:
    names: list[str] = []
    for p in points:
        for k, v in p["metrics"].items():
            if isinstance(v, Mapping) and isinstance(v.get("value"), (int, float)) and k not in names:
                names.append(k)
    return [k for k in _ordered_metrics({k: None for k in names})]


def sweep_plots(points: Sequence[Mapping[str, Any]]) -> list[str]:
    """One SVG per metric: its value (and CI) at each sweep point."""
    if len(points) < 2:
        return []
    sweeps = [p.get("sweep") or {} for p in points]
    xs = [s.get("value") for s in sweeps]
    key = sweeps[0].get("key", "")
    xlabel = key if isinstance(key, str) else ", ".join(map(str, key))
    labels = [p["label"] for p in points]
    titles = _vocabulary()["metric_titles"]
    plots = []
    for name in _scalar_metrics(points):
        ys, lo, hi = [], [], []
        for p in points:
            e = p["metrics"].get(name) or {}
            ys.append(e.get("value"))
            lo.append(e.get("ci_low"))
            hi.append(e.get("ci_high"))
        plots.append(line_plot(titles.get(name, name), xs, labels, ys, lo, hi, xlabel=xlabel))
    return plots


def _thumbs(folder: Path, stem: str, result: SceneResult, display: Mapping[str, Any]) -> dict[str, str]:
    out = {}
    for name in layer_order(result.layers):
        rel = f"thumbs/{stem}/{name}.png"
        write_bytes_atomic(folder / rel, encode_png(layer_picture(name, result.layers[name], display)), durable=False)
        out[name] = rel
    return out


def write_scene_page(out: Path, name: str, items: Sequence[tuple[Any, SceneResult]], *,
                     failures: Sequence[Any] = (), settings: Mapping[str, Any] | None = None) -> Path:
    """Write ``out/NAME/index.html``, its thumbnails and the viewer's data files.

    Parameters
    ----------
    out : Path
        The batch's output folder.
    name : str
        Scene name (the folder).
    items : sequence of (entry, SceneResult)
        The finished sweep points, in order (an entry has ``stem``, ``label``,
        ``source``, ``description``, ``sweep``).
    failures : sequence of entries with ``reason``
        Sweep points that failed.
    """
    folder = out / name
    points = []
    for entry, result in items:
        display = display_ranges(result.layers)
        thumbs = _thumbs(folder, entry.stem, result, display)
        data = viewer_data(result, display)
        data_rel = f"data/{entry.stem}.js"
        write_text_atomic(folder / data_rel, data_script(entry.stem, data), durable=False)
        points.append({
            "stem": entry.stem, "label": entry.label, "sweep": entry.sweep, "data": data_rel,
            "metrics": result.metrics, "objects": result.objects, "thumbs": thumbs,
            "metric_names": _ordered_metrics(result.metrics),
            "layers": layer_order(result.layers), "display": display,
            "metadata": result.metadata, "convergence_svg": convergence_plot(result.convergence),
            "gap_svg": gap_chart(result.metrics, result.objects),
            "width": data["width"], "height": data["height"],
        })
    first = items[0][0] if items else None
    meta = {
        "scene": name,
        "points": [{"stem": p["stem"], "label": p["label"], "data": p["data"], "layers": p["layers"],
                    "display": p["display"], "width": p["width"], "height": p["height"]} for p in points],
        "colourmaps": dict(colour_tables()),
        "palette": PALETTE.tolist(),
        "tone_mappers": list(TONE_MAPPERS),
    }
    from markupsafe import Markup

    page = _templates().get_template("scene.html.j2").render(
        name=name, description=getattr(first, "description", "") if first else "",
        source=getattr(first, "source", "") if first else "", points=points,
        plots=[Markup(s) for s in sweep_plots(points)], failures=list(failures), meta=meta,
        settings=settings or {}, markup=Markup, css=_inline_static("report.css"), js=_inline_static("viewer.js"),
        **_vocabulary(),
    )
    path = folder / "index.html"
    write_text_atomic(path, page)
    return path


def write_index(out: Path, rows: Sequence[Mapping[str, Any]], *, settings: Mapping[str, Any] | None = None) -> Path:
    """Write ``out/index.html``: the sortable table of every scene point (failures with their reason)."""
    page = _templates().get_template("index.html.j2").render(
        rows=list(rows), settings=settings or {}, value=_metric_value, **_vocabulary(),
        css=_inline_static("report.css"), js=_inline_static("table.js"))
    path = out / "index.html"
    write_text_atomic(path, page)
    return path


def write_report(out: Path, rows: Sequence[Row], *, settings: Mapping[str, Any],
                 read: Callable[[Path, Any], SceneResult]) -> Path:
    """Write every scene page whose inputs changed, and the index.

    Parameters
    ----------
    out : Path
        The batch's output folder.
    rows : sequence of Row
        Every entry of the batch with what happened to it and its summary
        (:func:`compare.batch.build_rows`).
    settings : mapping
        The batch's render options (``RenderOptions.to_dict()``), stated on the pages.
    read : callable
        ``read(out, entry)`` → the entry's :class:`SceneResult` (its layers, from its files).
    """
    out = Path(out)
    source_digest = report_source_digest()
    by_scene: dict[str, list[Row]] = {}
    for r in rows:
        by_scene.setdefault(r.entry.name, []).append(r)
    shown: list[Row] = []
    for name, group in by_scene.items():
        shown += _scene_page(out, name, group, settings, source_digest, read)
    return write_index(out, [_index_row(r) for r in shown], settings=settings)


def _scene_page(out: Path, name: str, group: Sequence[Row], settings: Mapping[str, Any], source_digest: str,
                read: Callable[[Path, Any], SceneResult]) -> list[Row]:
    """Write one scene's page unless it is current; the scene's rows (failed if its page cannot be built)."""
    done = [r for r in group if r.finished]
    failed = [r for r in group if r.state == "failed"]
    if not done:
        return list(group)
    page_key = hashlib.sha256(json.dumps({"src": source_digest, "done": [(r.entry.stem, r.entry.key) for r in done],
                                          "failed": [(r.entry.stem, r.reason) for r in failed],
                                          "settings": settings}, default=str).encode()).hexdigest()
    folder = out / name
    marker = folder / ".page.json"
    try:
        current = json.loads(marker.read_text(encoding="utf-8")).get("key")
    except (OSError, ValueError, AttributeError):
        current = None
    files = [folder / "index.html"] + [folder / "data" / f"{r.entry.stem}.js" for r in done] + \
        [folder / "thumbs" / r.entry.stem / "global.png" for r in done]
    if current == page_key and all(f.is_file() for f in files):
        return list(group)
    try:
        items = [(r.entry, read(out, r.entry)) for r in done]
        write_scene_page(out, name, items, failures=[_Failure(r.entry, r.reason) for r in failed], settings=settings)
        write_text_atomic(marker, json.dumps({"key": page_key}) + "\n")
    except OSError:
        raise  # the folder cannot be written: the caller says so
    except Exception as err:  # one scene's page must not take down the index
        log.error("the page of scene %s could not be written: %s: %s", name, type(err).__name__, err)
        broken = f"its page could not be written: {type(err).__name__}: {err}"
        return [dataclasses.replace(r, status=Status.FAILED, reason=broken) if r.finished else r for r in group]
    return list(group)


def _index_row(r: Row) -> dict[str, Any]:
    """A row as the index template reads it."""
    e = r.entry
    row: dict[str, Any] = {"scene": e.name, "label": e.label, "stem": e.stem, "source": e.source,
                           "description": e.description, "status": r.state}
    if r.state == "failed":
        row["reason"] = r.reason
    elif r.finished:
        row.update(metrics=r.metrics, page=f"{r.page}#{e.stem}", thumb_global=f"{e.name}/thumbs/{e.stem}/global.png",
                   thumb_local=f"{e.name}/thumbs/{e.stem}/local.png", render_seconds=r.render_seconds,
                   resolution=r.resolution, cached=r.cached, kept=r.kept)
    return row


class _Failure:
    def __init__(self, entry: Any, reason: str) -> None:
        self.stem, self.label, self.reason = entry.stem, entry.label, reason

