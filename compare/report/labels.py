"""What the report calls things and how it writes numbers: labels and one-line explanations, read from the registries.

Every layer and every metric a page shows gets a human title and a one-line
explanation, read when a report is written from the vocabularies (never
copied): the layer catalogue (:data:`compare.comparison.layers.LAYERS`), the
gap components (:data:`compare.metrics.components.COMPONENTS`), the summaries
and the metric registry (:data:`compare.metrics.registry.METRICS`).  A metric
reported for another pair of images (``relmse[local_gouraud]``,
``mse[local_shadowed|direct]``) or over part of the image
(``gap.total[no_emitters]``) is named from its base entry and the suffix.

Numbers: gaps and shares in % everywhere, as many decimals as their interval
supports (at most three significant digits), other values to three significant
digits; never a signed zero; a noise-corrected error that came out below 0 is
shown as ≈ 0.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from ..comparison.layers import layer_group, layer_order, layer_spec

#: The report's layer groups, in order: catalogue group → shown group (a group the catalogue adds, such as the
#: ladder's other renderers, is shown under its own name after the reference, in catalogue order).
GROUPS = {"local": "local", "reference": "reference", "standard errors": "reference", "gaps": "gaps",
          "metric maps": "metric maps", "geometry": "AOVs"}
GROUP_ORDER = ("local", "reference", "gaps", "metric maps", "AOVs", "other")

#: The part of the image a ``[GROUP]`` suffix names (the pipeline's object groups).
PARTS = {"no_emitters": ("without emitters in view",
                         "over the pixels of the objects that emit no light (the background and every emitter in "
                         "view left out)")}

MINUS = "\u2212"


# --------------------------------------------------------------------------- numbers


def _unsigned_zero(text: str) -> str:
    """``text`` without its sign when every digit in it is 0 (no "−0.0")."""
    if text[:1] in ("-", "+", MINUS) and not any(c in "123456789" for c in text.split("e")[0]):
        return text[1:]
    return text


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def number(v: Any) -> float | None:
    """``v`` as a float when it is a finite number, else None."""
    return float(v) if _finite(v) else None


def fmt(v: Any, digits: int = 3) -> str:
    """A number to ``digits`` significant digits ("—" for none or a non-finite one; no signed zero)."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return str(v)
    if v == 0:
        return "0"
    a = abs(v)
    if 1e-3 <= a < 1e5:
        text = _unsigned_zero(f"{v:.{digits}g}" if a < 10 ** digits else f"{v:.0f}")
    else:
        mantissa, _, exponent = f"{v:.{digits - 1}e}".partition("e")
        if "." in mantissa:
            mantissa = mantissa.rstrip("0").rstrip(".")
        text = f"{mantissa}e{int(exponent)}"
    return MINUS + text[1:] if text.startswith("-") else text


def pct_decimals(value: float, low: Any = None, high: Any = None) -> int:
    """Decimals of a percentage: those its interval supports (one significant digit of the half-width),
    at most three significant digits of the value, at least one, at most four."""
    v = abs(100 * value)
    by_value = 1 if v == 0 else 2 - math.floor(math.log10(v))
    by_ci = by_value
    if _finite(low) and _finite(high) and high > low:
        half = 50 * (high - low)
        by_ci = -math.floor(math.log10(half))
    d = int(min(4, max(1, min(by_value, by_ci))))
    if round(v, d) == 0 and (not (_finite(low) and _finite(high)) or round(50 * (high - low), d) == 0):
        return 1  # zero to every digit shown, its interval too: "0.0 %", not "0.0000 %"
    return d


def pct(v: Any, decimals: int | None = None, *, sign: bool = True) -> str:
    """A fraction as a percentage, ``+19.7 %`` ("—" for none; no signed zero)."""
    if not _finite(v):
        return "—"
    d = pct_decimals(v) if decimals is None else decimals
    text = f"{100 * v:{'+' if sign else ''}.{d}f}"
    return _unsigned_zero(text).replace("-", MINUS) + " %"


