"""The HTML report of a batch: an index of scenes × metrics and one interactive page per scene.

Everything is self-contained and works from ``file://`` without a network:
the pages inline their CSS, the scene pages share one viewer script
(:data:`VIEWER_SCRIPT`, from ``static/``), charts are inline SVG
(:mod:`.charts`), the index's thumbnails are sibling PNG files
(:mod:`.pictures`), and the viewer's display copies of the layers (half
floats; :mod:`.payload`) are sibling script files, one per layer of each sweep
point, loaded by ``<script>`` tags when the viewer needs them (``fetch()`` of
local files fails under ``file://``).  The pixel inspector reads the exact
float32 values from the point's EXR file: fetched over http(s), opened by the
user from ``file://``.

Each scene page opens on what it found (:mod:`.headline`): the dominant gap
component with its interval and share of the relMSE, the total gap over the
whole image and without the emitters in view, and which components are
significant; then the viewer (wipe local | global by default), the
decomposition, the metrics, each with its label and explanation from the
registries (:mod:`.labels`).

Every text that comes from a scene file (description, names, sweep labels)
is HTML-escaped (Jinja2 autoescape, :func:`html.escape` in the SVG); JSON
inside ``<script>`` is escaped with :func:`script_json` so that no
``</script>`` can end it.

Display model (stated on every page, the same in Python and in the viewer):
radiance × 2^exposure → tone mapper (clip, Reinhard x/(1+x), or ACES:
Narkowicz's fit on 0.6·x, as :class:`compare.metrics.DisplayModel`) → sRGB
transfer function (IEC 61966-2-1) → 8 bits; exposure and tone mapping apply
to radiance only.  Signed layers (gaps, differences B − A) show the Rec. 709
luminance through a blue–white–red map symmetric about 0 on their own scale
(red: the reference is brighter, i.e. local too dark), standard errors, error
views and metric maps through magma on their own ranges, significance maps in
three classes (:mod:`compare.metrics.colourmaps`).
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
from ..comparison.result import SceneResult
from ..rows import Row, Status
from ..text import page_safe
from .charts import convergence_plot, gap_chart, line_plot, ns_pattern, stack_bar
from .headline import PART, index_summary
from .labels import fmt, metric_label, metric_value_text, number, pct, undefined_metrics, undefined_reason
from .pictures import (
    PALETTE,
    THUMBNAILS,
    TONE_MAPPERS,
    colour_tables,
    display_ranges,
    encode_png,
    layer_picture,
    script_json,
)
from .scene import point_context, sweep_plots, viewer_point

log = logging.getLogger("compare.report")

__all__ = ["write_report", "write_scene_page", "write_index", "report_source_digest", "script_json", "encode_png",
           "gap_chart", "line_plot", "convergence_plot", "layer_picture", "display_ranges", "stack_bar"]

#: The static files of the viewer, in this order: one script, written once beside the scene folders.
VIEWER_JS = ("viewer_data.js", "viewer_exr.js", "viewer_draw.js", "viewer.js")
#: That script's name in the output folder.
VIEWER_SCRIPT = "lightgap-viewer.js"


def _vocabulary() -> dict[str, Any]:
    """What the pages say of metrics and components, read from the registries when a report is written."""
    from ..metrics import COMPONENTS, help_texts, key_names, titles

    return {"metric_titles": titles(), "metric_help": help_texts(), "key_metrics": list(key_names()),
            "gap_components": ["gap.total"] + [n for n, s in COMPONENTS.items() if s.additive],
            "component_specs": COMPONENTS}


# --------------------------------------------------------------------------- templates and static files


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
    env.globals["metric_label"] = metric_label
    env.globals["metric_value"] = metric_value_text
    return env


def _static(name: str) -> str:
    return resources.files("compare.report").joinpath("static", name).read_text(encoding="utf-8")


def _inline_static(*names: str):
    from markupsafe import Markup

    text = "\n".join(_static(n) for n in names)
    # inline code must not contain an end tag of its element
    if "</script" in text.lower() or "</style" in text.lower():
        raise ValueError(f"static/{', '.join(names)} contains an end tag and cannot be inlined")
    return Markup(text)


def report_source_digest() -> str:
    """Hash of the report's code, templates and static files (a changed report regenerates every page)."""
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


# --------------------------------------------------------------------------- the scene page


def _thumbs(folder: Path, stem: str, result: SceneResult, display: Mapping[str, Any]) -> dict[str, str]:
    out = {}
    for name in THUMBNAILS:
        if name in result.layers:
            rel = f"thumbs/{stem}/{name}.png"
            write_bytes_atomic(folder / rel, encode_png(layer_picture(name, result.layers[name], display)),
                               durable=False)
            out[name] = rel
    return out


