"""The viewer's data: every layer's display copy, one script file per layer, loaded when the viewer needs it.

The viewer runs from ``file://``, where ``fetch()`` of local files fails, so its
data arrive by ``<script>`` tags: ``data/STEM.LAYER.js`` assigns one layer's
payload to ``window.LIGHTGAP_CHUNKS["STEM/LAYER"]``.  These files are what the
viewer draws from; the exact float32 values of record are the point's EXR file
beside the page, which the pixel inspector reads for the inspected pixel only
(``viewer_exr.js``: fetched over http(s), or the file the user opens from
``file://``).  Per layer of the EXR file, what is written is the smallest form
that shows it:

``alias``
    a layer bit-identical to an earlier one (bounce 1 is Mitsuba's direct
    light): no data, the other layer's values.
``derived``
    a gap layer that its component's coefficients over the layers in the file
    reproduce bit for bit in float32 (float64 arithmetic left to right, then
    rounded to float32, as :func:`compare.comparison.measure.gap_layers` does):
    no data; checked here for every pixel before it is left out, and drawn from
    the same sum over the display copies of its terms.
``chunk``
    the values themselves: radiance, metric maps and AOVs as **half floats**
    (``f16``, round to nearest even: what the colour lookups index, and 11
    significant bits, 2⁻¹¹ relative, below the reference's noise at every
    default point: its median relative standard error per pixel is 0.08 % at
    the least noisy point, 1.1 % at the median one; packed, 46 % of the bytes of
    their float32 values for the default batch); the standard errors in float32 (``f32``): they are stored
    rounded to the bits their own spread warrants
    (:func:`compare.reference.statistics.stored_stderr`), pack smaller so than
    as half floats and are exact; a narrower integer type where it holds every
    value exactly (``i8`` for the significance maps' −1/0/+1, ``u8``/``u16``/
    ``u32`` for object ids).  With ``xor``, the bits XOR those of an earlier
    chunk of the same type and shape, where that packs smaller (the layers with
    shadow rays differ from those without only in the shadows).  Little-endian,
    the bytes regrouped by position within a value (the sign/exponent bytes of
    neighbouring pixels are alike), zlib, then written as printable ASCII at 13
    bits per two characters (:data:`ALPHABET`: the 93 printable characters but
    the quote and the backslash, so no character needs an escape in a
    JavaScript string): 16/13 of the compressed size, where base64 takes 4/3.
    (UTF-16 text at 15 bits per character would take 16/15, but the files
    would no longer be UTF-8 like every other text file of the report.)
"""

from __future__ import annotations

import hashlib
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..comparison.layers import IMAGE_LAYERS, layer_kind, layer_order, stderr_layer_of

#: How a chunk's values are packed (see the module notes).
CODEC = "shuffle+deflate+base93"
#: How half-float chunks are packed: their bytes also delta-coded within each byte plane.
DELTA_CODEC = "shuffle+delta+deflate+base93"
#: The 93 characters of the text: printable ASCII but ``"`` and ``\``; two of them hold 13 bits (93² ≥ 2¹³).
ALPHABET = "".join(chr(c) for c in range(0x20, 0x7F) if chr(c) not in '"\\')
_DTYPES = {"f32": "<f4", "f16": "<f2", "u32": "<u4", "u16": "<u2", "u8": "u1", "i8": "i1"}


def chunk_name(stem: str, layer: str) -> str:
    """The data file of one layer of one sweep point, relative to the scene's folder."""
    return f"data/{stem}.{layer}.js"


# --------------------------------------------------------------------------- packing


