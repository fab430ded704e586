"""Scenes and reference renders shared by the local renderer's tests.

Scenes are plain dicts (as a TOML file gives them) validated by
:func:`compare.scene.scene_from_dict`; tests change what they need.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from compare.mitsuba import bridge
from compare.local.cameras import directions_from_film, film_positions, matching_sampler
from compare.scene import scene_from_dict


def sphere_scene(lights, *, material=None, resolution=(40, 32), segments=48, rings=24, spp=4, fov=32.0) -> dict:
    """A unit sphere (pole tilted off the view axis) seen from (0.3, 0.4, 5), under ``lights``."""
    return copy.deepcopy({
        "name": "sphere",
        "camera": {"origin": [0.3, 0.4, 5.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": fov, "resolution": list(resolution)},
        "materials": {"m": material or {"k_diffuse": 0.8, "color_diffuse": [1.0, 0.6, 0.3]}},
        "objects": [{"name": "ball", "shape": "sphere", "material": "m", "segments": segments, "rings": rings,
                     "transform": {"rotate": [{"axis": [1.0, 0.2, 0.0], "angle": 70.0}]}}],
        "lights": list(lights),
        "render": {"local_spp": spp},
    })


def quad_scene(lights, *, material=None, resolution=(9, 9), fov=53.13010235415598, origin=(0.0, 0.0, 5.0),
               spp=1, scale=4.0) -> dict:
    """A large quad in z = 0 facing +z (the camera looks down −z from ``origin``).

    With W = 9 and fov = 2·atan(1/2) (t_x = 0.5), pixel centre i sees the
    plane at world x = −(1 − 2(i+½)/W)·0.5·5: every pixel's hit point is
    known in closed form (:func:`quad_hits`).
    """
    return copy.deepcopy({
        "name": "quad",
        "camera": {"origin": list(origin), "target": [origin[0], origin[1], 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": fov, "resolution": list(resolution)},
        "materials": {"m": material or {"k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]}},
        "objects": [{"name": "quad", "shape": "rectangle", "material": "m", "transform": {"scale": scale}}],
        "lights": list(lights),
        "render": {"local_spp": spp},
    })


def quad_hits(scene):
    """World-space hit points on the plane z = 0 of every pixel centre (spp = 1), and unit view vectors.

    Independent of the renderer: the camera formula of docs/design.md §2 in
    float64, intersected with the plane analytically.
    """
    cam = scene.camera
    d_cam = directions_from_film(cam, film_positions(cam, 1)[:, :, 0, :])  # (H, W, 3)
    m = cam.world_from_camera
    d = d_cam @ m[:3, :3].T
    o = m[:3, 3]
    t = -o[2] / d[..., 2]
    x = o + t[..., None] * d
    v = -d
    return x, v


def load(scene_dict):
    return scene_from_dict(scene_dict)


def mitsuba_render(scene, mi, integrator, *, spp, seed=0, matching=True):
    """Render ``scene`` with Mitsuba (float64 (H, W, C) array); ``matching``: the local renderer's sample positions."""
    d = bridge.to_mitsuba_dict(scene, mi, integrator=integrator, spp=spp, seed=seed)
    if matching:
        d["sensor"]["sampler"] = matching_sampler(spp, seed)
    return np.asarray(mi.render(mi.load_dict(d, optimize=False), seed=seed, spp=spp), dtype=np.float64)


def lambert(rho, e, cos_i):
    """Radiance of a Lambertian surface: ρ/π·E·max(0, cos θ_i)."""
    return rho / math.pi * e * np.maximum(cos_i, 0.0)


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)
