"""Array namespaces: the local renderer's math written once, run on Dr.Jit or on NumPy arrays.

Everything after primary visibility (interpolation, the lights, the reflection
model, the set-up of shadow rays, the pixel filter's inputs) is written against
a small namespace ``xp`` of array operations, so that the same functions run on
either kind of array:

==============  =============================================  ==========================
namespace       arrays                                         Mitsuba variants
==============  =============================================  ==========================
:class:`Jit`    the variant's Dr.Jit arrays (``mi.Float``,     ``llvm_*``, ``cuda_*``:
                ``mi.Vector3f``, ``mi.Color3f``, ...), traced  the frame is one kernel
                lazily
:class:`NumPy`  NumPy float32 arrays, laid out as in Dr.Jit:   ``scalar_*``: Mitsuba has
                a scalar per point (N,), a vector or colour    no array type there; it
                per point (3, N), a constant vector (3, 1)     casts the rays, NumPy does
                (it broadcasts against both)                   the rest
==============  =============================================  ==========================

Both follow Dr.Jit's semantics wherever the two could differ: float32
arithmetic throughout, a masked gather gives 0 (False) in inactive lanes,
:meth:`NumPy.mulsign` uses the sign bit, a component is ``v[0]``, ``v[1]``,
``v[2]``. They differ only in rounding (Dr.Jit fuses the products of a dot
product into FMAs and has its own ``acos`` and ``power``): results agree to
float32 precision, not bit for bit.
"""

from __future__ import annotations

from collections.abc import Iterable
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

#: An array of a namespace: the variant's Dr.Jit arrays (:class:`Jit`), NumPy arrays (:class:`NumPy`).
Array = Any
#: A namespace, :class:`Jit` or :class:`NumPy` (they share their methods' names, not a base class).
Namespace = Any


def _f32(a: npt.ArrayLike) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float32))


