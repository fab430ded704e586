"""An object's ``transform`` table: scale, rotations and translation into a world-from-object matrix."""

from __future__ import annotations

from typing import Any

import numpy as np

from .. import geometry
from .bounds import COORDINATE_LIMIT
from .messages import describe, join_path
from .model import Vec3
from .reading import Checker, Table, check_number


def read_transform(c: Checker, data: Any, path: str) -> np.ndarray | None:
    """The 4×4 world-from-object matrix of a ``transform`` table: scale, then rotations in order, then translate.

    Or the matrix itself, ``matrix = [[…], […], […], [0, 0, 0, 1]]`` (4 rows,
    row-major; any affine map with a non-zero determinant: a glTF node
    hierarchy's shears too). None if the table is invalid (recorded in ``c``).
    """
    t = Table(c, data, path)
    if t.has("matrix"):
        return _read_matrix(c, t, path)
    translate = t.vec3("translate", default=[0.0, 0.0, 0.0])
    rot_raw = t.raw("rotate", [])
    rotations: list[tuple[Vec3, float]] | None = []
    rpath = join_path(path, "rotate")
    if isinstance(rot_raw, dict):
        rot_items = [(rpath, rot_raw)]
    elif isinstance(rot_raw, list):
        rot_items = [(join_path(rpath, i), r) for i, r in enumerate(rot_raw)]
    else:
        c.error(rpath, "expected a table {axis = [x, y, z], angle = degrees} or an array of them, "
                       f"found {describe(rot_raw)}")
        rot_items, rotations = [], None
    for rp, r in rot_items:
        rt = Table(c, r, rp)
        axis = rt.vec3("axis", required=True, nonzero=True)
        angle = rt.number("angle", required=True)
        rt.finish()
        if axis is None or angle is None:
            rotations = None
        elif rotations is not None:
            rotations.append((axis, angle))
    s_raw = t.raw("scale", 1.0)
    spath = join_path(path, "scale")
    scale: tuple[float, ...] | None = None
    if isinstance(s_raw, (int, float)) and not isinstance(s_raw, bool):
        v = check_number(c, spath, s_raw)
        scale = None if v is None else (v, v, v)
    elif isinstance(s_raw, list) and len(s_raw) == 3:
        vs = [check_number(c, join_path(spath, i), x) for i, x in enumerate(s_raw)]
        numbers = [x for x in vs if x is not None]
        scale = tuple(numbers) if len(numbers) == len(vs) else None
    else:
        c.error(spath, f"expected a number or an array of 3 numbers, found {describe(s_raw)}")
    if scale is not None and any(abs(s) < 1e-12 for s in scale):
        c.error(spath, f"scale {list(scale)} is degenerate (a zero factor flattens the object)")
        scale = None
    if scale is not None and any(abs(s) > COORDINATE_LIMIT for s in scale):
        c.error(spath, f"scale {list(scale)} is too large: the renderers work in 32-bit floats; "
                       f"keep each factor within ±{COORDINATE_LIMIT:g}")
        scale = None
    t.finish()
    if translate is None or rotations is None or scale is None:
        return None
    return geometry.world_from_object(translate, rotations, scale)


def _read_matrix(c: Checker, t: Table, path: str) -> np.ndarray | None:
    """``transform = { matrix = [4 rows of 4 numbers] }``: an affine world-from-object matrix, alone in its table."""
    raw = t.raw("matrix")
    mpath = join_path(path, "matrix")
    others = [k for k in ("translate", "rotate", "scale") if t.has(k)]
    for k in others:
        t.raw(k)
        c.error(join_path(path, k), "a transform with a matrix takes no translate, rotate or scale")
    t.finish()
    if others:
        return None
    if not (isinstance(raw, list) and len(raw) == 4 and all(isinstance(r, list) and len(r) == 4 for r in raw)):
        c.error(mpath, f"expected 4 rows of 4 numbers (row-major), found {describe(raw)}")
        return None
    values = [[check_number(c, join_path(join_path(mpath, i), j), x) for j, x in enumerate(r)]
              for i, r in enumerate(raw)]
    if any(x is None for r in values for x in r):
        return None
    m = np.array(values, dtype=np.float64)
    if not np.array_equal(m[3], [0.0, 0.0, 0.0, 1.0]):
        c.error(join_path(mpath, 3), f"the last row is {list(m[3])}; an affine transform's is [0, 0, 0, 1]")
        return None
    if np.abs(m).max() > COORDINATE_LIMIT:
        c.error(mpath, f"an entry of {np.abs(m).max():g} is too large: the renderers work in 32-bit floats; "
                       f"keep entries within ±{COORDINATE_LIMIT:g}")
        return None
    det = float(np.linalg.det(m[:3, :3]))
    scale = float(np.abs(m[:3, :3]).max())
    if not abs(det) > (1e-12 * scale) ** 3:
        c.error(mpath, f"the matrix is singular (determinant {det:g}): it flattens the object")
        return None
    return m
