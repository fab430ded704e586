"""The bounds a scene is checked against, each with where it comes from.

Coordinates and colours, the camera (with :func:`pixel_footprint` and
:func:`fov_range`, the derivations of its fov bound), the ``[render]`` settings
(:data:`RENDER_LIMITS`, checked by :func:`check_render_setting` for files and
command-line flags alike), sweeps and scene files. The checks of the other
bounds are in the sections that read them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from .messages import describe, range_text

#: Largest magnitude of a vector component (positions, directions, scales) or of a colour (intensity,
#: radiance): both renderers work in 32-bit floats, where the squared distance of two points 1e19 apart
#: already overflows, and an intensity of 1e38 is infinite.
COORDINATE_LIMIT = 1e15

#: float32's machine epsilon: the spacing of float32 numbers just above 1.
FLOAT32_EPS = 2.0**-23
#: The far clip plane is a distance: like every coordinate, within COORDINATE_LIMIT. Mitsuba builds
#: its perspective matrix in float32 from far/(far − near) and near·far/(far − near): a far_clip of
#: 1e39 is infinite there and every ray is lost (measured: a black image from 1e39 on).
FAR_CLIP_MAX = COORDINATE_LIMIT
#: Mitsuba's camera normalises the point on the near plane it maps a sample to; that point has
#: length ≈ near_clip, so its squared length near_clip² must be a normal float32 (≥ 2⁻¹²⁶): near_clip
#: ≥ 2⁻⁶³ ≈ 1.1e-19 (measured: 1e-18 renders, 1e-19 gives an image of the sky alone). 1e-12 keeps
#: seven orders of magnitude for the other products with near_clip (tan(fov/2), the pixel size).
#: No bound on far/near is needed: Mitsuba traces rays, there is no depth buffer to quantise (near
#: 1e-12 with far 1e15 renders exactly as the defaults do).
NEAR_CLIP_MIN = 1e-12
#: Smallest angle a pixel may span, in radians. Ray directions are unit float32 vectors; once rotated
#: into world space their components are quantised in steps of up to FLOAT32_EPS (the spacing next to
#: 1). A pixel must span well over one step, or neighbouring pixels (and the up to 32 × 32 strata of
#: the local renderer's sub-pixel samples) get the same direction: 64 steps. This bounds fov from
#: both sides: with half-extents t_x, t_y = tan(fov/2) of the image plane at distance 1 and the pixel
#: pitch p = 2·t/N there, the smallest pixel (in a corner) spans about p / (1 + t_x² + t_y²) radians,
#: which vanishes as fov → 0 (p → 0) and as fov → 180° (t → ∞). A fov of 1e-300 degrees used to give
#: a gap of −185 %.
PIXEL_FOOTPRINT_MIN = 64 * FLOAT32_EPS
#: Most values a sweep may have: each is a whole scene validated (and, in a batch, rendered).
MAX_SWEEP_POINTS = 4096
#: Size cap of a scene file. The bundled scenes are 1-4 KiB; tomllib (pure Python) parses ~1 MiB/s of
#: object-dense TOML, so 4 MiB (tens of thousands of objects) is read in seconds, never minutes.
SCENE_FILE_MAX_BYTES = 4 << 20


@dataclass(frozen=True)
class SettingRange:
    """The valid values of one integer ``[render]`` setting: [lo, hi] (and what :func:`check_render_setting` adds).

    Attributes
    ----------
    default : int
    lo, hi : int
        Inclusive bounds.
    why : str
        What the bounds protect (for the documentation).
    """

    default: int
    lo: int
    hi: int
    why: str


#: The ``[render]`` settings: key → default and bounds. The scene file's ``[render]`` table and the
#: command-line flags of ``lightgap render`` and ``lightgap run`` are all checked against it
#: (:func:`check_render_setting`).
RENDER_LIMITS: Mapping[str, SettingRange] = MappingProxyType({
    "spp": SettingRange(64, 1, 1 << 20, "reference samples per pixel and pass; Mitsuba also caps "
                                          "width·height·spp below 2³² per render"),
    "passes": SettingRange(4, 2, 1024, "a standard error needs 2 passes; each pass is kept in memory"),
    "max_depth": SettingRange(-1, -1, 1 << 16, "Mitsuba's path length; -1 = unbounded, 0 renders nothing"),
    "bounces": SettingRange(4, 1, 64, "per-bounce images G_1..G_K, each a stack of passes in memory"),
    "local_spp": SettingRange(16, 1, 1024, "a perfect square: stratified n × n sub-pixel samples"),
    "seed": SettingRange(0, 0, (1 << 31) - 1, "the first pass's seed; later passes derive theirs from it"),
    "radiosity_patches": SettingRange(4096, 1, 4 << 20, "radiosity: at least this many patches, the largest patch "
                                      "size that gives them (render.patch_size, in metres, sets the size itself); "
                                      "compare.radiosity.patches.MAX_PATCHES at most"),
})

#: ``render.patch_size``: the radiosity rung's longest patch edge [m] (compare.radiosity), a positive finite
#: number of metres at most a coordinate's bound; absent, ``radiosity_patches`` decides.
PATCH_SIZE_MAX = COORDINATE_LIMIT


def check_patch_size(value: Any) -> str | None:
    """Check ``render.patch_size``: None if valid, else what is wrong (as :func:`check_render_setting`)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        return f"expected a number of metres, found {describe(value)}"
    v = float(value)
    if not math.isfinite(v) or not 0.0 < v <= PATCH_SIZE_MAX:
        return f"{value!r} is out of range; expected a patch size in metres in (0, {PATCH_SIZE_MAX:g}]"
    return None