def pack(values: np.ndarray, *, delta: bool = False) -> tuple[bytes, int]:
    """(ASCII text of the packed values, the number of compressed bytes it holds).

    With ``delta``, each byte of a byte plane is stored as its difference
    (mod 256) from the one before it in the plane: neighbouring pixels' half
    floats pack 6 % smaller so.
    """
    le = np.ascontiguousarray(values).astype(values.dtype.newbyteorder("<"), copy=False)
    planes = np.ascontiguousarray(le.view(np.uint8).reshape(-1, le.dtype.itemsize).T)
    if delta:
        planes[:, 1:] = planes[:, 1:] - planes[:, :-1]  # uint8: mod 256
    raw = zlib.compress(planes.tobytes(), 6)  # 9 saves 0.1 % on rendered noise, 3× slower
    groups = _groups13(raw)
    chars = np.frombuffer(ALPHABET.encode("ascii"), np.uint8)
    return np.stack([chars[groups % 93], chars[groups // 93]], axis=1).tobytes(), len(raw)


def _groups13(raw: bytes) -> np.ndarray:
    """The bit stream of ``raw`` (little-endian) in 13-bit groups: 13 bytes give 8 groups."""
    b = np.frombuffer(raw + bytes(-len(raw) % 13), np.uint8).reshape(-1, 13).astype(np.uint64)
    lo = np.zeros(len(b), np.uint64)
    hi = np.zeros(len(b), np.uint64)
    for i in range(8):
        lo |= b[:, i] << np.uint64(8 * i)
    for i in range(5):
        hi |= b[:, 8 + i] << np.uint64(8 * i)
    mask = np.uint64(0x1FFF)
    groups = [(lo >> np.uint64(13 * k)) & mask for k in range(4)]
    groups.append(((lo >> np.uint64(52)) | (hi << np.uint64(12))) & mask)
    groups += [(hi >> np.uint64(13 * k - 64)) & mask for k in range(5, 8)]
    return np.stack(groups, axis=1).reshape(-1).astype(np.int64)[: (8 * len(raw) + 12) // 13]


def unpack(text: bytes | str, nbytes: int, dtype: str, shape: Sequence[int], *, delta: bool = False) -> np.ndarray:
    """Inverse of :func:`pack` (``text`` as bytes or a string), as the viewer does it."""
    if isinstance(text, str):
        text = text.encode("ascii")
    index = np.full(128, -1, np.int64)
    index[np.frombuffer(ALPHABET.encode("ascii"), np.uint8)] = np.arange(93)
    codes = index[np.frombuffer(text, np.uint8)].reshape(-1, 2)
    groups = (codes[:, 0] + 93 * codes[:, 1]).astype(np.uint16)
    bits = ((groups[:, None] >> np.arange(13, dtype=np.uint16)) & 1).astype(np.uint8).reshape(-1)
    raw = np.packbits(bits[: 8 * nbytes], bitorder="little").tobytes()
    kind = np.dtype(_DTYPES[dtype])
    planes = np.frombuffer(zlib.decompress(raw), np.uint8).reshape(kind.itemsize, -1)
    if delta:
        planes = np.cumsum(planes, axis=1, dtype=np.uint8)
    return np.ascontiguousarray(planes.T).view(kind).reshape(shape)


def chunk_script(stem: str, layer: str, text: bytes) -> bytes:
    """The whole data file, UTF-8: ``LIGHTGAP_CHUNKS["STEM/LAYER"] = "…";`` (the name escaped as in a page)."""
    from .pictures import script_json

    head = f'(window.LIGHTGAP_CHUNKS = window.LIGHTGAP_CHUNKS || {{}})[{script_json(stem + "/" + layer)}] = "'
    return head.encode("utf-8") + text + b'";\n'


# --------------------------------------------------------------------------- the smallest exact form


def combine_like_the_viewer(terms: Sequence[tuple[str, float]], layers: Mapping[str, np.ndarray]) -> np.ndarray:
    """Σ c_i·x_i in float64, left to right (±1: an addition or subtraction), rounded once to float32."""
    (first, c0), rest = terms[0], terms[1:]
    acc = np.asarray(layers[first], dtype=np.float64)
    acc = acc if c0 == 1.0 else (-acc if c0 == -1.0 else acc * c0)
    for name, c in rest:
        x = np.asarray(layers[name], dtype=np.float64)
        acc = acc + x if c == 1.0 else (acc - x if c == -1.0 else acc + c * x)
    return acc.astype(np.float32)


def _derivation(name: str, layers: Mapping[str, np.ndarray]) -> list[list[Any]] | None:
    """The terms over stored layers that reproduce ``name`` bit for bit, or None.

    The component's terms are resolved over the images the file holds as the
    decomposition resolves them (an image it lacks is its default: W is Lv
    without mirrors or glass, Lx is Lv without a sky), then checked pixel by
    pixel: an image the file does not hold (the exact sky Lx) makes the check
    fail, and the layer is stored.
    """
    from ..metrics.components import COMPONENTS, IMAGES

    spec = next((s for s in COMPONENTS.values() if s.layer == name), None)
    if spec is None or spec.fit is not None or spec.per_bounce:
        return None
    held = {image: IMAGE_LAYERS.get(image, image) for image in IMAGES}
    available = [image for image, layer in held.items()
                 if layer in layers and layer != name and layer_kind(layer) == "radiance"]
    instances = spec.instances(available, 0)
    if len(instances) != 1 or not instances[0].terms:
        return None
    terms = [(held[image], c) for image, c in instances[0].terms]
    target = np.asarray(layers[name])
    if target.dtype != np.float32 or any(np.shape(layers[s]) != target.shape for s, _ in terms):
        return None
    mine = combine_like_the_viewer(terms, layers)
    return [[s, c] for s, c in terms] if np.array_equal(mine.view(np.uint32), target.view(np.uint32)) else None


def display_values(name: str, a: np.ndarray) -> tuple[np.ndarray, str]:
    """A layer's values as the viewer holds them, and their chunk type (see the module notes).

    Integer-valued layers keep every value (the narrowest integer type that
    holds them), standard errors keep their float32 bits, every other float
    layer is rounded to the nearest half float.
    """
    if a.dtype == np.float64:
        a = a.astype(np.float32)
    if a.dtype == np.float32:
        small = a.astype(np.int8)
        if np.array_equal(small.astype(np.float32).view(np.uint32), a.view(np.uint32)):
            return small, "i8"
        if name.startswith("stderr_"):
            return a, "f32"
        with np.errstate(over="ignore"):  # beyond 65504: inf, as the colour lookups would take it
            return a.astype(np.float16), "f16"
    if a.dtype == np.float16:
        return a, "f16"
    if np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_:
        top = int(a.max()) if a.size else 0
        if int(a.min() if a.size else 0) >= 0:
            for dtype, kind in ((np.uint8, "u8"), (np.uint16, "u16"), (np.uint32, "u32")):
                if top <= np.iinfo(dtype).max:
                    return a.astype(dtype), kind
    return np.asarray(a, dtype=np.float32), "f32"


def layer_entries(stem: str, layers: Mapping[str, np.ndarray]) -> tuple[list[dict], dict[str, bytes]]:
    """Every layer's entry for the viewer (its form, display type, channels, standard-error layer) and its files.

    Returns
    -------
    entries : list of dict
        In report order: ``name``, ``kind``, ``channels``, ``form`` (``chunk``,
        ``derived`` with ``terms``, ``alias`` with ``of``), ``dtype`` and
        ``file``/``bytes`` for a chunk (``xor``: the layer its bits are XOR-ed with), ``stderr``.
    files : dict of str to bytes
        Relative path → the data file's bytes.
    """
    names = layer_order(layers)
    entries: dict[str, dict] = {}
    files: dict[str, bytes] = {}
    seen: dict[tuple, str] = {}
    plain: dict[str, np.ndarray] = {}
    stderr = [n for n in names if n.startswith("stderr_")]
    # the test and the reference first: should another layer equal them, it is the alias
    main = sorted((n for n in names if n not in stderr), key=lambda n: n not in ("local", "global"))
    for name in main:
        entries[name] = _entry(stem, name, layers, seen, files, plain)
    # then the standard errors, those of the originals first (stderr_direct, not stderr_bounce1, is kept)
    for name in sorted(stderr, key=lambda n: entries.get(n[len("stderr_"):], {}).get("form") == "alias"):
        entries[name] = _entry(stem, name, layers, seen, files, plain)
    return [entries[n] for n in names], files


#: Layers never stored against another (the viewer's first view loads them alone).
FIRST_VIEW = ("local", "global")
#: A chunk is stored against another layer only when that packs it to this fraction of its own size or less.
XOR_GAIN = 0.9
#: The chunk types stored against another chunk of the same type, and the unsigned integers of their bits.
_BITS = {"f32": np.uint32, "f16": np.uint16}


def bits_of(values: np.ndarray) -> np.ndarray:
    """A float chunk's bits as unsigned integers of its width (what ``xor`` combines)."""
    return np.ascontiguousarray(values).view(_BITS["f16" if values.dtype == np.float16 else "f32"])


def _xor_base(name: str, a: np.ndarray, plain: Mapping[str, np.ndarray]) -> str | None:
    """The earlier plain chunk of ``a``'s float type whose bits XOR ``a``'s pack smallest (ranked on every 8th
    row), or None."""
    if a.dtype not in (np.float32, np.float16) or name in FIRST_VIEW or a.ndim < 2:
        return None
    rows = bits_of(a[::8])
    alone = _packed_size(rows)
    scores = {other: _packed_size(rows ^ bits_of(b[::8]))
              for other, b in plain.items() if b.shape == a.shape and b.dtype == a.dtype}
    best = min(scores, key=lambda k: scores[k], default=None)
    return best if best is not None and scores[best] <= XOR_GAIN * alone else None


def _packed_size(values: np.ndarray) -> int:
    planes = values.view(np.uint8).reshape(-1, values.dtype.itemsize).T
    return len(zlib.compress(np.ascontiguousarray(planes).tobytes(), 1))


def _entry(stem: str, name: str, layers: Mapping[str, np.ndarray], seen: dict[tuple, str],
           files: dict[str, bytes], plain: dict[str, np.ndarray]) -> dict:
    """One layer's entry: an alias of a layer in ``seen``, derived, or a chunk added to ``files`` (plain float
    chunks added to ``plain``, against which a later chunk of their type may be stored)."""
    a = np.asarray(layers[name])
    entry: dict[str, Any] = {"name": name, "kind": layer_kind(name), "channels": 1 if a.ndim == 2 else int(a.shape[2]),
                             "stderr": stderr_layer_of(name, layers)}
    digest = (a.dtype.str, a.shape, hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest())
    terms = _derivation(name, layers)
    if digest in seen:
        entry.update(form="alias", of=seen[digest])
    elif terms is not None:
        entry.update(form="derived", terms=terms)
    else:
        values, dtype = display_values(name, a)
        base = _xor_base(name, values, plain) if dtype in _BITS else None
        delta = dtype == "f16"
        text, nbytes = pack(values, delta=delta)
        if base is not None:
            xored, xbytes = pack(bits_of(values) ^ bits_of(plain[base]), delta=delta)
            if xbytes < nbytes:
                text, nbytes = xored, xbytes
                entry["xor"] = base
            else:
                base = None
        if base is None and dtype in _BITS and name not in plain:
            plain[name] = np.ascontiguousarray(values)
        rel = chunk_name(stem, name)
        files[rel] = chunk_script(stem, name, text)
        entry.update(form="chunk", dtype=dtype, file=rel, bytes=nbytes, codec=DELTA_CODEC if delta else CODEC)
    seen.setdefault(digest, name)
    return entry
