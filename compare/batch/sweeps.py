"""The ``--sweep KEY=V1,V2,...`` syntax: a key path and TOML values, and the product of several sweeps."""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..scene import MAX_SWEEP_POINTS, parse_key_path, sweep_label


@dataclass(frozen=True)
class SweepSpec:
    """One swept key path and its values (from ``--sweep`` or a scene's ``[sweep]`` table)."""

    key: str
    values: tuple[Any, ...]
    labels: tuple[str, ...]


def _split_top_level(text: str) -> list[str]:
    parts: list[str] = []
    cur: list[str] = []
    depth, quote = 0, None
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = None
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur).strip())
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur).strip())
    return parts


def _toml_value(text: str) -> Any:
    return tomllib.loads(f"v = {text}")["v"]


def _short(text: str, limit: int = 60) -> str:
    """``repr`` of a command-line text, shortened for a message."""
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def parse_sweep(text: str) -> SweepSpec:
    """Parse ``KEY=V1,V2,...``; each value is a TOML value (a bare word is taken as a string).

    Examples
    --------
    >>> parse_sweep("materials.white.exponent=1,4,16").values
    (1, 4, 16)
    >>> parse_sweep("lights[0].position=[0,1,0],[0,2,0]").values
    ([0, 1, 0], [0, 2, 0])

    Raises
    ------
    ValueError
        Malformed key path or value list; the message quotes the bad part.
    """
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise ValueError(f"--sweep {_short(text)}: expected KEY=V1,V2,... (e.g. materials.white.exponent=1,4,16)")
    if parse_key_path(key)[0] in ("name", "sweep"):
        raise ValueError(f"--sweep {_short(text)}: {key!r} cannot be swept")
    try:
        values = tuple(tomllib.loads(f"v = [{rest}]")["v"])
    except RecursionError:
        raise ValueError(f"--sweep {_short(text)}: the values are nested too deeply") from None
    except tomllib.TOMLDecodeError:
        items: list[Any] = []
        for part in _split_top_level(rest):
            if not part:
                raise ValueError(f"--sweep {_short(text)}: empty value in the list") from None
            try:
                items.append(_toml_value(part))
            except RecursionError:
                raise ValueError(f"--sweep {_short(text)}: the values are nested too deeply") from None
            except tomllib.TOMLDecodeError:
                if re.fullmatch(r"[A-Za-z0-9_.+-]+", part):
                    items.append(part)  # a bare word: a string
                else:
                    raise ValueError(f"--sweep {_short(text)}: {part!r} is not a TOML value") from None
        values = tuple(items)
    if not values:
        raise ValueError(f"--sweep {_short(text)}: no values")
    labels = tuple(sweep_label(key, v) for v in values)
    if len(set(labels)) != len(labels):
        labels = tuple(f"{lab}#{i}" for i, lab in enumerate(labels))
    return SweepSpec(key, values, labels)


def check_sweep_product(sweeps: Sequence[SweepSpec]) -> None:
    """Refuse ``--sweep`` options whose Cartesian product has more points than a scene's sweep may.

    Raises
    ------
    ValueError
        Naming the product's size and :data:`compare.scene.MAX_SWEEP_POINTS`.
    """
    points = math.prod(len(s.values) for s in sweeps) if sweeps else 1
    if points > MAX_SWEEP_POINTS:
        sizes = " × ".join(str(len(s.values)) for s in sweeps)
        raise ValueError(f"--sweep: {sizes} = {points} points per scene, more than {MAX_SWEEP_POINTS} "
                         "(each is a whole scene rendered); sweep fewer values")
