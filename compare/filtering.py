"""Texel filtering, written once: the lookup both renderers make in a texture (docs/design.md §8).

The Mitsuba reference (:mod:`compare.mitsuba.textures`) and the local
renderer (:mod:`compare.local.shading`) call :func:`lookup` with the same
float32 texels and the same operations, Dr.Jit's (:class:`DrJitOps`: traced
into the rendering kernel of a JIT variant) or NumPy's (:class:`NumPyOps`:
the local renderer in a scalar variant); so a textured point that both see
at the same texture coordinates gets the same reflectance, bit for bit in a
JIT variant.

The formula is OpenGL's (and glTF's) without mip-maps: with W×H texels and
texture coordinates (u, v) ((0, 0) the top-left corner of the image),

    x = u·W − ½,  y = v·H − ½,  i = ⌊x⌋, j = ⌊y⌋,  s = x − i, t = y − j,

    bilinear:  (1−t)·((1−s)·T[j, i] + s·T[j, i+1]) + t·((1−s)·T[j+1, i] + s·T[j+1, i+1]),

    nearest:   T[⌊v·H⌋, ⌊u·W⌋],

with every texel index wrapped per axis: ``repeat`` i mod W, ``mirror``
(glTF's MIRRORED_REPEAT) i mod 2W reflected into [0, W), ``clamp`` (glTF's
CLAMP_TO_EDGE) into [0, W−1]. Coordinates are clamped to ±2²⁴ texels first
(float32 resolves no texel beyond). Integer steps are exact; the float steps
are the same float32 operations in the same order on both sides.

Several textures share one flat table (a texture atlas: ``base`` is a
texture's first texel); ``width``, ``height``, ``base`` and the wrap modes
may be Python numbers (one texture) or per-lane arrays (the atlas).
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["WRAP_CODES", "DrJitOps", "NumPyOps", "lookup", "pack"]

#: Wrap modes as the integers :func:`lookup` takes per lane.
WRAP_CODES = {"repeat": 0, "mirror": 1, "clamp": 2}
#: Largest texel coordinate kept (float32 integers are exact up to 2²⁴).
_COORD_LIMIT = float(1 << 24)


class DrJitOps:
    """Dr.Jit operations of the current Mitsuba variant's arrays (``mi.Float``, ``mi.Int32``, ``mi.Color3f``)."""

    def __init__(self, mi: ModuleType) -> None:
        import drjit as dr

        self.dr, self.Float, self.Int32, self.UInt32, self.Color3f = dr, mi.Float, mi.Int32, mi.UInt32, mi.Color3f

    def floor_int(self, x: Any) -> tuple[Any, Any]:
        """(⌊x⌋ as float, as a signed integer) of x clamped to ±2²⁴."""
        f = self.dr.floor(self.dr.clip(x, -_COORD_LIMIT, _COORD_LIMIT))
        return f, self.Int32(f)

    def float_of(self, x: Any) -> Any:
        return self.Float(x)

    def int_of(self, x: Any) -> Any:
        return self.Int32(x)

    def select(self, m: Any, a: Any, b: Any) -> Any:
        return self.dr.select(m, a, b)

    def minimum(self, a: Any, b: Any) -> Any:
        return self.dr.minimum(a, b)

    def maximum(self, a: Any, b: Any) -> Any:
        return self.dr.maximum(a, b)

    def gather3(self, table: Any, index: Any, active: Any) -> Any:
        """The RGB texel ``index`` of a flat table (3 floats a texel); 0 where not ``active``."""
        return self.dr.gather(self.Color3f, table, self.UInt32(index), active)

    def table(self, texels: np.ndarray) -> Any:
        """A flat float table of (N, 3) (or (H, W, 3)) float32 texels."""
        return self.Float(np.ascontiguousarray(texels, dtype=np.float32).reshape(-1))

    def ints(self, a: npt.ArrayLike) -> Any:
        return self.Int32(np.ascontiguousarray(np.asarray(a, dtype=np.int32).reshape(-1)))

    def gather_int(self, table: Any, index: Any, active: Any) -> Any:
        """``table[index]`` of a table of :meth:`ints`, 0 where not ``active``."""
        return self.dr.gather(self.Int32, table, self.UInt32(index), active)


