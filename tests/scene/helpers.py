"""A small valid scene as a dict, for tests to mutate."""

from __future__ import annotations

import copy


def base_scene() -> dict:
    return copy.deepcopy({
        "name": "base",
        "description": "a sphere on a floor under a point light",
        "camera": {"origin": [0.0, 1.0, 6.0], "target": [0.0, 0.5, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": 40.0, "fov_axis": "x", "resolution": [32, 24]},
        "materials": {
            "white": {"model": "blinn-phong", "k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]},
            "shiny": {"model": "phong", "k_diffuse": 0.5, "color_diffuse": [0.9, 0.2, 0.2],
                      "k_specular": 0.4, "color_specular": [1.0, 1.0, 1.0], "exponent": 32.0},
        },
        "objects": [
            {"name": "ball", "shape": "sphere", "material": "shiny", "segments": 16, "rings": 8,
             "transform": {"translate": [0.0, 1.0, 0.0], "scale": 0.5}},
            {"name": "floor", "shape": "rectangle", "material": "white",
             "transform": {"rotate": [{"axis": [1.0, 0.0, 0.0], "angle": -90.0}], "scale": 3.0}},
        ],
        "lights": [
            {"type": "point", "position": [1.0, 4.0, 2.0], "intensity": [20.0, 20.0, 20.0]},
            {"type": "ambient", "radiance": 0.05},
        ],
        "render": {"spp": 16, "passes": 2},
    })