class Jit:
    """Dr.Jit arrays of a JIT Mitsuba variant (LLVM or CUDA).

    Parameters
    ----------
    mi : module
        ``mitsuba`` with the variant set (its types are looked up once, here).
    """

    jit = True

    def __init__(self, mi: ModuleType) -> None:
        import drjit as dr

        self.dr = dr
        self.Float, self.UInt32, self.Bool = mi.Float, mi.UInt32, mi.Bool
        self.Vector3f, self.Point3f, self.Vector3u, self.Color3f = mi.Vector3f, mi.Point3f, mi.Vector3u, mi.Color3f
        for name in ("dot", "cross", "normalize", "norm", "squared_norm", "sqrt", "rcp", "acos", "power",
                     "maximum", "minimum", "abs", "mulsign", "select", "isfinite"):
            setattr(self, name, getattr(dr, name))

    # ---- constants (width-1 arrays: they broadcast against any width)

    def vector(self, v: Iterable[float]) -> Array:
        """A constant 3-vector."""
        return self.Vector3f(*(float(x) for x in v))

    def point(self, v: Iterable[float]) -> Array:
        """A constant point (the same as :meth:`vector` but for its Dr.Jit type)."""
        return self.Point3f(*(float(x) for x in v))

    def colour(self, c: Iterable[float]) -> Array:
        """A constant RGB colour."""
        return self.Color3f(*(float(x) for x in c))

    def zero_colour(self) -> Array:
        """The colour 0."""
        return self.Color3f(0.0)

    # ---- arrays from NumPy

    def floats(self, a: npt.ArrayLike) -> Array:
        return self.Float(_f32(a).reshape(-1))

    def uints(self, a: npt.ArrayLike) -> Array:
        return self.UInt32(np.ascontiguousarray(np.asarray(a, dtype=np.uint32).reshape(-1)))

    def bools(self, a: npt.ArrayLike) -> Array:
        return self.Bool(np.ascontiguousarray(np.asarray(a, dtype=bool).reshape(-1)))

    def vectors(self, a: npt.ArrayLike) -> Array:
        """(N, 3) → a 3-vector per point."""
        return self.Vector3f(_f32(np.asarray(a).T))

    def uvectors(self, a: npt.ArrayLike) -> Array:
        """(N, 3) unsigned integers → a triple per point."""
        return self.Vector3u(np.ascontiguousarray(np.asarray(a, dtype=np.uint32).T))

    def colours(self, a: npt.ArrayLike) -> Array:
        """(N, 3) → a colour per point."""
        return self.Color3f(_f32(np.asarray(a).T))

    def trues(self, n: int) -> Array:
        return self.dr.full(self.Bool, True, n)

    def arange(self, n: int) -> Array:
        """0, 1, ..., n − 1 as unsigned integers."""
        return self.dr.arange(self.UInt32, n)

    def to_float(self, x: Array) -> Array:
        """Integers (or floats) as float32 scalars."""
        return self.Float(x)

    def vector3(self, x: Array, y: Array, z: Array) -> Array:
        """A vector per point from its three components."""
        return self.Vector3f(x, y, z)

    def width(self, x: Array) -> int:
        return self.dr.width(x)

    # ---- memory

    def gather(self, table: Array, index: Array, active: Array = True) -> Array:
        """``table[index]`` per lane, 0 (False) where ``active`` is False."""
        return self.dr.gather(type(table), table, index, active)

    def lookup(self, table: Array, size: int, row: Array, t: Array, active: Array = True) -> Array:
        """Linear interpolation in the rows of a table (row-major, ``size`` points over t ∈ [0, 1])."""
        dr = self.dr
        x = dr.clip(t, 0.0, 1.0) * float(size - 1)
        i = dr.minimum(self.UInt32(x), size - 2)  # the float-to-unsigned conversion floors a non-negative x
        f = x - self.Float(i)
        base = row * size + i
        a = dr.gather(self.Float, table, base, active)
        b = dr.gather(self.Float, table, base + 1, active)
        return dr.fma(b - a, f, a)

    def eval(self, *xs: Any) -> None:
        self.dr.eval(*xs)

    def to_numpy(self, x: Array, n: int | None = None) -> np.ndarray:
        """A scalar per point as (N,), a vector or colour as (N, 3) float32, broadcast to ``n`` points."""
        dr = self.dr
        if n is not None and dr.width(x) != n:
            x = x + dr.zeros(type(x), n)
        if dr.size_v(x) == 3:
            return np.stack([np.asarray(x[k].numpy()) for k in range(3)], -1).astype(np.float32, copy=False)
        return np.asarray(x.numpy())