def check_render_setting(key: str, value: Any) -> str | None:
    """Check one ``[render]`` setting: None if ``value`` is valid, else what is wrong with it.

    The message names the value and what was valid, not the key (the caller
    knows where it came from: ``render.spp`` in a file, ``--spp`` on the command line).

    >>> check_render_setting("spp", -5)
    '-5 is out of range; expected [1, 1048576]'

    Raises
    ------
    KeyError
        ``key`` is not a ``[render]`` setting.
    """
    if key not in RENDER_LIMITS:
        raise KeyError(f"{key!r} is not a [render] setting; known: {', '.join(RENDER_LIMITS)}")
    r = RENDER_LIMITS[key]
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        return f"expected an integer, found {describe(value)}"
    value = int(value)
    if not r.lo <= value <= r.hi:
        return f"{value} is out of range; expected {range_text(r.lo, r.hi)}"
    if key == "max_depth" and value == 0:
        return "0 renders nothing; expected -1 (unbounded) or >= 1"
    if key == "local_spp" and math.isqrt(value) ** 2 != value:
        return f"{value} is not a perfect square (stratified sub-pixel samples: 1, 4, 9, 16, ...)"
    return None


def pixel_footprint(fov: float, fov_axis: str, resolution: tuple[int, int]) -> float:
    """The smallest angle, in radians, one pixel of the camera spans (in a corner of the image).

    See :data:`PIXEL_FOOTPRINT_MIN`: p / (1 + t_x² + t_y²), with p = 2·tan(fov/2)/N
    the pixel pitch on the image plane at distance 1 and t_x, t_y its half-extents.
    """
    width, height = resolution
    t = math.tan(math.radians(fov) / 2)
    pitch = 2 * t / (width if fov_axis == "x" else height)
    tx, ty = pitch * width / 2, pitch * height / 2
    return pitch / (1 + tx * tx + ty * ty)


def fov_range(fov_axis: str, resolution: tuple[int, int]) -> tuple[float, float] | None:
    """The fov interval (degrees) whose pixels all span >= PIXEL_FOOTPRINT_MIN, by bisection; None if none."""
    def ok(f: float) -> bool:
        return pixel_footprint(f, fov_axis, resolution) >= PIXEL_FOOTPRINT_MIN

    best = max(range(1, 180), key=lambda f: pixel_footprint(f, fov_axis, resolution))  # the widest pixels
    if not ok(best):
        return None
    ends = []
    for bad in (0.0, 180.0):  # the footprint rises with fov, then falls: one boundary on each side
        good = float(best)
        for _ in range(60):
            mid = 0.5 * (good + bad)
            good, bad = (mid, bad) if ok(mid) else (good, mid)
        ends.append(good)
    return ends[0], ends[1]