def pct_interval(entry: Mapping[str, Any] | None) -> tuple[str, str]:
    """(value, "[low, high]") of an entry with ``value``, ``ci_low``, ``ci_high``, in % at the decimals its interval
    supports ("" for the interval when it has none)."""
    entry = entry or {}
    v, lo, hi = number(entry.get("value")), number(entry.get("ci_low")), number(entry.get("ci_high"))
    if v is None:
        return "—", ""
    d = pct_decimals(v, lo, hi)
    ci = f"[{pct(lo, d, sign=False)[:-2]}, {pct(hi, d, sign=False)[:-2]}]" if lo is not None and hi is not None else ""
    return pct(v, d), ci


def significant(entry: Mapping[str, Any] | None) -> bool | None:
    """Whether an estimate's interval excludes 0 (None when it has no interval)."""
    entry = entry or {}
    lo, hi = number(entry.get("ci_low")), number(entry.get("ci_high"))
    if lo is None or hi is None:
        return None
    return not (lo <= 0.0 <= hi)


# --------------------------------------------------------------------------- layers


def _component_of_layer(name: str) -> Any:
    from ..metrics.components import COMPONENTS

    return next((s for s in COMPONENTS.values() if s.layer == name), None)


def layer_label(name: str) -> tuple[str, str]:
    """(title, one-line explanation) of a layer: the component's, metric's or catalogue's words."""
    from ..metrics.registry import METRICS

    spec = _component_of_layer(name)
    if spec is not None:
        return f"{spec.title} ({spec.formula})", f"{spec.formula}: {spec.help}; per pixel, signed radiance " \
            "[W·m⁻²·sr⁻¹], red > 0 (local too dark), blue < 0"
    if name.startswith("significance_"):
        spec = _component_of_layer(name[len("significance_"):])
        if spec is not None:
            return (f"where {spec.formula} is significant",
                    f"red: {spec.formula} significantly > 0, blue: significantly < 0, white: within the noise "
                    "(Student's t per pixel and channel, Benjamini–Hochberg, false discovery rate 5 %)")
    if name.startswith("map_") and name[4:] in METRICS:
        m = METRICS[name[4:]]
        return f"{m.title} map", f"{m.title} per pixel, local against global: {m.help}"
    if name.startswith("stderr_"):
        base, _ = layer_label(name[len("stderr_"):])
        return f"± {base}", f"standard error of {base} per pixel (the spread of the passes' mean) [W·m⁻²·sr⁻¹]; " \
            "smaller is more certain"
    cat = layer_spec(name)
    if cat is None:
        return name, "a layer of the EXR file the layer catalogue does not describe"
    fields = cat.match(name) or {}
    return cat.title.format(**fields), cat.help.format(**fields)


def layer_group_of(name: str) -> str:
    """The report's group of a layer (:data:`GROUPS`; a group the catalogue adds keeps its name)."""
    group = layer_group(name)
    return GROUPS.get(group, group)


def grouped_layers(names: Iterable[str]) -> list[tuple[str, list[str]]]:
    """(group, layers) in the report's order of groups, each group's layers in catalogue order."""
    by: dict[str, list[str]] = {}
    for n in layer_order(names):
        by.setdefault(layer_group_of(n), []).append(n)
    added = [g for g in by if g not in GROUP_ORDER]  # in catalogue order (dicts keep insertion order)
    order = [*GROUP_ORDER[:2], *added, *GROUP_ORDER[2:]]
    return [(g, by[g]) for g in order if g in by]


# --------------------------------------------------------------------------- metrics


def _split(key: str) -> tuple[str, str]:
    """``"relmse[local_gouraud]"`` → ("relmse", "local_gouraud"); no suffix → (key, "")."""
    if key.endswith("]") and "[" in key:
        base, _, rest = key.partition("[")
        return base, rest[:-1]
    return key, ""


