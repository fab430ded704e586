"""Scenes (as dicts for compare.scene.scene_from_dict) and geometry helpers for the reference tests."""

from __future__ import annotations

import copy

import numpy as np


def furnace_scene(*, smooth: bool = False, two_sided: bool = False, rho_d: float = 1.0, rho_s: float = 0.0,
                  model: str = "phong", exponent: float = 10.0, radiance: float = 0.5, resolution: int = 16,
                  spp: int = 64, passes: int = 4) -> dict:
    """A sphere of albedo ρ_d (+ a ρ_s lobe) inside a uniform emitter (docs/design.md §1, white furnace)."""
    return {
        "name": "furnace",
        "camera": {"origin": [0.0, 0.0, 4.0], "target": [0.0, 0.0, 0.0], "fov": 35.0,
                   "resolution": [resolution, resolution]},
        "materials": {"m": {"model": model, "k_diffuse": rho_d, "color_diffuse": [1.0, 1.0, 1.0],
                            "k_specular": rho_s, "exponent": exponent, "two_sided": two_sided}},
        "objects": [{"name": "ball", "shape": "sphere", "material": "m", "smooth": smooth,
                     "segments": 48, "rings": 24}],
        "lights": [{"type": "ambient", "radiance": radiance}],
        "render": {"spp": spp, "passes": passes, "max_depth": -1, "bounces": 1},
    }


def inside_sphere_scene(rho: float, *, segments: int = 128, resolution: int = 16) -> dict:
    """The inside of a closed two-sided diffuse sphere of albedo ρ with a point light at its centre."""
    return {
        "name": "inside-sphere",
        "camera": {"origin": [0.0, 0.0, 0.0], "target": [0.0, 0.0, 1.0], "fov": 60.0,
                   "resolution": [resolution, resolution]},
        "materials": {"shell": {"k_diffuse": rho, "color_diffuse": [1.0, 1.0, 1.0], "two_sided": True}},
        "objects": [{"name": "shell", "shape": "sphere", "material": "shell", "segments": segments,
                     "rings": segments // 2}],
        "lights": [{"type": "point", "position": [0.0, 0.0, 0.0], "intensity": 1.0}],
        "render": {"spp": 64, "passes": 8, "max_depth": -1, "bounces": 4},
    }


def ball_on_floor_scene(resolution: int = 32) -> dict:
    """A glossy ball on a diffuse floor: a point light and a sky, so both direct and indirect light."""
    return copy.deepcopy({
        "name": "ball-on-floor",
        "camera": {"origin": [0.0, 1.5, 5.0], "target": [0.0, 0.3, 0.0], "fov": 35.0,
                   "resolution": [resolution, resolution]},
        "materials": {
            "white": {"k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]},
            "red": {"model": "blinn-phong", "k_diffuse": 0.6, "color_diffuse": [0.9, 0.2, 0.1],
                    "k_specular": 0.3, "exponent": 20.0},
        },
        "objects": [
            {"name": "floor", "shape": "rectangle", "material": "white",
             "transform": {"scale": 3.0, "rotate": {"axis": [1.0, 0.0, 0.0], "angle": -90.0}}},
            {"name": "ball", "shape": "sphere", "material": "red",
             "transform": {"translate": [0.0, 0.8, 0.0], "scale": 0.8}},
        ],
        "lights": [{"type": "point", "position": [2.0, 4.0, 3.0], "intensity": 30.0},
                   {"type": "ambient", "radiance": 0.3}],
        "render": {"spp": 4, "passes": 4, "max_depth": -1, "bounces": 2},
    })


def quad_scene(*, distance: float = 5.0, resolution: int = 17, material: dict | None = None,
               tilt: float = 0.0, lights: list | None = None, fov: float = 30.0) -> dict:
    """A 2×2 rectangle facing the camera (optionally tilted about the y axis by ``tilt`` degrees)."""
    return {
        "name": "quad",
        "camera": {"origin": [0.0, 0.0, distance], "target": [0.0, 0.0, 0.0], "fov": fov,
                   "resolution": [resolution, resolution]},
        "materials": {"m": material or {"k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]}},
        "objects": [{"name": "quad", "shape": "rectangle", "material": "m",
                     "transform": {"rotate": {"axis": [0.0, 1.0, 0.0], "angle": tilt}}}],
        "lights": lights or [{"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 10.0}],
        "render": {"spp": 16, "passes": 2, "max_depth": -1, "bounces": 1},
    }


def pixel_directions(camera, offset=(0.5, 0.5)) -> np.ndarray:
    """(H, W, 3) world directions of the rays through pixel (i + ox, j + oy) (docs/design.md §2, measured formula).

    ``offset`` (0.5, 0.5) is the pixel centre; j = 0 is the top row.
    """
    w, h = camera.width, camera.height
    fwd = np.subtract(camera.target, camera.origin)
    fwd = fwd / np.linalg.norm(fwd)
    left = np.cross(camera.up, fwd)
    left /= np.linalg.norm(left)
    up = np.cross(fwd, left)
    a = w / h
    tx = camera.tan_half_fov_x
    i = np.arange(w) + offset[0]
    j = np.arange(h) + offset[1]
    x = (1 - 2 * i / w)[None, :] * tx
    y = (1 - 2 * j / h)[:, None] * tx / a
    d = x[..., None] * left + y[..., None] * up + fwd
    return d / np.linalg.norm(d, axis=-1, keepdims=True)
