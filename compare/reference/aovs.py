"""The reference's AOVs: depth, normal and object id of the primary ray through each pixel's centre."""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from ..scene import Scene

__all__ = ["AOVs", "primary_aovs"]


@dataclass(frozen=True, eq=False)
class AOVs:
    """Per-pixel geometry of the primary ray through each pixel's centre.

    Attributes
    ----------
    depth : ndarray, (H, W) float32
        Distance in scene units from the camera origin (the eye, not the
        near-clip plane that Mitsuba's ``depth`` AOV starts from) to the first
        hit; 0 where the ray hits nothing.
    normal : ndarray, (H, W, 3) float32
        World-space unit shading normal at the hit (interpolated vertex normals
        on smooth objects), as Mitsuba's shading frame has it; 0 on background.
    object_id : ndarray, (H, W) int32
        0 = background, i + 1 = ``scene.objects[i]``; identical on every variant
        (found from the hit shape's id, i.e. the object's name).
    """

    depth: np.ndarray
    normal: np.ndarray
    object_id: np.ndarray


def primary_aovs(mi: ModuleType, mscene: Any, scene: Scene, shape: tuple[int, int], *, jit: bool) -> AOVs:
    """The AOVs of the loaded Mitsuba scene ``mscene`` of ``scene`` (inside the variant's context).

    Parameters
    ----------
    mi : module
        ``mitsuba`` with the scene's variant current.
    mscene : mitsuba.Scene
        ``scene`` loaded by :func:`compare.mitsuba.bridge.load` (shape ids are
        object names).
    scene : Scene
    shape : (int, int)
        (H, W) of the film.
    jit : bool
        Whether the variant is a JIT one (all rays in one kernel) or scalar
        (one ray at a time).

    Raises
    ------
    RuntimeError
        A Mitsuba shape's id names no scene object.
    """
    names = {o.name: i + 1 for i, o in enumerate(scene.objects)}
    shapes = list(mscene.shapes())
    unknown = [s.id() for s in shapes if s.id() not in names]
    if unknown:
        raise RuntimeError(f"Mitsuba shapes {unknown} match no scene object (ids must be object names)")
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    aovs = _aovs_jit if jit else _aovs_scalar
    depth_np, normal_np, oid_np = aovs(mi, mscene, names, shapes, eye, shape)
    for a in (depth_np, normal_np, oid_np):
        a.setflags(write=False)
    return AOVs(depth_np, normal_np, oid_np)


def _aovs_jit(mi: ModuleType, mscene: Any, names: dict[str, int], shapes: list, eye: np.ndarray,
              shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(depth, normal, object id) of every pixel's centre ray, in one Dr.Jit kernel."""
    import drjit as dr

    height, width = shape
    sensor = mscene.sensors()[0]
    idx = dr.arange(mi.UInt32, width * height)
    x = mi.Float(idx % width)
    y = mi.Float(idx // width)
    pos = mi.Point2f((x + 0.5) / width, (y + 0.5) / height)
    ray, _ = sensor.sample_ray(mi.Float(0.0), mi.Float(0.5), pos, mi.Point2f(0.5, 0.5))
    si = mscene.ray_intersect(ray)
    valid = si.is_valid()
    d = si.p - mi.Point3f(*eye.tolist())
    depth = dr.select(valid, dr.norm(d), 0.0)
    normal = dr.select(valid, si.sh_frame.n, mi.Normal3f(0.0))
    # object ids: the shape pointer's registry index → object index, via a lookup table
    ptr = dr.reinterpret_array(mi.UInt32, si.shape)
    keys = [int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(s))[0]) for s in shapes]
    table = np.zeros(max(keys + [0]) + 1, dtype=np.int32)
    for s, key in zip(shapes, keys, strict=True):
        table[key] = names[s.id()]
    oid = dr.gather(mi.Int32, mi.Int32(table), dr.minimum(ptr, len(table) - 1))
    oid = dr.select(valid & (ptr < len(table)), oid, 0)
    depth_np = np.array(depth, dtype=np.float32).reshape(height, width)
    normal_np = np.array(normal, dtype=np.float32).T.reshape(height, width, 3)
    oid_np = np.array(oid, dtype=np.int32).reshape(height, width)
    return depth_np, normal_np, oid_np


def _aovs_scalar(mi: ModuleType, mscene: Any, names: dict[str, int], shapes: list, eye: np.ndarray,
                 shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(depth, normal, object id) of every pixel's centre ray, one Mitsuba call per ray."""
    height, width = shape
    sensor = mscene.sensors()[0]
    depth_np = np.zeros((height, width), np.float32)
    normal_np = np.zeros((height, width, 3), np.float32)
    oid_np = np.zeros((height, width), np.int32)
    for j in range(height):
        for i in range(width):
            ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((i + 0.5) / width, (j + 0.5) / height),
                                       mi.Point2f(0.5, 0.5))
            si = mscene.ray_intersect(ray)
            if si.is_valid():
                depth_np[j, i] = np.linalg.norm(np.array(si.p, dtype=np.float64) - eye)
                normal_np[j, i] = np.array(si.sh_frame.n, dtype=np.float32)
                oid_np[j, i] = names[si.shape.id()]
    return depth_np, normal_np, oid_np
