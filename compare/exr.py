"""Multi-layer OpenEXR files, written atomically.

One single-part scanline EXR holds every image of a scene: a layer ``NAME``
with 3 channels is stored as channels ``NAME.R``, ``NAME.G``, ``NAME.B``
(``NAME.X``/``NAME.Y``/``NAME.Z`` for vector layers such as normals), a layer
with one channel as ``NAME.Y`` (``NAME.Z`` for depth). The unnamed layer ``""``
is stored as plain ``R``, ``G``, ``B`` (what every viewer shows first). This is
the layout Mitsuba's ``mi.Bitmap(...).split()`` and most compositors understand.

Notes
-----
==============================  ========================================
array dtype given               stored as
==============================  ========================================
float32, float64                FLOAT (float64 is rounded to float32)
float16                         HALF
bool, (u)int8/16/32, int64      UINT (values must lie in [0, 2³²))
==============================  ========================================

Header attributes are strings (``attributes``); numbers are written by the
caller as exact strings (``repr(float)``) so nothing is lost.

Files are written atomically through :func:`compare.atomic.atomic_file`, like
every file this project writes.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .atomic import atomic_file

#: Channel names by layer kind; a layer's kind is chosen by its name (see :func:`channel_names`).
_RGB = ("R", "G", "B")
_XYZ = ("X", "Y", "Z")
_VECTOR_LAYERS = ("normal", "position", "sh_normal", "geo_normal")
_Z_LAYERS = ("depth", "z")


class ExrError(OSError):
    """An EXR file could not be written or read, or does not hold what was asked."""


# --------------------------------------------------------------------------- layers ↔ channels


def channel_names(layer: str, channels: int) -> tuple[str, ...]:
    """The EXR channel names of a layer with ``channels`` channels.

    Parameters
    ----------
    layer : str
        Layer name; ``""`` for the unnamed default layer.
    channels : int
        1 or 3 (a single-channel layer is ``Y``, or ``Z`` for depth), or any
        other count (channels ``0``, ``1``, ...).
    """
    prefix = f"{layer}." if layer else ""
    base = layer.rsplit(".", 1)[-1]
    if channels == 1:
        names: tuple[str, ...] = ("Z",) if base in _Z_LAYERS else ("Y",)
    elif channels == 3:
        names = _XYZ if base in _VECTOR_LAYERS else _RGB
    elif channels == 4 and base not in _VECTOR_LAYERS:
        names = ("R", "G", "B", "A")
    else:
        names = tuple(str(i) for i in range(channels))
    return tuple(prefix + n for n in names)


def _as_channel_array(name: str, a: np.ndarray) -> np.ndarray:
    if a.dtype == np.float32 or a.dtype == np.float16:
        return np.ascontiguousarray(a)
    if a.dtype == np.float64:
        return np.ascontiguousarray(a, dtype=np.float32)
    if a.dtype == np.bool_ or np.issubdtype(a.dtype, np.integer):
        if a.size and (a.min() < 0 or a.max() > np.iinfo(np.uint32).max):
            raise ExrError(f"layer {name!r}: integer values must lie in [0, 2**32) to be stored as UINT, "
                           f"found [{a.min()}, {a.max()}]")
        return np.ascontiguousarray(a, dtype=np.uint32)
    raise ExrError(f"layer {name!r}: dtype {a.dtype} cannot be stored; expected float16/32/64, bool or integers")


def _split_layers(layers: Mapping[str, np.ndarray]) -> tuple[dict[str, np.ndarray], tuple[int, int]]:
    shape: tuple[int, int] | None = None
    channels: dict[str, np.ndarray] = {}
    for name, value in layers.items():
        if not isinstance(name, str) or any(c in name for c in "\0\n"):
            raise ExrError(f"layer name {name!r} is not a valid string")
        a = np.asarray(value)
        if a.ndim == 2:
            a = a[:, :, None]
        if a.ndim != 3 or a.shape[0] == 0 or a.shape[1] == 0:
            raise ExrError(f"layer {name!r}: expected shape (H, W) or (H, W, C), got {np.shape(value)}")
        if shape is None:
            shape = a.shape[:2]
        elif a.shape[:2] != shape:
            raise ExrError(f"layer {name!r}: shape {a.shape[:2]} differs from the other layers' {shape}")
        for i, cname in enumerate(channel_names(name, a.shape[2])):
            if cname in channels:
                raise ExrError(f"layer {name!r}: channel {cname!r} is already taken by another layer")
            channels[cname] = _as_channel_array(name, a[:, :, i])
    if shape is None:
        raise ExrError("no layers to write")
    return channels, shape


# --------------------------------------------------------------------------- write / read


def write_exr(path: str | Path, layers: Mapping[str, np.ndarray], attributes: Mapping[str, str] | None = None,
              *, compression: str = "zip") -> None:
    """Write a multi-layer EXR atomically.

    Parameters
    ----------
    path : str or Path
        Target file; replaced atomically (:func:`compare.atomic.atomic_file`).
    layers : mapping of str to ndarray
        Layer name → image of shape (H, W) or (H, W, C); every layer has the
        same H and W. Channel naming and storage types: see the module notes.
    attributes : mapping of str to str, optional
        Header attributes, stored as EXR string attributes. Names must not
        clash with the standard ones (``channels``, ``compression``, ...).
    compression : str
        ``"zip"`` (lossless, default), ``"piz"``, ``"zips"``, ``"rle"`` or ``"none"``.

    Raises
    ------
    ExrError
        Bad shapes, dtypes, names or attribute values, or the write failed.
    """
    import OpenEXR

    comp = {"zip": OpenEXR.ZIP_COMPRESSION, "zips": OpenEXR.ZIPS_COMPRESSION, "piz": OpenEXR.PIZ_COMPRESSION,
            "rle": OpenEXR.RLE_COMPRESSION, "none": OpenEXR.NO_COMPRESSION}
    if compression not in comp:
        raise ExrError(f"unknown compression {compression!r}; valid: {', '.join(comp)}")
    channels, _ = _split_layers(layers)
    header: dict = {"compression": comp[compression], "type": OpenEXR.scanlineimage}
    for key, value in (attributes or {}).items():
        if not isinstance(key, str) or not key:
            raise ExrError(f"attribute name {key!r} must be a non-empty string")
        if key in _STANDARD_ATTRIBUTES:
            raise ExrError(f"attribute name {key!r} is a standard EXR attribute; "
                           f"use a prefixed name such as 'lightgap.{key}'")
        if not isinstance(value, str):
            raise ExrError(f"attribute {key!r}: expected a string, got {type(value).__name__} "
                           f"(write numbers as exact strings)")
        header[key] = value
    try:
        # OpenEXR.File turns the arrays of the dict it is given into Channel objects: hand it a copy
        exr = OpenEXR.File(header, dict(channels))
        with atomic_file(path, "wb") as f:
            exr.write(f)
    except ExrError:
        raise
    except (OSError, RuntimeError, ValueError, TypeError) as e:
        raise ExrError(f"{path}: cannot write the EXR file: {e}") from e


_STANDARD_ATTRIBUTES = frozenset({
    "channels", "compression", "dataWindow", "displayWindow", "lineOrder", "pixelAspectRatio",
    "screenWindowCenter", "screenWindowWidth", "type", "tiles", "name", "version", "chunkCount",
})


def _layer_of(channel: str) -> tuple[str, str]:
    if "." in channel:
        layer, _, c = channel.rpartition(".")
        return layer, c
    return "", channel


_ORDER = {c: i for i, c in enumerate(("R", "G", "B", "A", "X", "Y", "Z"))}


def read_exr(path: str | Path, *,
             layers: tuple[str, ...] | None = None) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Read an EXR written by :func:`write_exr` (or any single-part scanline EXR).

    Parameters
    ----------
    path : str or Path
    layers : tuple of str, optional
        Only these layers (default: all).

    Returns
    -------
    layers : dict of str to ndarray
        Layer name → (H, W) for one channel, else (H, W, C) in R, G, B (or X,
        Y, Z) order; float32 / float16 / uint32 as stored.
    attributes : dict of str to str
        The string attributes of the header (the standard EXR ones are left out).

    Raises
    ------
    ExrError
        The file is missing, unreadable, or lacks a requested layer.
    """
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise ExrError(f"{path}: no such EXR file")
    try:
        f = OpenEXR.File(str(path), separate_channels=True)
        header = f.header()
        chans = f.channels()
    except (OSError, RuntimeError, ValueError) as e:
        raise ExrError(f"{path}: cannot read the EXR file: {e}") from e
    grouped: dict[str, list[tuple[str, np.ndarray]]] = {}
    for cname, ch in chans.items():
        layer, c = _layer_of(cname)
        grouped.setdefault(layer, []).append((c, ch.pixels))
    if layers is not None:
        missing = [n for n in layers if n not in grouped]
        if missing:
            raise ExrError(f"{path}: no layer {', '.join(map(repr, missing))}; layers: {', '.join(sorted(grouped))}")
        grouped = {n: grouped[n] for n in layers}
    out: dict[str, np.ndarray] = {}
    for layer, items in grouped.items():
        items.sort(key=lambda it: (_ORDER.get(it[0], 100), int(it[0]) if it[0].isdigit() else 0, it[0]))
        arrays = [np.asarray(a) for _, a in items]
        out[layer] = arrays[0].copy() if len(arrays) == 1 else np.stack(arrays, axis=-1)
    attrs = {k: v for k, v in header.items() if isinstance(v, str) and k not in _STANDARD_ATTRIBUTES}
    return out, attrs


def read_exr_attributes(path: str | Path) -> dict[str, str]:
    """Only the string attributes of an EXR header (the pixels are not read)."""
    import OpenEXR

    path = Path(path)
    if not path.is_file():
        raise ExrError(f"{path}: no such EXR file")
    try:
        header = OpenEXR.File(str(path), header_only=True).header()
    except (OSError, RuntimeError, ValueError) as e:
        raise ExrError(f"{path}: cannot read the EXR header: {e}") from e
    return {k: v for k, v in header.items() if isinstance(v, str) and k not in _STANDARD_ATTRIBUTES}
