"""Inline SVG charts of the report: the stacked gap decomposition, line plots, convergence.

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


def _text(value: Any) -> str:
    """Text for the SVG: bidi and control characters made visible, then HTML-escaped."""
    return html.escape(page_safe(str(value)))

def fmt(v: Any, digits: int = 3) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, (int, float)):
        if v == 0:
            return "0"
        a = abs(v)
        if 1e-3 <= a < 1e5:
            return f"{v:.{digits}g}" if a < 1 else f"{v:.{max(digits, int(math.log10(a)) + 1)}g}"
        return f"{v:.{digits - 1}e}"
    return str(v)


def pct(v: Any) -> str:
    return "—" if not isinstance(v, (int, float)) or not math.isfinite(v) else f"{100 * v:+.1f} %"


def _parts() -> dict[str, str]:
    """The additive gap components and their colours (the component registry's), in stacking order."""
    from ..metrics.components import COMPONENTS

    return {name: spec.colour for name, spec in COMPONENTS.items() if spec.additive}


def gap_chart(metrics: Mapping[str, Any], objects: Sequence[Mapping[str, Any]]) -> str:
    """Inline SVG: the gap of the image and of each object, its components stacked (as % of energy).

    Positive components stack to the right of 0, negative ones to the left; the
    black tick with whiskers is the total gap and its confidence interval.
    """
    from ..metrics.components import COMPONENTS, TOTAL

    colours = _parts()
    parts_names = tuple(colours)
    rows = [("whole image", metrics)] + [(str(o.get("name", "?")), o) for o in objects if o.get("pixels", 1)]
    vals = []
    for _, m in rows:
        for k in parts_names + (TOTAL,):
            e = m.get(k) or {}
            for f in ("value", "ci_low", "ci_high"):
                if isinstance(e.get(f), (int, float)):
                    vals.append(e[f])
    pos = sum(max(0.0, (m.get(k) or {}).get("value") or 0.0) for _, m in rows[:1] for k in parts_names)
    lim = max([abs(v) for v in vals] + [pos, 1e-6])
    for _, m in rows:
        p = sum(max(0.0, (m.get(k) or {}).get("value") or 0.0) for k in parts_names)
        n = sum(min(0.0, (m.get(k) or {}).get("value") or 0.0) for k in parts_names)
        lim = max(lim, p, -n)
    lim *= 1.1
    left, width, bar, gap_y = 150, 420, 18, 10
    height = 40 + len(rows) * (bar + gap_y) + 30

    def x(v: float) -> float:
        return left + (v + lim) / (2 * lim) * width

    parts = [f'<svg class="chart gap-chart" viewBox="0 0 {left + width + 20} {height}" '
             f'width="{left + width + 20}" height="{height}" role="img" aria-label="gap decomposition">']
    parts.append(f'<line x1="{x(0):.1f}" y1="20" x2="{x(0):.1f}" y2="{height - 30}" stroke="#888"/>')
    for t in (-lim / 1.1, -lim / 2.2, lim / 2.2, lim / 1.1):
        parts.append(f'<line x1="{x(t):.1f}" y1="20" x2="{x(t):.1f}" y2="{height - 30}" stroke="#ddd"/>'
                     f'<text x="{x(t):.1f}" y="{height - 15}" text-anchor="middle" class="tick">{_text(pct(t))}</text>')
    for i, (name, m) in enumerate(rows):
        y = 30 + i * (bar + gap_y)
        parts.append(f'<text x="{left - 8}" y="{y + bar * 0.7:.1f}" text-anchor="end" class="label">'
                     f'{_text(name[:24])}</text>')
        pos_at, neg_at = 0.0, 0.0
        for k in parts_names:
            v = (m.get(k) or {}).get("value")
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v == 0:
                continue
            if v > 0:
                x0, x1 = x(pos_at), x(pos_at + v)
                pos_at += v
            else:
                x0, x1 = x(neg_at + v), x(neg_at)
                neg_at += v
            tip = f"{name}: {k} = {pct(v)}"
            parts.append(f'<rect x="{x0:.1f}" y="{y}" width="{max(x1 - x0, 0.5):.1f}" height="{bar}" '
                         f'fill="{colours[k]}"><title>{_text(tip)}</title></rect>')
        t = m.get(TOTAL) or {}
        if isinstance(t.get("value"), (int, float)):
            tx = x(t["value"])
            lo, hi = t.get("ci_low"), t.get("ci_high")
            if isinstance(lo, (int, float)) and isinstance(hi, (int, float)):
                parts.append(f'<line x1="{x(lo):.1f}" y1="{y + bar / 2}" x2="{x(hi):.1f}" y2="{y + bar / 2}" '
                             f'stroke="{COMPONENTS[TOTAL].colour}"/>')
            tip = f"{name}: total gap {pct(t['value'])} [{pct(lo)}, {pct(hi)}]"
            parts.append(f'<rect x="{tx - 1.5:.1f}" y="{y - 3}" width="3" height="{bar + 6}" '
                         f'fill="{COMPONENTS[TOTAL].colour}"><title>{_text(tip)}</title></rect>')
    lx = left
    for k, c in list(colours.items()) + [(f"{TOTAL} (CI)", COMPONENTS[TOTAL].colour)]:
        parts.append(f'<rect x="{lx}" y="4" width="10" height="10" fill="{c}"/><text x="{lx + 14}" y="13" class="tick">'
                     f'{_text(k)}</text>')
        lx += 120
    parts.append("</svg>")
    return "".join(parts)


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values)