def _base_words(base: str) -> tuple[str, str]:
    from ..metrics.components import COMPONENTS, help_texts, titles

    t, h = titles(), help_texts()
    if base in t:
        return t[base], h.get(base, "")
    listed = next((s for s in COMPONENTS.values() if s.list_name == base), None)
    if listed is not None:
        return f"{listed.title} k", listed.help
    if base.startswith("significance."):
        spec = _component_of_layer(base[len("significance."):])
        what = f"{spec.title} ({spec.formula})" if spec is not None else base[len("significance."):]
        return (f"pixels where {what} is significant",
                f"share of the pixels where {what} differs from 0 beyond the noise (Benjamini–Hochberg, false "
                "discovery rate 5 %) [% of pixels]; 0 when the noise explains it everywhere")
    return base, ""


def metric_label(key: str) -> tuple[str, str]:
    """(title, one-line explanation) of a reported metric key, its suffix named."""
    base, suffix = _split(key)
    title, help_text = _base_words(base)
    if not help_text:
        help_text = "a value the pipeline reported; no registry entry describes it"
    if suffix in PARTS:
        short, long = PARTS[suffix]
        return f"{title}, {short}", f"{help_text} — {long}"
    if suffix:
        test, _, ref = suffix.partition("|")
        t_title = layer_label(test)[0]
        r_title = layer_label(ref or "global")[0]
        return f"{title}, {t_title} vs {r_title}", f"{help_text} — of {t_title} (test) against {r_title} (reference)"
    if _is_metric(base):
        return title, f"{help_text} — of local (Phong) against the reference (global)"
    return title, help_text


def _is_metric(base: str) -> bool:
    from ..metrics.registry import METRICS

    return base in METRICS


def is_fraction(key: str, entry: Any = None) -> bool:
    """Whether a metric is a fraction shown in % (gap components, shares, significant-pixel fractions)."""
    from ..metrics.components import COMPONENTS, ENERGY_FRACTION

    base, _ = _split(key)
    if base in COMPONENTS or base.startswith("significance.") or any(s.list_name == base for s in COMPONENTS.values()):
        return True
    return isinstance(entry, Mapping) and entry.get("unit") == ENERGY_FRACTION


def metric_value_text(key: str, entry: Mapping[str, Any]) -> tuple[str, str, str]:
    """(value, interval, note) of a metric entry as the tables show it.

    Fractions in %; others to 3 significant digits.  A noise-corrected error
    whose estimate fell below its floor (0 for an error that is 0 for identical
    images) reads ``≈ 0``, its interval clipped at 0, the raw estimate in the note.
    """
    if is_fraction(key, entry):
        value, ci = pct_interval(entry)
        return value, ci, ""
    v, lo, hi = number(entry.get("value")), number(entry.get("ci_low")), number(entry.get("ci_high"))
    ci = f"[{fmt(lo)}, {fmt(hi)}]" if lo is not None and hi is not None else ""
    if v is not None and v < 0 and _floor_zero(key):
        note = f"noise-corrected estimate {fmt(v, 4)}: below the reference's noise, indistinguishable from 0"
        return "≈ 0", (f"[0, {fmt(hi)}]" if hi is not None and hi > 0 else ""), note
    return fmt(entry.get("value")), ci, ""


def _floor_zero(key: str) -> bool:
    from ..metrics.registry import METRICS

    spec = METRICS.get(_split(key)[0])
    return spec is not None and spec.lower_is_better and spec.identical_value == 0.0


def undefined_reason(entry: Any) -> str | None:
    """Why a metric's value is undefined (``undefined``, or ``parameters.undefined``), or None."""
    if not isinstance(entry, Mapping):
        return None
    why = entry.get("undefined")
    if why is None and isinstance(entry.get("parameters"), Mapping):
        why = entry["parameters"].get("undefined")
    return str(why) if why else None


def undefined_metrics(metrics: Mapping[str, Any]) -> dict[str, list[str]]:
    """Reason → the titles of the metrics it leaves undefined (the scene page states each once)."""
    out: dict[str, list[str]] = {}
    for name, entry in metrics.items():
        why = undefined_reason(entry)
        if why is not None:
            out.setdefault(why, []).append(metric_label(name)[0])
    return out
