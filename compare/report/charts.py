"""Inline SVG charts of the report: the gap decomposition, the index's small stacked bars, line plots, convergence.

Every chart scales to its container (a ``viewBox``, no fixed size).  Gap values
are energy fractions shown in %; a component whose interval includes 0 is drawn
hatched and marked "n.s." (not significant).  Line plots draw their intervals
as bands, and their value axis always includes the metric's value for
identical images (0 for errors and gaps, 1 for ratios) and spans at least a
minimum width, so that noise-sized changes do not fill the plot.

Every text that reaches the SVG goes through :func:`_text`: :func:`compare.text.page_safe`, then
:func:`html.escape`.
"""

from __future__ import annotations

import html
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..text import page_safe
from .labels import fmt, number, pct, pct_interval, significant

__all__ = ["convergence_plot", "fmt", "gap_chart", "line_plot", "nice_ticks", "ns_pattern", "pct", "stack_bar"]

#: The hatch pattern of a component whose interval includes 0 (defined once per SVG).
_HATCH = ('<defs><pattern id="{id}" width="5" height="5" patternUnits="userSpaceOnUse" '
          'patternTransform="rotate(45)"><rect width="5" height="5" fill="#fff"/>'
          '<line x1="0" y1="0" x2="0" y2="5" stroke="#888" stroke-width="2.5"/></pattern></defs>')


def _text(value: Any) -> str:
    """Text for the SVG: bidi and control characters made visible, then HTML-escaped."""
    return html.escape(page_safe(str(value)))


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _parts() -> dict[str, tuple[str, str]]:
    """The additive gap components: name → (title, colour), in the registry's (stacking) order."""
    from ..metrics.components import COMPONENTS

    return {name: (spec.title, spec.colour) for name, spec in COMPONENTS.items() if spec.additive}