def line_plot(title: str, xs: Sequence[Any], labels: Sequence[str], ys: Sequence[Any],
              lows: Sequence[Any] | None = None, highs: Sequence[Any] | None = None, *,
              log_x: bool | None = None, log_y: bool = False, xlabel: str = "", guide: Callable | None = None,
              width: int = 300, height: int = 190) -> str:
    """Inline SVG line plot with optional error bars; categorical x when ``xs`` are not all numbers."""
    numeric = bool(xs) and _numeric(xs)
    if numeric:
        xv = [float(v) for v in xs]
        if log_x is None:
            log_x = min(xv) > 0 and max(xv) / min(xv) > 20
        if log_x and min(xv) <= 0:
            log_x = False
        xt = [math.log10(v) for v in xv] if log_x else xv
    else:
        xt = list(range(len(xs)))
        log_x = False
    pts = [(a, b, (lows or [None] * len(ys))[i], (highs or [None] * len(ys))[i])
           for i, (a, b) in enumerate(zip(xt, ys, strict=True)) if isinstance(b, (int, float)) and math.isfinite(b)]
    yvals = [p[1] for p in pts] + [v for p in pts for v in p[2:] if isinstance(v, (int, float)) and math.isfinite(v)]
    if log_y:
        yvals = [v for v in yvals if v > 0]
    left, r, t, b = 52, 10, 22, 38
    parts = [f'<svg class="chart" viewBox="0 0 {width} {height}" width="{width}" '
             f'height="{height}" role="img"><text x="{width / 2}" y="14" text-anchor="middle" class="title">'
             f'{_text(title)}</text>']
    if not pts or not yvals:
        parts.append(f'<text x="{width / 2}" y="{height / 2}" text-anchor="middle" class="tick">no data</text></svg>')
        return "".join(parts)
    ty = (lambda v: math.log10(v)) if log_y else (lambda v: v)
    y0, y1 = min(ty(v) for v in yvals), max(ty(v) for v in yvals)
    if y1 - y0 < 1e-12:
        y0, y1 = y0 - (abs(y0) * 0.1 + 1e-9), y1 + (abs(y1) * 0.1 + 1e-9)
    pad = (y1 - y0) * 0.08
    y0, y1 = y0 - pad, y1 + pad
    x0, x1 = min(xt), max(xt)
    if x1 - x0 < 1e-12:
        x0, x1 = x0 - 1, x1 + 1

    def px(v: float) -> float:
        return left + (v - x0) / (x1 - x0) * (width - left - r)

    def py(v: float) -> float:
        return height - b - (ty(v) - y0) / (y1 - y0) * (height - t - b)

    parts.append(f'<rect x="{left}" y="{t}" width="{width - left - r}" height="{height - t - b}" '
                 f'fill="none" stroke="#ccc"/>')
    for frac in (0.0, 0.5, 1.0):
        v = y0 + frac * (y1 - y0)
        real = 10 ** v if log_y else v
        parts.append(f'<text x="{left - 4}" y="{py(real) + 4:.1f}" text-anchor="end" class="tick">'
                     f'{_text(fmt(real))}</text>')
    if numeric:
        ticks = sorted(set(xt))
        if len(ticks) > 6:
            ticks = [ticks[round(i * (len(ticks) - 1) / 5)] for i in range(6)]
        for v in ticks:
            real = 10 ** v if log_x else v
            parts.append(f'<text x="{px(v):.1f}" y="{height - b + 14}" text-anchor="middle" class="tick">'
                         f'{_text(fmt(real))}</text>')
    else:
        for i, lab in enumerate(labels):
            parts.append(f'<text x="{px(i):.1f}" y="{height - b + 14}" text-anchor="middle" class="tick">'
                         f'{_text(str(lab)[:14])}</text>')
    if xlabel:
        parts.append(f'<text x="{(left + width - r) / 2}" y="{height - 6}" text-anchor="middle" class="tick">'
                     f'{_text(xlabel)}{" (log)" if log_x else ""}</text>')
    if guide is not None:
        gx = np.linspace(x0, x1, 32)
        g = [(a, guide(10 ** a if log_x else a)) for a in gx]
        g = [(a, v) for a, v in g if isinstance(v, float) and math.isfinite(v) and (v > 0 or not log_y)
             and y0 <= ty(v) <= y1]
        if len(g) > 1:
            parts.append('<polyline fill="none" stroke="#aaa" stroke-dasharray="4 3" points="'
                         + " ".join(f"{px(a):.1f},{py(v):.1f}" for a, v in g) + '"/>')
    parts.append('<polyline fill="none" stroke="#1f5fa8" stroke-width="1.5" points="'
                 + " ".join(f"{px(a):.1f},{py(v):.1f}" for a, v, _, _ in pts) + '"/>')
    for a, v, lo, hi in pts:
        if isinstance(lo, (int, float)) and isinstance(hi, (int, float)) and math.isfinite(lo) and math.isfinite(hi) \
                and (not log_y or (lo > 0 and hi > 0)):
            parts.append(f'<line x1="{px(a):.1f}" y1="{py(lo):.1f}" x2="{px(a):.1f}" y2="{py(hi):.1f}" '
                         f'stroke="#1f5fa8"/>')
        tip = _text(f"{fmt(10 ** a if log_x else a) if numeric else ''} {fmt(v, 6)}")
        parts.append(f'<circle cx="{px(a):.1f}" cy="{py(v):.1f}" r="3" fill="#1f5fa8"><title>{tip}</title></circle>')
    parts.append("</svg>")
    return "".join(parts)


def convergence_plot(history: Sequence[Mapping[str, Any]]) -> str:
    """Inline SVG: the reference's error measure against its samples per pixel, log–log, with a 1/√spp guide."""
    pts = [(h["spp"], h["error"]) for h in history
           if isinstance(h.get("spp"), (int, float)) and isinstance(h.get("error"), (int, float))
           and h["error"] is not None and math.isfinite(h["error"]) and h["error"] > 0]
    measure = next((h.get("measure") for h in history if h.get("measure")), "error")
    if not pts:
        return line_plot(f"convergence ({measure})", [], [], [])
    s0, e0 = pts[0]
    return line_plot(f"reference convergence: {measure}", [p[0] for p in pts], [str(p[0]) for p in pts],
                     [p[1] for p in pts], log_x=True, log_y=True, xlabel="samples per pixel",
                     guide=lambda s: float(e0 * math.sqrt(s0 / s)), width=380, height=220)


