"""Pictures of layers: display settings, 8-bit pictures and PNG files (the index's thumbnails).

The display model is that of :class:`compare.metrics.DisplayModel` (exposure →
tone mapper → sRGB transfer function), the colour maps those of
:mod:`compare.metrics.colourmaps`; the viewer (``static/viewer.js``) repeats
the same formulas and receives the same colour tables.  Exposure and the tone
mapper apply to radiance only; signed layers (gaps, differences) have their own
symmetric scale, standard errors and metric maps their own ranges, each
chosen here from a robust percentile and stated where it is shown.
"""

from __future__ import annotations

import functools
import json
import math
import struct
import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..comparison.layers import layer_kind
from ..jsonable import plain
from ..metrics import display as _display
from ..metrics.display import luminance
from ..text import page_safe

#: The tone mappers of the viewer: :class:`compare.metrics.DisplayModel`'s, its default (ACES) first.
TONE_MAPPERS = ("aces",) + tuple(t for t in _display.TONE_MAPPERS if t != "aces")
#: Thumbnails are box-downsampled to at most this many pixels on their long side.
THUMB_LONG_SIDE = 128
#: The layers that get a thumbnail (the index shows them; the scene page draws every layer itself).
THUMBNAILS = ("global", "local")
#: A metric map whose registry range leaves more than this share of its pixels beyond its bright end is shown
#: over a robust range instead (its 99th percentile, rounded up to a round number), stated on its colour bar.
SATURATED = 0.02


def script_json(value: Any) -> str:
    """JSON safe to put inside ``<script>``: ``<``, ``>``, ``&``, U+2028/9 as ``\\u`` escapes."""
    # bidi and control characters of scene text shown visibly wherever the page puts the data
    text = page_safe(json.dumps(plain(value, finite=True), ensure_ascii=False, separators=(",", ":"), allow_nan=False))
    return (text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
            .replace("\u2028", "\\u2028").replace("\u2029", "\\u2029"))


def encode_png(image: np.ndarray) -> bytes:
    """An 8-bit RGB PNG of ``image`` (H, W, 3) uint8 (zlib only; no imaging library needed)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) uint8 image, got shape {img.shape}")
    h, w = img.shape[:2]
    raw = b"".join(b"\x00" + img[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 1)) + chunk(b"IEND", b""))


# --------------------------------------------------------------------------- display


def auto_exposure(image: np.ndarray | None) -> float:
    """Exposure (stops) that maps the 99th percentile of the luminance to 1, rounded to 1/10 stop."""
    if image is None:
        return 0.0
    y = luminance(image)
    y = y[np.isfinite(y) & (y > 0)]
    if not y.size:
        return 0.0
    p = float(np.percentile(y, 99))
    return 0.0 if p <= 0 else float(np.clip(round(-math.log2(p) * 10) / 10, -30, 30))


def _robust_abs_max(values: np.ndarray, q: float = 99.0) -> float:
    v = np.abs(values[np.isfinite(values)])
    v = v[v > 0]
    return float(np.percentile(v, q)) if v.size else 1.0


def round_up(x: float) -> float:
    """The smallest of 1, 2, 2.5, 5 × 10^k that is ≥ ``x`` (> 0)."""
    if not (x > 0 and math.isfinite(x)):
        return 1.0
    k = math.floor(math.log10(x))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10 ** k >= x * (1 - 1e-12):
            return float(m * 10 ** k)
    return float(10 ** (k + 1))  # pragma: no cover - 10 × 10^k ≥ x always


def map_range(name: str, values: np.ndarray | None) -> tuple[float, float, str]:
    """(value shown dark, value shown bright, why) of a ``map_<metric>`` layer: the registry's range, or a robust
    one when the registry's would saturate more than :data:`SATURATED` of the pixels."""
    lo, hi = metric_range(name)
    if values is None or not hi > lo:
        return lo, hi, "the metric's range"
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size and float(np.mean(v > hi)) > SATURATED:
        return lo, round_up(float(np.percentile(v, 99))), "99th percentile (the metric's range would saturate)"
    return lo, hi, "the metric's range"