class NumPy:
    """NumPy float32 arrays, Dr.Jit's layout: (N,) per scalar, (3, N) per vector, constants (3, 1).

    NumPy warnings about invalid values are the caller's to silence (Dr.Jit
    gives no warnings): a frame runs inside ``np.errstate``.
    """

    jit = False

    # ---- constants

    @staticmethod
    def vector(v: npt.ArrayLike) -> np.ndarray:
        return _f32(v).reshape(3, 1)

    point = vector
    colour = vector

    @staticmethod
    def zero_colour() -> np.ndarray:
        return np.zeros((3, 1), dtype=np.float32)

    # ---- arrays from NumPy

    @staticmethod
    def floats(a: npt.ArrayLike) -> np.ndarray:
        return _f32(a).reshape(-1)

    @staticmethod
    def uints(a: npt.ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(a, dtype=np.uint32).reshape(-1))

    @staticmethod
    def bools(a: npt.ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(a, dtype=bool).reshape(-1))

    @staticmethod
    def vectors(a: npt.ArrayLike) -> np.ndarray:
        return _f32(np.asarray(a).T)

    @staticmethod
    def uvectors(a: npt.ArrayLike) -> np.ndarray:
        return np.ascontiguousarray(np.asarray(a, dtype=np.uint32).T)

    colours = vectors

    @staticmethod
    def trues(n: int) -> np.ndarray:
        return np.ones(n, dtype=bool)

    @staticmethod
    def arange(n: int) -> np.ndarray:
        return np.arange(n, dtype=np.uint32)

    @staticmethod
    def to_float(x: npt.ArrayLike) -> np.ndarray:
        return np.asarray(x).astype(np.float32)

    @staticmethod
    def vector3(x: npt.ArrayLike, y: npt.ArrayLike, z: npt.ArrayLike) -> np.ndarray:
        return np.stack(np.broadcast_arrays(x, y, z)).astype(np.float32, copy=False)

    @staticmethod
    def width(x: npt.ArrayLike) -> int:
        return int(np.shape(x)[-1]) if np.ndim(x) else 1

    # ---- arithmetic (Dr.Jit's names and semantics)

    @staticmethod
    def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]

    @staticmethod
    def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.stack(np.broadcast_arrays(a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                                            a[0] * b[1] - a[1] * b[0]))

    @classmethod
    def squared_norm(cls, a: np.ndarray) -> np.ndarray:
        return cls.dot(a, a)

    @classmethod
    def norm(cls, a: np.ndarray) -> np.ndarray:
        return np.sqrt(cls.dot(a, a))

    @classmethod
    def normalize(cls, a: np.ndarray) -> np.ndarray:
        return a * (np.float32(1.0) / np.sqrt(cls.dot(a, a)))

    sqrt = staticmethod(np.sqrt)
    acos = staticmethod(np.arccos)
    power = staticmethod(np.power)
    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)
    abs = staticmethod(np.abs)
    isfinite = staticmethod(np.isfinite)

    @staticmethod
    def rcp(a: np.ndarray) -> np.ndarray:
        return np.float32(1.0) / a

    @staticmethod
    def mulsign(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """a where b's sign bit is clear, −a where it is set (−0 counts as negative)."""
        return np.where(np.signbit(b), -a, a)

    @staticmethod
    def select(mask: npt.ArrayLike, a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
        out = np.where(mask, a, b)
        return out.astype(np.float32) if out.dtype == np.float64 else out

    # ---- memory

    @staticmethod
    def gather(table: np.ndarray, index: npt.ArrayLike, active: npt.ArrayLike = True) -> np.ndarray:
        """``table[..., index]``, 0 (False) where ``active`` is False; a one-column table broadcasts."""
        index = np.asarray(index)
        if table.shape[-1] == 1:
            out = np.broadcast_to(table, table.shape[:-1] + index.shape)
        else:
            out = table[..., index if active is True else np.where(active, index, 0)]
        if active is True:
            return out
        return np.where(active, out, np.zeros((), dtype=out.dtype))

    @staticmethod
    def lookup(table: np.ndarray, size: int, row: npt.ArrayLike, t: npt.ArrayLike,
               active: npt.ArrayLike = True) -> np.ndarray:
        """Linear interpolation in the rows of a table (row-major, ``size`` points over t ∈ [0, 1])."""
        x = (np.clip(np.asarray(t, dtype=np.float32), 0.0, 1.0) * np.float32(size - 1)).astype(np.float32)
        i = np.minimum(x.astype(np.uint32), size - 2)
        f = x - i.astype(np.float32)
        base = np.asarray(row, dtype=np.uint32) * np.uint32(size) + i
        a = NumPy.gather(table, base, active)
        b = NumPy.gather(table, base + 1, active)
        return (a + (b - a) * f).astype(np.float32)

    @staticmethod
    def eval(*xs: Any) -> None:
        pass

    @staticmethod
    def to_numpy(x: npt.ArrayLike, n: int | None = None) -> np.ndarray:
        x = np.asarray(x)
        if x.ndim == 2:
            return np.ascontiguousarray(np.broadcast_to(x, (3, n if n is not None else x.shape[1])).T)
        return np.ascontiguousarray(np.broadcast_to(x, (n if n is not None else x.shape[0],)))


def for_variant(mi: ModuleType) -> Namespace:
    """The namespace for Mitsuba's current variant: :class:`NumPy` for scalar variants, else :class:`Jit`."""
    variant = mi.variant()
    return NumPy() if variant.startswith("scalar_") else Jit(mi)
