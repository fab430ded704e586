"""The ``[camera]`` table: a perspective pinhole camera whose pixels float32 can resolve."""

from __future__ import annotations

from typing import Any

import numpy as np

from .bounds import FAR_CLIP_MAX, NEAR_CLIP_MIN, PIXEL_FOOTPRINT_MIN, fov_range, pixel_footprint
from .messages import describe
from .model import Camera
from .reading import Checker, Table


def read_camera(c: Checker, data: Any) -> Camera | None:
    """The ``[camera]`` table; None if it is invalid (every problem recorded in ``c``)."""
    t = Table(c, data, "camera")
    origin = t.vec3("origin", required=True)
    target = t.vec3("target", required=True)
    up = t.vec3("up", default=[0.0, 1.0, 0.0], nonzero=True)
    fov = t.number("fov", default=40.0, lo=0.0, hi=180.0, lo_open=True, hi_open=True)
    fov_axis = t.string("fov_axis", default="x", choices=("x", "y"))
    res = t.raw("resolution", [256, 256])
    resolution = None
    if isinstance(res, list) and len(res) == 2 and all(isinstance(r, int) and not isinstance(r, bool) for r in res):
        if all(1 <= r <= 16384 for r in res):
            resolution = (int(res[0]), int(res[1]))
        else:
            c.error("camera.resolution", f"{res} is out of range; expected [width, height] with each in [1, 16384]")
    else:
        c.error("camera.resolution", f"expected [width, height] (2 integers), found {describe(res)}")
    near = t.number("near_clip", default=1e-2, lo=NEAR_CLIP_MIN, hi=FAR_CLIP_MAX)
    far = t.number("far_clip", default=1e4, lo=0.0, lo_open=True, hi=FAR_CLIP_MAX)
    t.finish()
    if fov is not None and fov_axis is not None and resolution is not None:
        _check_pixel_footprint(c, fov, fov_axis, resolution)
    if origin and target:
        fwd = np.subtract(target, origin)
        if np.linalg.norm(fwd) <= 1e-12:
            c.error("camera.target", "target equals origin; the view direction has zero length")
            return None
        if up and np.linalg.norm(np.cross(fwd / np.linalg.norm(fwd), np.asarray(up) / np.linalg.norm(up))) < 1e-6:
            c.error("camera.up", f"up {list(up)} is parallel to the view direction {list(fwd)}")
            return None
    if near is not None and far is not None and near >= far:
        c.error("camera.far_clip", f"far_clip {far} must be greater than near_clip {near}")
        return None
    if (origin is None or target is None or up is None or fov is None or fov_axis is None or resolution is None
            or near is None or far is None):
        return None
    return Camera(origin, target, up, fov, fov_axis, resolution, near, far)


def _check_pixel_footprint(c: Checker, fov: float, fov_axis: str, resolution: tuple[int, int]) -> None:
    """Record an issue if a pixel spans less than :data:`PIXEL_FOOTPRINT_MIN`, naming the fov range that works."""
    if pixel_footprint(fov, fov_axis, resolution) >= PIXEL_FOOTPRINT_MIN:
        return
    width, height = resolution
    span = fov_range(fov_axis, resolution)
    valid = (f"at {width}x{height} pixels expected fov in [{span[0]:.4g}, {span[1]:.6g}] degrees" if span
             else f"no fov works at {width}x{height} pixels; lower the resolution")
    c.error("camera.fov", f"{fov:g}° makes the smallest pixel span "
                          f"{pixel_footprint(fov, fov_axis, resolution):.3g} rad, "
                          f"less than {PIXEL_FOOTPRINT_MIN:.3g} (64 float32 steps of a unit ray direction): "
                          f"neighbouring pixels would see the same ray; {valid}")
