"""The ``[[lights]]`` tables: point, spot, directional, ambient and area lights."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .messages import join_path, quote
from .model import (
    IDENT_RE,
    LIGHT_TYPES,
    AmbientLight,
    AreaLight,
    DirectionalLight,
    Light,
    Material,
    Object,
    PointLight,
    SpotLight,
)
from .reading import Checker, Table
from .shapes import read_object


def read_light(c: Checker, path: str, data: Any, index: int, base_dir: Path, materials: dict[str, Material],
               objects: list[Object | None]) -> Light | None:
    """One ``[[lights]]`` table (the ``index``-th); None if it is invalid (recorded in ``c``).

    An area light with a shape of its own adds its object to ``objects`` and
    its emitting material (``light:NAME``) to ``materials``.
    """
    t = Table(c, data, path)
    ltype = t.string("type", required=True, choices=LIGHT_TYPES)
    name = t.string("name", default=f"light{index}", pattern=IDENT_RE, what="light name")
    if ltype is None or name is None:
        return None
    if ltype == "point":
        pos = t.vec3("position", required=True)
        inten = t.color("intensity", required=True, what="intensity")
        t.finish()
        return None if pos is None or inten is None else PointLight(name, pos, inten)
    if ltype == "spot":
        pos = t.vec3("position", required=True)
        target = t.vec3("target", required=True)
        inten = t.color("intensity", required=True, what="intensity")
        cutoff = t.number("cutoff_angle", default=20.0, lo=0.0, hi=90.0, lo_open=True)
        beam = t.number("beam_width", default=None, lo=0.0, hi=90.0) if t.has("beam_width") else (
            None if cutoff is None else 0.75 * cutoff)
        t.finish()
        if pos is None or target is None or inten is None or cutoff is None or beam is None:
            return None
        if beam > cutoff:
            c.error(join_path(path, "beam_width"), f"beam_width {beam:g}° is wider than cutoff_angle {cutoff:g}°")
            return None
        if np.linalg.norm(np.subtract(target, pos)) <= 1e-12:
            c.error(join_path(path, "target"), "target equals position; the spot has no direction")
            return None
        return SpotLight(name, pos, target, inten, cutoff, beam)
    if ltype == "directional":
        d = t.vec3("direction", required=True, nonzero=True)
        e = t.color("irradiance", required=True, what="irradiance")
        t.finish()
        return None if d is None or e is None else DirectionalLight(name, tuple(np.asarray(d) / np.linalg.norm(d)), e)
    if ltype == "ambient":
        r = t.color("radiance", required=True, what="radiance")
        t.finish()
        return None if r is None else AmbientLight(name, r)
    return _read_area_light(c, t, path, data, name, base_dir, materials, objects)


def _read_area_light(c: Checker, t: Table, path: str, data: Any, name: str, base_dir: Path,
                     materials: dict[str, Material], objects: list[Object | None]) -> AreaLight | None:
    """An area light: an existing emissive object (``object``), or a shape of its own with a ``radiance``."""
    if t.has("object"):
        oname = t.string("object")
        t.finish()
        if oname is None:
            return None
        match = [o for o in objects if o is not None and o.name == oname]
        if not match:
            c.error(join_path(path, "object"), f"unknown object {quote(oname)}")
            return None
        mat = materials.get(match[0].material)
        if mat is None or not mat.is_emissive:
            c.error(join_path(path, "object"), f"object {quote(oname)} has no emission "
                                               f"(its material {match[0].material!r} needs emission > 0)")
            return None
        assert mat.emission is not None  # is_emissive: an emission > 0
        return AreaLight(name, oname, mat.emission)
    radiance = t.color("radiance", required=True, what="radiance")
    t.raw("type")
    t.raw("name")
    obj = read_object(c, path, data, base_dir, materials, for_light=True)
    if obj is None or radiance is None:
        return None
    mat_name = f"light:{name}"
    materials[mat_name] = Material(mat_name, "blinn-phong", None, None, 0.0, (0.0, 0.0, 0.0), 0.0, (1.0, 1.0, 1.0), 1.0,
                                   radiance, False)
    obj = Object(name, obj.shape, mat_name, obj.smooth, obj.mesh, obj.world_from_object, obj.file, obj.file_sha256)
    objects.append(obj)
    return AreaLight(name, name, radiance)