def display_ranges(layers: Mapping[str, np.ndarray]) -> dict:
    """The automatic display settings of one result (shared by thumbnails and viewer)."""
    gap = layers.get("gap_total")
    err = layers.get("stderr_global")
    depth = layers.get("depth")
    d: dict[str, Any] = {
        "exposure": auto_exposure(layers.get("global", layers.get("local"))), "tone_mapper": "aces",
        "signed_limit": _robust_abs_max(luminance(gap)) if gap is not None else 1.0,
        "error_max": _robust_abs_max(luminance(err)) if err is not None else 1.0,
        "metric_ranges": {n: list(map_range(n, a)) for n, a in layers.items() if layer_kind(n) == "metric"}}
    if depth is not None:
        fg = depth[np.isfinite(depth) & (depth > 0)]
        d["depth_range"] = [float(fg.min()), float(fg.max())] if fg.size else [0.0, 1.0]
    return d


@functools.lru_cache(maxsize=1)
def colour_tables() -> dict[str, list[list[int]]]:
    from ..metrics.colourmaps import diverging, false_colour

    t = np.linspace(0.0, 1.0, 256)
    return {"magma": false_colour(t, vmin=0.0, vmax=1.0).image.tolist(),
            "rdbu": diverging(2.0 * t - 1.0, limit=1.0).image.tolist()}


PALETTE = np.array([[40, 40, 40], [230, 159, 0], [86, 180, 233], [0, 158, 115], [240, 228, 66], [0, 114, 178],
                     [213, 94, 0], [204, 121, 167], [153, 153, 153], [117, 112, 179], [102, 166, 30],
                     [231, 41, 138], [166, 118, 29]], dtype=np.uint8)


def _downsample(a: np.ndarray, nearest: bool = False) -> np.ndarray:
    h, w = a.shape[:2]
    f = max(1, math.ceil(max(h, w) / THUMB_LONG_SIDE))
    if f == 1:
        return a
    if nearest:
        return a[f // 2::f, f // 2::f]
    hh, ww = h // f * f, w // f * f
    b = a[:hh, :ww].astype(np.float64)
    return b.reshape(hh // f, f, ww // f, f, *a.shape[2:]).mean(axis=(1, 3))


def layer_picture(name: str, a: np.ndarray, display: Mapping[str, Any]) -> np.ndarray:
    """The 8-bit picture of a layer as the viewer shows it by default (thumbnail size)."""
    from ..metrics.colourmaps import diverging, false_colour
    from ..metrics.display import DisplayModel

    kind = layer_kind(name)
    if kind == "id":
        ids = _downsample(np.asarray(a), nearest=True).astype(np.int64)
        return PALETTE[np.where(ids == 0, 0, 1 + (ids - 1) % (len(PALETTE) - 1))]
    a = _downsample(np.asarray(a, dtype=np.float64))
    if kind == "radiance":
        model = DisplayModel(exposure=display["exposure"], tone_mapper=display.get("tone_mapper", "aces"))
        return np.rint(model.encode(np.maximum(np.nan_to_num(a), 0.0)) * 255).astype(np.uint8)
    if kind == "normal":
        return np.rint(np.clip(np.nan_to_num(a) * 0.5 + 0.5, 0, 1) * 255).astype(np.uint8)
    if kind == "depth":
        lo, hi = display.get("depth_range", [0.0, 1.0])
        img = false_colour(np.clip(np.nan_to_num(a), lo, hi), vmin=lo, vmax=hi if hi > lo else lo + 1).image.copy()
        img[~(a > 0)] = 0
        return img
    if kind == "metric":
        lo, hi, _ = display.get("metric_ranges", {}).get(name) or map_range(name, None)
        return false_colour(np.clip((np.nan_to_num(a) - lo) / (hi - lo), 0.0, 1.0), vmin=0.0, vmax=1.0).image
    if kind == "significance":
        return diverging(np.clip(np.nan_to_num(a), -1.0, 1.0), limit=1.0).image
    y = luminance(np.nan_to_num(a)) if a.ndim == 3 else np.nan_to_num(a)
    if kind == "signed":
        return diverging(np.clip(y, -display["signed_limit"], display["signed_limit"]),
                         limit=display["signed_limit"]).image
    return false_colour(np.clip(y, 0, display["error_max"]), vmin=0.0, vmax=display["error_max"]).image


def metric_range(name: str) -> tuple[float, float]:
    """(value shown dark, value shown bright) of a ``map_<metric>`` layer (its metric's ``map_range``)."""
    from ..metrics.registry import map_ranges

    return map_ranges().get(name[len("map_"):], (0.0, 1.0))
