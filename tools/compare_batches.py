"""Compare two batch output folders: the same EXR layers bit for bit, the same metrics, timings aside.

A refactoring must not change a single result. Run the default batch with the
old code and with the new one into two folders, then::

    .venv/bin/python tools/compare_batches.py OLD_OUT NEW_OUT

Every scene point's EXR layers must be bit-identical (same names, dtypes,
shapes and bytes, NaNs included), its EXR header attributes, its ``.json`` and
the batch's ``metrics.json`` equal once the fields that depend on when and by
which code a run happened are left out (timings, the cache key, which hashes
the code, and the recorded file hashes, which cover the header's timings).
Exit status 0 when everything matches, 1 otherwise, with one line per
difference.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

#: Keys whose values depend on the run, not on the results (dropped at any depth before comparing).
VOLATILE = frozenset({"timings", "render_seconds", "seconds", "cache_key", "files", "wall_seconds", "pid",
                      "lightgap.timings", "lightgap.cache_key", "lightgap.reference_history"})


def _strip(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _diff(a: Any, b: Any, where: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}.{k}: only in {'new' if k not in a else 'old'}")
            else:
                _diff(a[k], b[k], f"{where}.{k}", out)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b)):
            _diff(x, y, f"{where}[{i}]", out)
    elif a != b and not (isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b)):
        out.append(f"{where}: {a!r} != {b!r}")


def compare_layers(old: dict[str, np.ndarray], new: dict[str, np.ndarray], where: str, out: list[str]) -> None:
    """Append a line per layer that is missing or not bit-identical."""
    for name in sorted(set(old) | set(new)):
        if name not in old or name not in new:
            out.append(f"{where}: layer {name!r} only in {'new' if name not in old else 'old'}")
            continue
        a, b = np.asarray(old[name]), np.asarray(new[name])
        if a.dtype != b.dtype or a.shape != b.shape or a.tobytes() != b.tobytes():
            out.append(f"{where}: layer {name!r} differs ({a.dtype}{a.shape} vs {b.dtype}{b.shape})")


def compare_folders(old: Path, new: Path) -> list[str]:
    """Every difference between two batch output folders, one line each (empty: identical results)."""
    from compare.exr import read_exr

    out: list[str] = []
    old_points = {p.relative_to(old) for p in old.glob("*/*.json") if not p.name.startswith(".")}
    new_points = {p.relative_to(new) for p in new.glob("*/*.json") if not p.name.startswith(".")}
    for rel in sorted(old_points ^ new_points):
        out.append(f"{rel}: only in {'old' if rel in old_points else 'new'}")
    for rel in sorted(old_points & new_points):
        _diff(_strip(json.loads((old / rel).read_text())), _strip(json.loads((new / rel).read_text())), str(rel), out)
        (la, aa), (lb, ab) = read_exr(old / rel.with_suffix(".exr")), read_exr(new / rel.with_suffix(".exr"))
        compare_layers(la, lb, str(rel.with_suffix(".exr")), out)
        _diff(_strip(aa), _strip(ab), f"{rel.with_suffix('.exr')} header", out)
    _diff(_strip(json.loads((old / "metrics.json").read_text())),
          _strip(json.loads((new / "metrics.json").read_text())), "metrics.json", out)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old", type=Path)
    p.add_argument("new", type=Path)
    a = p.parse_args(argv)
    differences = compare_folders(a.old, a.new)
    for line in differences:
        print(line)
    points = len([p for p in a.old.glob("*/*.json") if not p.name.startswith(".")])
    print(f"{points} scene points compared: " + ("identical" if not differences else f"{len(differences)} differences"))
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main())
