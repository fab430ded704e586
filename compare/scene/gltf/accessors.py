"""glTF accessors decoded into NumPy arrays, every byte range checked, sparse accessors applied.

An accessor's elements lie in a buffer view at ``byteOffset``, one every
``byteStride`` bytes (tightly packed without one); the last element must end
inside the view and the view inside its buffer, or the pointer of the
accessor says by how much it overruns. Normalised integers become floats as
GPUs make them (unsigned c/(2ⁿ−1), signed max(c/(2ⁿ⁻¹−1), −1)), in float32;
float values must be finite. The arrays are views of the buffer where they
can be (no copy of a million vertices is made before it is needed).
"""

from __future__ import annotations

import numpy as np

from .container import GltfFile
from .schema import pointer

__all__ = ["COMPONENTS", "read_accessor"]

#: componentType → NumPy dtype (little-endian).
COMPONENTS: dict[int, np.dtype] = {5120: np.dtype("<i1"), 5121: np.dtype("<u1"), 5122: np.dtype("<i2"),
                                   5123: np.dtype("<u2"), 5125: np.dtype("<u4"), 5126: np.dtype("<f4")}
#: accessor type → components per element.
WIDTHS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def _strided(g: GltfFile, ptr: str, view: int, offset: int, dtype: np.dtype, width: int, count: int) -> np.ndarray:
    """``count`` elements of ``width`` components from buffer view ``view`` at ``offset``, bounds checked."""
    data, v_offset, v_length, stride = g.buffer_view(view)
    size = dtype.itemsize * width
    stride = stride or size
    if stride < size:
        raise g.error(pointer("bufferViews", view, "byteStride"), f"byteStride {stride} is smaller than the "
                                                                  f"{size}-byte elements of {ptr}")
    end = offset + stride * (count - 1) + size
    if end > v_length:
        raise g.error(ptr, f"{count} elements of {size} bytes every {stride} from byte {offset} end at byte {end}, "
                           f"past the {v_length} bytes of buffer view {view}")
    if offset % dtype.itemsize or (v_offset + offset) % dtype.itemsize:
        raise g.error(ptr + "/byteOffset", f"byte {v_offset + offset} of the buffer is not aligned to the "
                                           f"{dtype.itemsize}-byte components")
    record = np.dtype({"names": ["x"], "formats": [(dtype, (width,))], "offsets": [0], "itemsize": stride})
    return np.frombuffer(data, dtype=record, count=count, offset=v_offset + offset)["x"]


def _normalised(values: np.ndarray) -> np.ndarray:
    """Normalised integers as float32 (glTF 2.0 §3.11, the GPU's rule)."""
    info = np.iinfo(values.dtype)
    f = values.astype(np.float32) / np.float32(info.max)
    return np.maximum(f, np.float32(-1.0)) if info.min < 0 else f


def read_accessor(g: GltfFile, index: int) -> np.ndarray:
    """Accessor ``index`` as an (count, components) array: float32 for floats and normalised integers,
    the stored integer type otherwise.

    Raises
    ------
    SceneError
        At the accessor (or its buffer view, or buffer): a byte range that
        overruns, a misaligned offset, a NaN or infinite value.
    """
    acc = g.doc["accessors"][index]
    ptr = pointer("accessors", index)
    dtype, width, count = COMPONENTS[acc["componentType"]], WIDTHS[acc["type"]], acc["count"]
    if "bufferView" in acc:
        values = _strided(g, ptr, acc["bufferView"], acc.get("byteOffset", 0), dtype, width, count)
    else:
        values = np.zeros((count, width), dtype=dtype)
    sparse = acc.get("sparse")
    if sparse is not None:
        values = np.array(values)  # a copy to write into
        n = sparse["count"]
        si, sv = sparse["indices"], sparse["values"]
        where = _strided(g, ptr + "/sparse/indices", si["bufferView"], si.get("byteOffset", 0),
                         COMPONENTS[si["componentType"]], 1, n)[:, 0].astype(np.int64)
        if n and (where.max() >= count):
            raise g.error(ptr + "/sparse/indices", f"index {int(where.max())} out of range for {count} elements")
        values[where] = _strided(g, ptr + "/sparse/values", sv["bufferView"], sv.get("byteOffset", 0), dtype,
                                 width, n)
    if acc.get("normalized", False) and dtype.kind in "iu":
        values = _normalised(values)
    if values.dtype.kind == "f" and not np.isfinite(values).all():  # (the fast test first: a row-wise one is slow)
        bad = int(np.argmin(np.isfinite(values).all(axis=1)))
        raise g.error(ptr, f"element {bad} is {values[bad].tolist()}: accessor values must be finite")
    return values