def _remove_stale(folder: Path, keep: set[str]) -> None:
    """Delete the report's own files (``data/*.js``, ``thumbs/*/*.png``) of this scene that this page no longer uses."""
    candidates = list((folder / "data").glob("*.js")) + list((folder / "thumbs").glob("*/*.png"))
    for path in candidates:
        rel = path.relative_to(folder).as_posix()
        if rel not in keep and path.is_file() and not path.is_symlink():
            try:
                path.unlink()
            except OSError as err:  # a file that cannot be removed is only unused
                log.warning("could not remove the stale report file %s: %s", path, err)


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
    from markupsafe import Markup

    folder = out / name
    points, viewers, written = [], [], set()
    for i, (entry, result) in enumerate(items):
        viewer, files = viewer_point(entry.stem, entry.label, result)
        for rel, data in files.items():
            write_bytes_atomic(folder / rel, data, durable=False)
            written.add(rel)
        written.update(_thumbs(folder, entry.stem, result, viewer["display"]).values())
        viewers.append(viewer)
        points.append(point_context(entry, result, viewer, i))
    _remove_stale(folder, written)
    first = items[0][0] if items else None
    meta = {"scene": name, "points": viewers, "words": _hoist_words(viewers), "tone_mappers": list(TONE_MAPPERS),
            "epsilon": _epsilon()}
    page = _templates().get_template("scene.html.j2").render(
        name=name, description=getattr(first, "description", "") if first else "",
        source=getattr(first, "source", "") if first else "", points=points,
        plots=[Markup(s) for s in sweep_plots(points)], failures=list(failures), meta=meta,
        settings=settings or {}, markup=Markup, css=_inline_static("report.css"), viewer_script=f"../{VIEWER_SCRIPT}",
        **_vocabulary(),
    )
    path = folder / "index.html"
    write_text_atomic(path, page)
    _write_viewer_script(out)
    return path


def _hoist_words(viewers: Sequence[dict[str, Any]]) -> dict[str, list[str]]:
    """Each layer's title, explanation and group, once a page (``words``), taken out of every point's entries."""
    words: dict[str, list[str]] = {}
    for viewer in viewers:
        for e in viewer["layers"]:
            words[e["name"]] = [e.pop("title"), e.pop("help"), e.pop("group")]
    return words


def _write_viewer_script(out: Path) -> None:
    """The viewer's code, one file beside the scene folders that every scene page loads (one copy, not one a page),
    after the colour tables it draws with (those of :mod:`compare.metrics.colourmaps`, as the thumbnails)."""
    tables = {"colourmaps": dict(colour_tables()), "palette": PALETTE.tolist()}
    text = "\n".join([f"window.LIGHTGAP_TABLES = {script_json(tables)};"] + [_static(n) for n in VIEWER_JS])
    path = out / VIEWER_SCRIPT
    try:
        if path.read_text(encoding="utf-8") == text:
            return
    except OSError:
        pass
    write_text_atomic(path, text)


def _epsilon() -> float:
    from ..metrics import DEFAULT_EPSILON

    return float(DEFAULT_EPSILON)


# --------------------------------------------------------------------------- the index


def _index_columns(keys: Sequence[str]) -> list[tuple[str, str, str]]:
    """The index's value columns: (key, title, help) of each key metric, the total without emitters after the total."""
    from ..metrics.components import TOTAL

    voc = _vocabulary()
    cols = [(k, voc["metric_titles"].get(k, k), voc["metric_help"].get(k, k)) for k in keys]
    part = (f"{TOTAL}[{PART}]", *metric_label(f"{TOTAL}[{PART}]"))
    at = next((i + 1 for i, c in enumerate(cols) if c[0] == TOTAL), len(cols))
    return cols[:at] + [part] + cols[at:]


def _index_cells(metrics: Mapping[str, Any], keys: Sequence[str], summary: Mapping[str, Any]) -> list[dict]:
    """The key metrics of one row: text, interval, sort key, whether significant and dominant."""
    cells = []
    for k in keys:
        e = metrics.get(k)
        if not isinstance(e, Mapping):
            cells.append({"key": k, "missing": True})
            continue
        value, ci, note = metric_value_text(k, e)
        cells.append({"key": k, "value": value, "interval": ci, "note": note, "sort": e.get("value"),
                      "undefined": undefined_reason(e), "dominant": k == summary.get("dominant"),
                      "not_significant": summary["significant"].get(k) is False})
    return cells


def write_index(out: Path, rows: Sequence[Mapping[str, Any]], *, settings: Mapping[str, Any] | None = None) -> Path:
    """Write ``out/index.html``: the sortable table of every scene point (failures with their reason)."""
    from markupsafe import Markup

    voc = _vocabulary()
    columns = _index_columns(voc["key_metrics"])
    keys = [c[0] for c in columns]
    table: list[dict[str, Any]] = [dict(r) for r in rows]
    done = [r for r in table if r.get("status") == "ok"]
    summaries = [index_summary(r.get("metrics") or {}) for r in done]
    totals = [abs((s["headline"]["total"] or {}).get("value") or 0.0) for s in summaries]
    limit = _stack_limit(done, max(totals + [0.0]))
    for r, s in zip(done, summaries, strict=True):
        r["summary"] = s
        r["cells"] = _index_cells(r.get("metrics") or {}, keys, s)
        r["bar"] = Markup(stack_bar(r.get("metrics") or {}, limit, s["dominant"]))
    page = _templates().get_template("index.html.j2").render(
        rows=table, settings=settings or {}, **voc, columns=columns,
        bar_limit=pct(limit, sign=False), ns_pattern=Markup(ns_pattern()),
        css=_inline_static("report.css"), js=_inline_static("table.js"))
    path = out / "index.html"
    write_text_atomic(path, page)
    return path


def _stack_limit(rows: Sequence[Mapping[str, Any]], floor: float) -> float:
    """The common scale of the index's bars: the largest stack (positive or negative) of any row."""
    from ..metrics.components import COMPONENTS

    lim = floor
    for r in rows:
        m = r.get("metrics") or {}
        vals = [v for v in (number((m.get(n) or {}).get("value")) for n, s in COMPONENTS.items() if s.additive)
                if v is not None]
        lim = max(lim, sum(v for v in vals if v > 0), -sum(v for v in vals if v < 0))
    return 1.05 * lim if lim > 0 else 0.01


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
    files = [folder / "index.html"] + [folder / "thumbs" / r.entry.stem / "global.png" for r in done]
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
