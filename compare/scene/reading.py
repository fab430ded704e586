"""The reading machinery: a checker that collects every problem, and typed getters for TOML tables.

Each getter returns the checked value, or None when it is wrong (the problem is
recorded with its key path); callers go on reading, so one pass finds every
problem of a file.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

from ..errors import SceneIssue
from .bounds import COORDINATE_LIMIT
from .messages import describe, join_path, quote, range_text
from .model import RGB, Vec3

#: A key that is absent (a default of None means "absent is fine, and gives None").
MISSING: Any = object()


class Checker:
    """Collects the problems of one scene file."""

    def __init__(self, file: str, resources: Any = None) -> None:
        self.file = file
        self.issues: list[SceneIssue] = []
        #: the objects would need more memory than the limit: nothing is tessellated or read
        self.geometry_refused = False
        #: files held in memory under the names the scene uses (:class:`compare.scene.textures.Resources`)
        self.resources = resources
        #: glTF files read while reading this scene, by path (each is read once)
        self.gltf_files: dict[Any, Any] = {}

    def error(self, path: str, message: str) -> None:
        """Record that the value at key path ``path`` is wrong, and why."""
        self.issues.append(SceneIssue(self.file, path, message))

    def issues_at(self, prefix: str) -> list[SceneIssue]:
        """The issues recorded so far whose key path starts with ``prefix``."""
        return [i for i in self.issues if i.path.startswith(prefix)]


class Table:
    """One TOML table being read: typed getters that record errors, and unknown-key detection."""

    def __init__(self, checker: Checker, data: Any, path: str) -> None:
        self.c = checker
        self.path = path
        self.ok = isinstance(data, dict)
        self.data = data if self.ok else {}
        self.read: set[str] = set()
        if not self.ok:
            checker.error(path, f"expected a table, found {describe(data)}")

    def has(self, key: str) -> bool:
        """Whether the table holds ``key`` (it is not marked as read)."""
        return key in self.data

    def raw(self, key: str, default: Any = MISSING, required: bool = False) -> Any:
        """The value of ``key`` unchecked (marked as read); ``default`` if absent, an issue if ``required``."""
        self.read.add(key)
        if key in self.data:
            return self.data[key]
        if required and self.ok:
            self.c.error(join_path(self.path, key), "required key is missing")
        return MISSING if default is MISSING else default

    def finish(self, known: tuple[str, ...] | None = None) -> None:
        """Record every key neither read nor in ``known`` as unknown, naming the known ones."""
        known = tuple(sorted(self.read)) if known is None else known
        for key in self.data:
            if key not in self.read and key not in known:
                self.c.error(join_path(self.path, str(key)),
                             f"unknown key; known keys here: {', '.join(sorted(set(known) | self.read))}")

    # typed getters: return None on error (already recorded)

    def string(self, key: str, *, default: Any = MISSING, required: bool = False,
               choices: Sequence[str] | None = None, pattern: re.Pattern[str] | None = None,
               what: str = "") -> str | None:
        """A string, one of ``choices`` or matching ``pattern`` (a valid ``what``) if given."""
        v = self.raw(key, default, required)
        if v is MISSING:
            return None
        p = join_path(self.path, key)
        if not isinstance(v, str):
            self.c.error(p, f"expected a string, found {describe(v)}")
            return None
        if choices is not None and v not in choices:
            self.c.error(p, f"{quote(v)} is not one of: {', '.join(choices)}")
            return None
        if pattern is not None and not pattern.match(v):
            self.c.error(p, f"{quote(v)} is not a valid {what or 'name'}")
            return None
        return v

    def boolean(self, key: str, *, default: Any) -> bool | None:
        """``true`` or ``false``."""
        v = self.raw(key, default)
        if not isinstance(v, bool):
            self.c.error(join_path(self.path, key), f"expected true or false, found {describe(v)}")
            return None
        return v

    def integer(self, key: str, *, default: Any = MISSING, required: bool = False,
                lo: int | None = None, hi: int | None = None) -> int | None:
        """An integer (not a boolean) in [``lo``, ``hi``]."""
        v = self.raw(key, default, required)
        if v is MISSING:
            return None
        p = join_path(self.path, key)
        if isinstance(v, bool) or not isinstance(v, int):
            self.c.error(p, f"expected an integer, found {describe(v)}")
            return None
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            self.c.error(p, f"{v} is out of range; expected {range_text(lo, hi)}")
            return None
        return v

    def number(self, key: str, *, default: Any = MISSING, required: bool = False, lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False) -> float | None:
        """A finite number within the bounds given (see :func:`check_number`), as a float."""
        v = self.raw(key, default, required)
        if v is MISSING:
            return None
        return check_number(self.c, join_path(self.path, key), v, lo, hi, lo_open, hi_open)

    def vec3(self, key: str, *, default: Any = MISSING, required: bool = False,
             nonzero: bool = False) -> Vec3 | None:
        """Three finite numbers within ±COORDINATE_LIMIT; not of zero length if ``nonzero``."""
        v = self.raw(key, default, required)
        if v is MISSING:
            return None
        p = join_path(self.path, key)
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            self.c.error(p, f"expected an array of 3 numbers, found {describe(v)}")
            return None
        checked = [check_number(self.c, join_path(p, i), x) for i, x in enumerate(v)]
        out = [x for x in checked if x is not None]
        if len(out) != len(checked):
            return None
        for i, x in enumerate(out):
            if abs(x) > COORDINATE_LIMIT:
                self.c.error(join_path(p, i), f"{x:g} is too large: the renderers work in 32-bit floats; "
                                              f"keep vector components within ±{COORDINATE_LIMIT:g}")
                return None
        if nonzero and math.hypot(*out) <= 1e-12:
            self.c.error(p, f"{list(out)} has zero length; expected a direction")
            return None
        return tuple(out)  # type: ignore[return-value]  # three numbers, checked above

    def color(self, key: str, *, default: Any = MISSING, required: bool = False, hi: float | None = None,
              what: str = "value") -> RGB | None:
        """RGB triple or a scalar (grey); finite and >= 0, optionally <= ``hi``."""
        v = self.raw(key, default, required)
        if v is MISSING:
            return None
        p = join_path(self.path, key)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            items = [v, v, v]
            paths = [p] * 3
        elif isinstance(v, (list, tuple)) and len(v) == 3:
            items = list(v)
            paths = [join_path(p, i) for i in range(3)]
        else:
            self.c.error(p, f"expected a number or an array of 3 numbers (RGB), found {describe(v)}")
            return None
        out: list[float] = []
        for x, pp in zip(items, paths, strict=True):
            y = check_number(self.c, pp, x)
            if y is None:
                return None
            if y < 0:
                self.c.error(pp, f"{what} {y} is negative; expected >= 0")
                return None
            if hi is not None and y > hi:
                self.c.error(pp, f"{what} {y} is above {hi}")
                return None
            if y > COORDINATE_LIMIT:
                self.c.error(pp, f"{what} {y:g} is too large: the renderers work in 32-bit floats; "
                                 f"keep it within {COORDINATE_LIMIT:g}")
                return None
            out.append(y)
        return tuple(out)  # type: ignore[return-value]  # three numbers, checked above


def check_number(c: Checker, path: str, v: Any, lo: float | None = None, hi: float | None = None,
                 lo_open: bool = False, hi_open: bool = False) -> float | None:
    """``v`` as a float if it is a finite number within [``lo``, ``hi``] (open ends as flagged).

    Else None and an issue.
    """
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        c.error(path, f"expected a number, found {describe(v)}")
        return None
    v = float(v)
    if not math.isfinite(v):
        c.error(path, f"{v} is not a finite number")
        return None
    bad_lo = lo is not None and (v <= lo if lo_open else v < lo)
    bad_hi = hi is not None and (v >= hi if hi_open else v > hi)
    if bad_lo or bad_hi:
        c.error(path, f"{v:g} is out of range; expected {range_text(lo, hi, lo_open, hi_open)}")
        return None
    return v


def array_of_tables(t: Table, key: str) -> list[tuple[str, Any]]:
    """(key path, item) of each item of the array of tables ``key`` (``[[objects]]``).

    [] and an issue if not an array.
    """
    v = t.raw(key, [])
    p = join_path(t.path, key)
    if not isinstance(v, list):
        t.c.error(p, f"expected an array of tables ([[{key}]]), found {describe(v)}")
        return []
    return [(join_path(p, i), item) for i, item in enumerate(v)]