def nice_ticks(lo: float, hi: float, n: int = 4) -> list[float]:
    """About ``n`` round values between ``lo`` and ``hi`` (steps of 1, 2 or 5 × 10^k)."""
    if not (hi > lo):
        return [lo]
    raw = (hi - lo) / max(n, 1)
    k = 10 ** math.floor(math.log10(raw))
    step = next(m * k for m in (1, 2, 5, 10) if m * k >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks, t = [], first
    while t <= hi + 1e-9 * step:
        ticks.append(0.0 if abs(t) < 1e-12 * step else round(t, 12))
        t += step
    return ticks


def _stack(m: Mapping[str, Any], names: Sequence[str]) -> list[tuple[str, float, float, bool]]:
    """(name, start, end, significant) of each component's segment: positive ones right of 0, negative ones left."""
    out, pos, neg = [], 0.0, 0.0
    for k in names:
        e = m.get(k) or {}
        v = number(e.get("value")) if isinstance(e, Mapping) else None
        if v is None or v == 0:
            continue
        sig = significant(e) is not False
        if v > 0:
            out.append((k, pos, pos + v, sig))
            pos += v
        else:
            out.append((k, neg + v, neg, sig))
            neg += v
    return out


def _limit(rows: Sequence[Mapping[str, Any]], names: Sequence[str], total: str) -> float:
    vals = [0.0]
    for m in rows:
        segs = _stack(m, names)
        vals += [abs(a) for _, a, b, _ in segs] + [abs(b) for _, a, b, _ in segs]
        t = m.get(total) or {}
        vals += [abs(t[f]) for f in ("value", "ci_low", "ci_high") if isinstance(t, Mapping) and _finite(t.get(f))]
    lim = max(vals)
    return lim if lim > 0 else 0.01


def gap_chart(metrics: Mapping[str, Any], objects: Sequence[Mapping[str, Any]],
              extra: Sequence[tuple[str, Mapping[str, Any]]] = (), *, chart_id: str = "gap") -> str:
    """Inline SVG: the gap of the image (and of ``extra`` parts of it) and of each object, its components stacked.

    Positive components stack to the right of 0, negative ones to the left; the
    black tick with whiskers is the total gap and its confidence interval.
    """
    from ..metrics.components import COMPONENTS, TOTAL

    parts = _parts()
    names = tuple(parts)
    rows = [("whole image", metrics), *extra] + [(str(o.get("name", "?")), o) for o in objects if o.get("pixels", 1)]
    lim = 1.1 * max(_limit([m for _, m in rows], names, TOTAL), 1e-6)
    left, width, bar, step = 130, 440, 16, 24
    legend_rows = math.ceil((len(parts) + 2) / 4)
    top = 8 + legend_rows * 16
    height = top + len(rows) * step + 26
    hatch = f"{chart_id}-ns"

    def x(v: float) -> float:
        return left + (v + lim) / (2 * lim) * width

    out = [f'<svg class="chart gap-chart" viewBox="0 0 {left + width + 16} {height}" role="img" '
           f'aria-label="gap decomposition">', _HATCH.format(id=hatch)]
    for t in nice_ticks(-lim, lim, 4):
        out.append(f'<line x1="{x(t):.1f}" y1="{top - 4}" x2="{x(t):.1f}" y2="{height - 22}" '
                   f'stroke="{"#888" if t == 0 else "#e4e4e4"}"/><text x="{x(t):.1f}" y="{height - 8}" '
                   f'text-anchor="middle" class="tick">{_text(pct(t, _tick_decimals(lim)))}</text>')
    for i, (name, m) in enumerate(rows):
        y = top + i * step
        out.append(f'<text x="{left - 6}" y="{y + bar * 0.75:.1f}" text-anchor="end" class="label">'
                   f'{_text(name[:22])}</text>')
        for k, a, b, sig in _stack(m, names):
            title, colour = parts[k]
            v, ci = pct_interval(m.get(k))
            tip = f"{name}: {title} {v} {ci}" + ("" if sig else " (not significant: the interval includes 0)")
            fill = colour if sig else f"url(#{hatch})"
            out.append(f'<rect x="{x(a):.1f}" y="{y}" width="{max(x(b) - x(a), 0.6):.1f}" height="{bar}" '
                       f'fill="{fill}" stroke="{colour}" stroke-width="{0 if sig else 1.2}">'
                       f'<title>{_text(tip)}</title></rect>')
        out.append(_total_tick(m.get(TOTAL), name, x, y, bar, COMPONENTS[TOTAL].colour))
    out.append(_legend(parts, hatch, COMPONENTS[TOTAL].title))
    out.append("</svg>")
    return "".join(out)


def _tick_decimals(lim: float) -> int:
    step = 100 * lim / 2
    return 0 if step >= 5 else (1 if step >= 0.5 else 2)


def _total_tick(t: Any, name: str, x: Callable[[float], float], y: float, bar: int, colour: str) -> str:
    if not isinstance(t, Mapping) or not _finite(t.get("value")):
        return ""
    v, ci = pct_interval(t)
    out = []
    lo, hi = number(t.get("ci_low")), number(t.get("ci_high"))
    if lo is not None and hi is not None:
        out.append(f'<line x1="{x(lo):.1f}" y1="{y + bar / 2}" x2="{x(hi):.1f}" y2="{y + bar / 2}" '
                   f'stroke="{colour}" stroke-width="1.5"/>')
    out.append(f'<rect x="{x(t["value"]) - 1.5:.1f}" y="{y - 3}" width="3" height="{bar + 6}" fill="{colour}">'
               f'<title>{_text(f"{name}: total gap {v} {ci}")}</title></rect>')
    return "".join(out)


def _legend(parts: Mapping[str, tuple[str, str]], hatch: str, total_title: str) -> str:
    items = [(title, colour, False) for title, colour in parts.values()]
    items += [(f"{total_title} (95 % CI)", "#000", False), ("n.s.: interval includes 0", f"url(#{hatch})", True)]
    out = []
    for i, (title, fill, outline) in enumerate(items):
        lx, ly = 8 + (i % 4) * 145, 4 + (i // 4) * 16
        stroke = ' stroke="#888"' if outline else ""
        out.append(f'<rect x="{lx}" y="{ly}" width="10" height="10" fill="{fill}"{stroke}/>'
                   f'<text x="{lx + 14}" y="{ly + 9}" class="tick">{_text(title)}</text>')
    return "".join(out)


#: The id of the index's hatch pattern (:func:`ns_pattern`).
NS_PATTERN = "lg-ns"


def ns_pattern() -> str:
    """A hidden SVG defining the hatch pattern the index's bars refer to (once per page)."""
    return ('<svg width="0" height="0" style="position:absolute" aria-hidden="true">'
            + _HATCH.format(id=NS_PATTERN) + "</svg>")


def stack_bar(metrics: Mapping[str, Any], limit: float, dominant: str | None = None) -> str:
    """The index's small stacked bar of a point's additive components on a common scale ±``limit``.

    The dominant component is outlined; components whose interval includes 0
    are hatched (the page defines the pattern once: :func:`ns_pattern`); the black tick is the total.
    """
    from ..metrics.components import TOTAL

    parts = _parts()
    w, h, pad = 120, 18, 2
    lim = limit if limit > 0 else 0.01

    def x(v: float) -> float:
        return pad + (v + lim) / (2 * lim) * (w - 2 * pad)

    out = [f'<svg class="stack-bar" viewBox="0 0 {w} {h}" role="img" aria-label="gap decomposition">',
           f'<line x1="{x(0):.1f}" y1="0" x2="{x(0):.1f}" y2="{h}" stroke="#999"/>']
    for k, a, b, sig in _stack(metrics, tuple(parts)):
        title, colour = parts[k]
        v, ci = pct_interval(metrics.get(k))
        tip = f"{title} {v} {ci}" + ("" if sig else " (not significant)") + (" — dominant" if k == dominant else "")
        stroke = ' stroke="#000" stroke-width="1.5"' if k == dominant else \
            (f' stroke="{colour}" stroke-width="1"' if not sig else "")
        out.append(f'<rect x="{x(a):.1f}" y="4" width="{max(x(b) - x(a), 0.8):.1f}" height="10" '
                   f'fill="{colour if sig else f"url(#{NS_PATTERN})"}"{stroke} data-component="{_text(k)}">'
                   f'<title>{_text(tip)}</title></rect>')
    t = metrics.get(TOTAL) or {}
    if isinstance(t, Mapping) and _finite(t.get("value")):
        out.append(f'<rect x="{x(t["value"]) - 1:.1f}" y="1" width="2" height="{h - 2}" fill="#000"/>')
    out.append("</svg>")
    return "".join(out)


def _numeric(values: Sequence[Any]) -> bool:
    return all(_finite(v) for v in values)


def _value_range(yvals: Sequence[float], reference: float | None, min_span: float) -> tuple[float, float]:
    """The value axis: the data, the identical-images value, and at least ``min_span`` wide, centred on the data."""
    lo, hi = min(yvals), max(yvals)
    if reference is not None and math.isfinite(reference):
        lo, hi = min(lo, reference), max(hi, reference)
    if hi - lo < min_span:
        mid = (hi + lo) / 2
        lo, hi = mid - min_span / 2, mid + min_span / 2
        if reference is not None and math.isfinite(reference) and not (lo <= reference <= hi):
            lo, hi = (reference, reference + min_span) if reference < lo else (reference - min_span, reference)
    return lo, hi


def line_plot(title: str, xs: Sequence[Any], labels: Sequence[str], ys: Sequence[Any],
              lows: Sequence[Any] | None = None, highs: Sequence[Any] | None = None, *,
              log_x: bool | None = None, log_y: bool = False, xlabel: str = "", guide: Callable | None = None,
              fraction: bool = False, reference: float | None = None, min_span: float | None = None,
              width: int = 300, height: int = 190) -> str:
    """Inline SVG line plot with its interval as a band; categorical x when ``xs`` are not all numbers.

    ``fraction``: values are fractions, written in %.  ``reference``: the
    value for identical images, always on the axis.  ``min_span``: the
    narrowest value axis (default: 1 percentage point for fractions, 10 % of
    the largest magnitude otherwise).
    """
    numeric = bool(xs) and _numeric(xs)
    if numeric:
        xv = [float(v) for v in xs]
        if log_x is None:
            log_x = min(xv) > 0 and max(xv) / min(xv) > 20
        log_x = bool(log_x) and min(xv) > 0
        xt = [math.log10(v) for v in xv] if log_x else xv
    else:
        xt, log_x = list(range(len(xs))), False
    lows = list(lows) if lows is not None else [None] * len(ys)
    highs = list(highs) if highs is not None else [None] * len(ys)
    pts = [(a, b, lo, hi) for a, b, lo, hi in zip(xt, ys, lows, highs, strict=True)
           if _finite(b) and (b > 0 or not log_y)]
    left, r, t, b = 54, 10, 22, 38
    out = [f'<svg class="chart line-plot" viewBox="0 0 {width} {height}" role="img">'
           f'<text x="{width / 2}" y="14" text-anchor="middle" class="title">{_text(title)}</text>']
    if not pts:
        out.append(f'<text x="{width / 2}" y="{height / 2}" text-anchor="middle" class="tick">no data</text></svg>')
        return "".join(out)
    ty = math.log10 if log_y else (lambda v: v)
    band = [(a, lo, hi) for a, _, lo, hi in pts if _finite(lo) and _finite(hi) and (not log_y or (lo > 0 and hi > 0))]
    yvals = [ty(p[1]) for p in pts] + [ty(v) for _, lo, hi in band for v in (lo, hi)]
    if log_y:
        y0, y1 = min(yvals), max(yvals)
        y0, y1 = (y0 - 0.5, y1 + 0.5) if y1 - y0 < 1e-9 else (y0 - 0.05 * (y1 - y0), y1 + 0.05 * (y1 - y0))
    else:
        span = min_span if min_span is not None else (0.01 if fraction else 0.1 * max(abs(v) for v in yvals) or 1e-9)
        y0, y1 = _value_range(yvals, reference, span)
        pad = 0.06 * (y1 - y0)
        y0, y1 = y0 - pad, y1 + pad
    x0, x1 = min(xt), max(xt)
    if x1 - x0 < 1e-12:
        x0, x1 = x0 - 1, x1 + 1

    def px(v: float) -> float:
        return left + (v - x0) / (x1 - x0) * (width - left - r)

    def py(v: float) -> float:
        return height - b - (ty(v) - y0) / (y1 - y0) * (height - t - b)

    def ylabel(v: float) -> str:
        return pct(v, sign=False) if fraction else fmt(v)

    out.append(f'<rect x="{left}" y="{t}" width="{width - left - r}" height="{height - t - b}" fill="none" '
               'stroke="#ccc"/>')
    yticks = [10 ** k for k in range(math.ceil(y0), math.floor(y1) + 1)] if log_y else nice_ticks(y0, y1, 4)
    for v in yticks:
        out.append(f'<line x1="{left}" y1="{py(v):.1f}" x2="{width - r}" y2="{py(v):.1f}" stroke="#eee"/>'
                   f'<text x="{left - 4}" y="{py(v) + 4:.1f}" text-anchor="end" class="tick">{_text(ylabel(v))}</text>')
    if reference is not None and not log_y and y0 <= reference <= y1:
        out.append(f'<line x1="{left}" y1="{py(reference):.1f}" x2="{width - r}" y2="{py(reference):.1f}" '
                   'stroke="#999" stroke-dasharray="3 3"/>')
    out.append(_x_ticks(xt, labels, numeric, log_x, px, height - b + 14))
    if xlabel:
        out.append(f'<text x="{(left + width - r) / 2}" y="{height - 6}" text-anchor="middle" class="tick">'
                   f'{_text(xlabel)}{" (log)" if log_x else ""}</text>')
    if guide is not None:
        out.append(_guide(guide, x0, x1, log_x, log_y, y0, y1, px, py, ty))
    if len(band) > 1:
        poly = [f"{px(a):.1f},{py(hi):.1f}" for a, _, hi in band]
        poly += [f"{px(a):.1f},{py(lo):.1f}" for a, lo, _ in band[::-1]]
        out.append(f'<polygon class="band" points="{" ".join(poly)}" fill="#1f5fa8" fill-opacity="0.18"/>')
    elif band:
        a, lo, hi = band[0]
        out.append(f'<line x1="{px(a):.1f}" y1="{py(lo):.1f}" x2="{px(a):.1f}" y2="{py(hi):.1f}" stroke="#1f5fa8"/>')
    out.append('<polyline fill="none" stroke="#1f5fa8" stroke-width="1.5" points="'
               + " ".join(f"{px(a):.1f},{py(v):.1f}" for a, v, _, _ in pts) + '"/>')
    for a, v, lo, hi in pts:
        label = fmt(10 ** a if log_x else a) if numeric else ""
        ci = f" [{ylabel(lo)}, {ylabel(hi)}]" if _finite(lo) and _finite(hi) else ""
        out.append(f'<circle cx="{px(a):.1f}" cy="{py(v):.1f}" r="2.5" fill="#1f5fa8">'
                   f'<title>{_text(f"{label} {ylabel(v)}{ci}".strip())}</title></circle>')
    out.append("</svg>")
    return "".join(out)


def _x_ticks(xt: Sequence[float], labels: Sequence[str], numeric: bool, log_x: bool,
             px: Callable[[float], float], y: float) -> str:
    out = []
    if numeric:
        ticks = sorted(set(xt))
        if len(ticks) > 6:
            ticks = [ticks[round(i * (len(ticks) - 1) / 5)] for i in range(6)]
        for v in ticks:
            out.append(f'<text x="{px(v):.1f}" y="{y}" text-anchor="middle" class="tick">'
                       f'{_text(fmt(10 ** v if log_x else v))}</text>')
    else:
        for i, lab in enumerate(labels):
            out.append(f'<text x="{px(i):.1f}" y="{y}" text-anchor="middle" class="tick">{_text(str(lab)[:14])}</text>')
    return "".join(out)


def _guide(guide: Callable, x0: float, x1: float, log_x: bool, log_y: bool, y0: float, y1: float,
           px: Callable, py: Callable, ty: Callable) -> str:
    g = [(a, guide(10 ** a if log_x else a)) for a in np.linspace(x0, x1, 32)]
    g = [(a, v) for a, v in g if _finite(v) and (v > 0 or not log_y) and y0 <= ty(v) <= y1]
    if len(g) < 2:
        return ""
    return ('<polyline fill="none" stroke="#aaa" stroke-dasharray="4 3" points="'
            + " ".join(f"{px(a):.1f},{py(v):.1f}" for a, v in g) + '"/>')


def convergence_plot(history: Sequence[Mapping[str, Any]]) -> str:
    """Inline SVG: the reference's error measure against its samples per pixel, log–log, with a 1/√spp guide."""
    pts = [(h["spp"], h["error"]) for h in history
           if _finite(h.get("spp")) and _finite(h.get("error")) and h["error"] > 0]
    measure = next((h.get("measure") for h in history if h.get("measure")), "error")
    if not pts:
        return line_plot(f"convergence ({measure})", [], [], [])
    s0, e0 = pts[0]
    return line_plot(f"reference convergence: {measure}", [p[0] for p in pts], [str(p[0]) for p in pts],
                     [p[1] for p in pts], log_x=True, log_y=True, xlabel="samples per pixel",
                     guide=lambda s: float(e0 * math.sqrt(s0 / s)), width=380, height=220)
