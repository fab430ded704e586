"""How scene error messages write key paths, values and intervals."""

from __future__ import annotations

from typing import Any


def join_path(path: str, key: str | int) -> str:
    """The key path of ``key`` inside the table at ``path``: ``camera`` + ``fov`` → ``camera.fov``, + 0 → ``[0]``.

    >>> join_path("lights", 0), join_path("lights[0]", "position"), join_path("", "name")
    ('lights[0]', 'lights[0].position', 'name')
    """
    if isinstance(key, int):
        return f"{path}[{key}]"
    return f"{path}.{key}" if path else key


def quote(text: Any, limit: int = 80) -> str:
    """``repr(text)``, shortened to about ``limit`` characters (a hostile file may hold megabyte-long names)."""
    r = repr(text)
    return r if len(r) <= limit else r[: limit - 4] + "..." + r[-1]


def describe(value: Any) -> str:
    """A value as an error message shows what was found: its shortened ``repr`` and its type.

    >>> describe("x"), describe([1, 2])
    ("'x' (str)", '[1, 2] (list)')
    """
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{text} ({type(value).__name__})"


def range_text(lo: float | None, hi: float | None, lo_open: bool = False, hi_open: bool = False) -> str:
    """An interval as an error message writes what was expected: ``[0, 1]``, ``(0, 180)``, ``>= 1``.

    >>> range_text(0.0, 180.0, lo_open=True, hi_open=True), range_text(1, None)
    ('(0, 180)', '>= 1')
    """
    lo_text, hi_text = (f"{x:g}" if isinstance(x, float) else x for x in (lo, hi))
    if lo_text is not None and hi_text is not None:
        return f"{'(' if lo_open else '['}{lo_text}, {hi_text}{')' if hi_open else ']'}"
    if lo_text is not None:
        return f"{'>' if lo_open else '>='} {lo_text}"
    return f"{'<' if hi_open else '<='} {hi_text}"