class NumPyOps:
    """The same operations on NumPy float32 / int32 arrays, in :mod:`compare.local.arrays`'s layout (colours (3, N))."""

    @staticmethod
    def floor_int(x: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        f = np.floor(np.clip(np.asarray(x, dtype=np.float32), np.float32(-_COORD_LIMIT), np.float32(_COORD_LIMIT)))
        return f, f.astype(np.int32)

    @staticmethod
    def float_of(x: npt.ArrayLike) -> np.ndarray:
        return np.asarray(x).astype(np.float32)

    @staticmethod
    def int_of(x: npt.ArrayLike) -> np.ndarray:
        return np.asarray(x).astype(np.int32)

    @staticmethod
    def select(m: npt.ArrayLike, a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
        out = np.where(m, a, b)
        return out.astype(np.float32) if out.dtype == np.float64 else out

    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)

    @staticmethod
    def gather3(table: np.ndarray, index: npt.ArrayLike, active: npt.ArrayLike) -> np.ndarray:
        idx = np.where(active, np.asarray(index, dtype=np.int64), 0)
        out = table.reshape(-1, 3)[idx].T  # (3, N)
        return np.where(active, out, np.float32(0.0))

    @staticmethod
    def table(texels: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(texels, dtype=np.float32).reshape(-1)

    @staticmethod
    def ints(a: npt.ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(a, dtype=np.int32).reshape(-1))

    @staticmethod
    def gather_int(table: np.ndarray, index: npt.ArrayLike, active: npt.ArrayLike) -> np.ndarray:
        out = table[np.where(active, np.asarray(index, dtype=np.int64), 0)]
        return np.where(active, out, np.int32(0))


def _wrap(ops: Any, i: Any, n: Any, mode: Any) -> Any:
    """Texel index ``i`` wrapped into [0, n) by ``mode`` (a code of :data:`WRAP_CODES`, or one per lane)."""
    def repeat() -> Any:
        r = i % n  # C's remainder in Dr.Jit, Python's in NumPy: the same once made non-negative
        return ops.select(r < 0, r + n, r)

    def mirror() -> Any:
        n2 = n * 2
        r = i % n2
        r = ops.select(r < 0, r + n2, r)
        return ops.select(r < n, r, n2 - 1 - r)

    def clamp() -> Any:
        return ops.minimum(ops.maximum(i, 0), n - 1)

    if isinstance(mode, int):  # one texture: only its mode is traced
        return (repeat, mirror, clamp)[mode]()
    return ops.select(mode == 0, repeat(), ops.select(mode == 1, mirror(), clamp()))


def lookup(ops: Any, table: Any, u: Any, v: Any, *, width: Any, height: Any, base: Any = 0,
           wrap_u: Any = 0, wrap_v: Any = 0, nearest: Any = False, active: Any = True) -> Any:
    """The filtered texture value at (u, v) (module notes), an RGB colour per lane (0 where not ``active``).

    Parameters
    ----------
    ops : DrJitOps or NumPyOps
    table : flat float array
        Texels, 3 floats each (``ops.table``), row-major per texture, rows top to bottom.
    u, v : float arrays
        Texture coordinates.
    width, height, base : int or integer arrays
        The texture's size in texels and the index of its first texel in ``table``.
    wrap_u, wrap_v : int or integer arrays
        Codes of :data:`WRAP_CODES`.
    nearest : bool or boolean array
        The nearest texel instead of bilinear filtering.
    active : bool or boolean array
    """
    w_f, h_f = ops.float_of(width), ops.float_of(height)
    if nearest is True:
        _, i = ops.floor_int(u * w_f)
        _, j = ops.floor_int(v * h_f)
        i, j = _wrap(ops, i, width, wrap_u), _wrap(ops, j, height, wrap_v)
        return ops.gather3(table, base + j * width + i, active)
    x = u * w_f - 0.5
    y = v * h_f - 0.5
    fx, i0 = ops.floor_int(x)
    fy, j0 = ops.floor_int(y)
    s = x - fx
    t = y - fy
    i1, j1 = _wrap(ops, i0 + 1, width, wrap_u), _wrap(ops, j0 + 1, height, wrap_v)
    i0, j0 = _wrap(ops, i0, width, wrap_u), _wrap(ops, j0, height, wrap_v)
    r0, r1 = base + j0 * width, base + j1 * width
    t00, t10 = ops.gather3(table, r0 + i0, active), ops.gather3(table, r0 + i1, active)
    t01, t11 = ops.gather3(table, r1 + i0, active), ops.gather3(table, r1 + i1, active)
    s0, t0 = 1.0 - s, 1.0 - t
    value = (t00 * s0 + t10 * s) * t0 + (t01 * s0 + t11 * s) * t
    if nearest is False:
        return value
    # per lane: the nearest texel where asked (the atlas of several textures)
    _, ni = ops.floor_int(u * w_f)
    _, nj = ops.floor_int(v * h_f)
    ni, nj = _wrap(ops, ni, width, wrap_u), _wrap(ops, nj, height, wrap_v)
    return ops.select(nearest, ops.gather3(table, base + nj * width + ni, active), value)


def pack(textures: list[tuple[np.ndarray, str, str, str]]) -> dict[str, np.ndarray]:
    """Several textures' texels in one flat table, with each one's size, first texel, wrap codes and filter.

    Parameters
    ----------
    textures : list of (texels (H, W, 3) float32, wrap_u, wrap_v, filter)

    Returns
    -------
    dict
        ``table`` (N·3,) float32; per texture ``width``, ``height``, ``base``,
        ``wrap_u``, ``wrap_v`` (int32) and ``nearest`` (bool).
    """
    sizes = [t[0].shape[0] * t[0].shape[1] for t in textures]
    base = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64) if textures else np.zeros(0, np.int64)
    if textures and int(base[-1]) + sizes[-1] >= 1 << 31:
        raise ValueError(f"the textures hold {int(base[-1]) + sizes[-1]:,} texels together, more than 2^31")
    return {
        "table": (np.concatenate([t[0].reshape(-1) for t in textures]).astype(np.float32)
                  if textures else np.zeros(3, np.float32)),
        "width": np.array([t[0].shape[1] for t in textures], dtype=np.int32),
        "height": np.array([t[0].shape[0] for t in textures], dtype=np.int32),
        "base": base.astype(np.int32),
        "wrap_u": np.array([WRAP_CODES[t[1]] for t in textures], dtype=np.int32),
        "wrap_v": np.array([WRAP_CODES[t[2]] for t in textures], dtype=np.int32),
        "nearest": np.array([t[3] == "nearest" for t in textures], dtype=bool),
    }
