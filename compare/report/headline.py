"""The finding of a scene point at first sight: which gap component dominates, how large the gap is, what counts.

:func:`headline` reads a point's metrics (the registry's additive components
and the total, each an energy fraction with its interval and its share of the
relMSE) and says, in numbers the card and the index print as they are:

- the total gap over the whole image and over the pixels that see no emitter
  (``gap.total[no_emitters]``), side by side;
- the dominant component: the significant additive component with the largest
  share of the relMSE of local against global (the shares of the additive
  components sum to 1; without shares, the largest energy fraction in
  magnitude); none when no component's interval excludes 0;
- for every component whether its interval excludes 0 (significant) or not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from .labels import PARTS, number, pct, pct_interval, significant

#: The part of the image the second headline figure covers (a suffix of the pipeline's metrics).
PART = "no_emitters"


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _estimate(entry: Any) -> dict[str, Any] | None:
    """A component's figures as the card prints them, or None when the point has no such value."""
    if not isinstance(entry, Mapping) or not _finite(entry.get("value")):
        return None
    value, ci = pct_interval(entry)
    share = entry.get("relmse_share")
    share_ci = {"value": share, "ci_low": entry.get("relmse_share_ci_low"),
                "ci_high": entry.get("relmse_share_ci_high")}
    share_text, share_interval = pct_interval(share_ci) if _finite(share) else ("—", "")
    return {"value": number(entry["value"]), "text": value, "interval": ci, "significant": significant(entry),
            "share": number(share), "share_text": share_text.lstrip("+"),
            "share_interval": share_interval}


def headline(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """The headline of one point: ``total``, ``part`` (without emitters), ``components``, ``dominant``, ``undefined``.

    Each component: ``name``, ``title``, ``formula``, ``colour``, ``help`` and
    the figures of :func:`_estimate` (``text``, ``interval``, ``significant``,
    ``share_text``, …); ``dominant`` is one of them, or None.
    """
    from ..metrics.components import COMPONENTS, TOTAL

    total_entry = metrics.get(TOTAL) if isinstance(metrics.get(TOTAL), Mapping) else {}
    undefined = total_entry.get("undefined") if isinstance(total_entry, Mapping) else None
    components = []
    for name, spec in COMPONENTS.items():
        if not spec.additive:
            continue
        est = _estimate(metrics.get(name))
        if est is not None:
            components.append({"name": name, "title": spec.title, "formula": spec.formula, "colour": spec.colour,
                               "help": spec.help, "layer": spec.layer, **est})
    dominant = _dominant(components)
    for c in components:
        c["dominant"] = c is dominant
    part = _estimate(metrics.get(f"{TOTAL}[{PART}]"))
    part_entry = metrics.get(f"{TOTAL}[{PART}]")
    if part is not None and isinstance(part_entry, Mapping):
        part["pixels"] = (part_entry.get("parameters") or {}).get("pixels")
        part["title"], part["help"] = PARTS[PART]
        if part_entry.get("undefined"):
            part = None
    return {"total": _estimate(total_entry), "total_title": COMPONENTS[TOTAL].title,
            "total_formula": COMPONENTS[TOTAL].formula, "part": part, "components": components,
            "dominant": dominant, "undefined": str(undefined) if undefined else None}


def _dominant(components: Sequence[dict]) -> dict | None:
    """The significant component with the largest share of the relMSE (or energy fraction); None if none is."""
    candidates = [c for c in components if c["significant"] is not False]
    with_share = [c for c in candidates if c["share"] is not None]
    if with_share:
        return max(with_share, key=lambda c: c["share"])
    return max(candidates, key=lambda c: abs(c["value"]), default=None)


def sentence(h: Mapping[str, Any]) -> str:
    """The finding in one sentence (plain text; the card prints its parts with their intervals)."""
    total = h.get("total")
    if h.get("undefined") or total is None:
        return "No gap can be measured here: " + (h.get("undefined") or "the point has no total gap") + "."
    v = total["value"]
    how = "misses" if v > 0 else "adds"
    text = f"Local illumination {how} {pct(abs(v), sign=False)} of the reference's light"
    part = h.get("part")
    if part is not None:
        text += f" ({pct(abs(part['value']), sign=False)} {'missing' if part['value'] > 0 else 'too much'} " \
                f"{part['title']})"
    dom = h.get("dominant")
    if dom is not None:
        text += f"; most of the error is {dom['title']} ({dom['formula']})"
    elif h.get("components"):
        text += "; no component differs from 0 beyond the reference's noise"
    return text + "."


def index_summary(metrics: Mapping[str, Any]) -> dict[str, Any]:
    """What the index marks per point: the dominant component's name, and each component's significance."""
    h = headline(metrics)
    dom = h["dominant"]
    return {"dominant": dom["name"] if dom else None,
            "significant": {c["name"]: c["significant"] for c in h["components"]},
            "headline": h}
