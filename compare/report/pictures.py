"""Pictures of layers: display settings, 8-bit pictures, PNG files and the viewer's data.

The display model is that of :class:`compare.metrics.DisplayModel` (exposure →
tone mapper → sRGB transfer function), the colour maps those of
:mod:`compare.metrics.colourmaps`; the viewer (``static/viewer.js``) repeats
the same formulas and receives the same colour tables.
"""

from __future__ import annotations

import base64
import functools
import json
import math
import struct
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..comparison.layers import layer_kind, layer_order, stderr_layer_of
from ..comparison.result import SceneResult
from ..jsonable import plain
from ..metrics import display as _display
from ..metrics.display import luminance
from ..text import page_safe

#: The tone mappers of the viewer: :class:`compare.metrics.DisplayModel`'s, its default (ACES) first.
TONE_MAPPERS = ("aces",) + tuple(t for t in _display.TONE_MAPPERS if t != "aces")
#: Thumbnails are box-downsampled to at most this many pixels on their long side.
THUMB_LONG_SIDE = 256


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


#: How the viewer's layer payloads are packed: little-endian values, their bytes regrouped by position
#: within a value (all first bytes, then all second bytes …: the sign/exponent bytes of neighbouring pixels
#: are alike and compress well), zlib (RFC 1950, which the browser's DecompressionStream("deflate")
#: reads), base64.  About a third of the raw size on rendered scenes.
CODEC = "shuffle+deflate"


def pack_layer(a: np.ndarray) -> str:
    """A layer's values as the viewer receives them (see :data:`CODEC`)."""
    le = np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<"), copy=False)
    planes = le.view(np.uint8).reshape(-1, le.dtype.itemsize).T
    return base64.b64encode(zlib.compress(np.ascontiguousarray(planes).tobytes(), 6)).decode("ascii")


def unpack_layer(text: str, dtype: str, shape: Sequence[int]) -> np.ndarray:
    """Inverse of :func:`pack_layer` (``dtype`` "f32", "f16" or "u32"), as the viewer decodes it."""
    kind = {"f32": "<f4", "f16": "<f2", "u32": "<u4"}[dtype]
    size = np.dtype(kind).itemsize
    planes = np.frombuffer(zlib.decompress(base64.b64decode(text)), np.uint8).reshape(size, -1)
    return np.ascontiguousarray(planes.T).view(kind).reshape(shape)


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


def display_ranges(layers: Mapping[str, np.ndarray]) -> dict:
    """The automatic display settings of one result (shared by thumbnails and viewer)."""
    gap = layers.get("gap_total")
    err = layers.get("stderr_global")
    depth = layers.get("depth")
    d = {"exposure": auto_exposure(layers.get("global", layers.get("local"))), "tone_mapper": "aces",
         "signed_limit": _robust_abs_max(luminance(gap)) if gap is not None else 1.0,
         "error_max": _robust_abs_max(luminance(err)) if err is not None else 1.0}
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
        lo, hi = metric_range(name)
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


def viewer_data(result: SceneResult, display: Mapping[str, Any]) -> dict:
    """Every layer of a result, encoded for the viewer (see the module notes)."""
    layers = []
    names = layer_order(result.layers)
    for name in names:
        a = np.asarray(result.layers[name])
        kind = layer_kind(name)
        if kind == "id":
            data, dtype = a.astype(np.uint32), "u32"
        elif kind in ("error", "normal", "metric", "significance"):
            data, dtype = np.nan_to_num(a).astype(np.float16), "f16"
        else:
            data, dtype = a.astype(np.float32), "f32"
        entry = {"name": name, "kind": kind, "channels": 1 if a.ndim == 2 else int(a.shape[2]),
                 "dtype": dtype, "codec": CODEC, "data": pack_layer(data),
                 "stderr": stderr_layer_of(name, result.layers)}
        if kind == "metric":
            entry["shown_range"] = list(metric_range(name))
        layers.append(entry)
    h, w = np.asarray(result.layers[names[0]]).shape[:2]
    return {"width": int(w), "height": int(h), "display": dict(display), "layers": layers}


def data_script(stem: str, data: Mapping[str, Any]) -> str:
    """The ``data/STEM.js`` file: ``LIGHTGAP_DATA[stem] = data``, escaped like :func:`script_json`.

    The base64 payloads (``[A-Za-z0-9+/=]`` only) are spliced in unescaped: that keeps a
    large file from being scanned character by character.
    """
    payloads = []
    light = {**data, "layers": []}
    for layer in data["layers"]:
        payloads.append(layer["data"])
        light["layers"].append({**layer, "data": f"@@{len(payloads) - 1}@@"})
    text = script_json(light)
    parts = text.split('"@@')
    out = [parts[0]]
    for part in parts[1:]:
        index, _, rest = part.partition('@@"')
        out.append('"' + payloads[int(index)] + '"' + rest)
    return (f"(window.LIGHTGAP_DATA = window.LIGHTGAP_DATA || {{}})[{script_json(stem)}] = "
            + "".join(out) + ";\n")


