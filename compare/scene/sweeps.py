"""Key paths and sweeps: ``lights[0].position`` parsed and set, the ``[sweep]`` table and its labels."""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from typing import Any

from .bounds import MAX_SWEEP_POINTS
from .messages import describe, quote
from .model import Sweep
from .reading import MISSING, Checker, Table

#: A key path as error messages write them: names joined by dots, each with optional [index]es.
_KEY_PATH_RE = re.compile(r"^[A-Za-z0-9_-]+(\[\d+\])*(\.[A-Za-z0-9_-]+(\[\d+\])*)*$")
_TOKEN_RE = re.compile(r"([A-Za-z0-9_-]+)|\[(\d+)\]")


def parse_key_path(path: str) -> list[str | int]:
    """``"lights[0].position"`` → ``["lights", 0, "position"]``; ValueError if malformed."""
    if not isinstance(path, str) or not _KEY_PATH_RE.match(path):
        raise ValueError(f"malformed key path {quote(path)}; expected e.g. 'lights[0].position'")
    return [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _TOKEN_RE.finditer(path)]


def set_key_path(data: dict, path: str, value: Any) -> dict:
    """A deep copy of ``data`` with the value at key path ``path`` replaced (or added).

    Raises ``KeyError`` naming the first missing part (arrays must hold the
    index; a table may get a new key, which validation then judges).
    """
    out = _copied(data)
    tokens = parse_key_path(path)
    target: Any = out
    for i, tok in enumerate(tokens[:-1]):
        where = "".join(f"[{t}]" if isinstance(t, int) else ("." if j else "") + t
                        for j, t in enumerate(tokens[: i + 1]))
        if isinstance(tok, int):
            if not isinstance(target, list) or not 0 <= tok < len(target):
                raise KeyError(f"{where}: no such array element")
        elif not isinstance(target, dict) or tok not in target:
            if isinstance(target, dict):
                target[tok] = {}
            else:
                raise KeyError(f"{where}: not a table")
        target = target[tok]
    last = tokens[-1]
    if isinstance(last, int):
        if not isinstance(target, list) or not 0 <= last < len(target):
            raise KeyError(f"{path}: no such array element")
    elif not isinstance(target, dict):
        raise KeyError(f"{path}: the parent is not a table")
    target[last] = _copied(value)
    return out


def _copied(value: Any) -> Any:
    """A deep copy of a TOML value: tables and arrays copied (a tuple becomes an array), the rest as is.

    A TOML date or time stays one, and validation judges it as in a file (no
    scene key takes one); a copy through JSON, which has none, raised TypeError.
    """
    if isinstance(value, Mapping):
        return {k: _copied(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_copied(v) for v in value]
    return value


def read_sweep(c: Checker, data: Any) -> Sweep | None:
    """The ``[sweep]`` table (its key, values and labels; not yet its points, see :func:`with_value`)."""
    t = Table(c, data, "sweep")
    key = t.string("key", required=True)
    values = t.raw("values", required=True)
    labels = t.raw("labels", None)
    t.finish()
    if key is None or values is MISSING:
        return None
    try:
        tokens = parse_key_path(key)
    except ValueError as e:
        c.error("sweep.key", str(e))
        return None
    if tokens[0] in ("name", "sweep"):
        c.error("sweep.key", f"{quote(key)} cannot be swept")
        return None
    if not isinstance(values, list) or not values:
        c.error("sweep.values", f"expected a non-empty array of values, found {describe(values)}")
        return None
    if len(values) > MAX_SWEEP_POINTS:
        c.error("sweep.values", f"{len(values)} values; a sweep may have at most {MAX_SWEEP_POINTS} "
                                "(each is a scene validated and rendered)")
        return None
    if labels is None:
        labels = [sweep_label(key, v) for v in values]
    elif not (isinstance(labels, list) and len(labels) == len(values) and all(isinstance(x, str) for x in labels)):
        c.error("sweep.labels", f"expected {len(values)} strings, one per value, found {describe(labels)}")
        return None
    if len(set(labels)) != len(labels):
        c.error("sweep.labels", "labels must be distinct")
        return None
    return Sweep(key, tuple(values), tuple(labels))


def sweep_label(key: str, value: Any) -> str:
    """The label of the sweep point where ``key`` has ``value``, when the sweep names none.

    The one rule for default labels: a scene file's ``[sweep]`` without
    ``labels`` and the command line's ``--sweep`` (:mod:`compare.batch`) both
    use it. The label is the last part of the key path, ``=``, and the value's
    :func:`sweep_value_text`; a text longer than 24 characters is written as
    ``#`` and the first 6 hex digits of its SHA-256 instead.

    Parameters
    ----------
    key : str
        A key path (:func:`parse_key_path`), e.g. ``materials.shiny.exponent``.
    value : any TOML value

    Returns
    -------
    str
        ``last=text`` or ``last=#hash``.

    Raises
    ------
    ValueError
        ``key`` is not a key path.

    Examples
    --------
    >>> sweep_label("materials.shiny.exponent", 16.0)
    'exponent=16.0'
    >>> sweep_label("lights[0].position", [0, 3, 0])
    'position=[0,3,0]'
    >>> sweep_label("materials.shiny", {"model": "phong", "exponent": 64.0})
    'shiny=#1d600f'
    """
    last = parse_key_path(key)[-1]
    text = sweep_value_text(value)
    if len(text) > 24:
        text = "#" + hashlib.sha256(text.encode()).hexdigest()[:6]
    return f"{last}={text}"


def sweep_value_text(value: Any) -> str:
    """A sweep value as labels and tables write it: compact JSON, a string as it is.

    A TOML date or time is written as a JSON string.

    >>> sweep_value_text([0, 3.5, 0]), sweep_value_text({"type": "ambient"}), sweep_value_text("phong")
    ('[0,3.5,0]', '{"type":"ambient"}', 'phong')
    """
    return value if isinstance(value, str) else json.dumps(value, separators=(",", ":"), default=str)
