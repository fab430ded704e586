"""Scenes with textures for the texture tests: checkerboard images written as PNG files, a textured quad."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from compare.scene import scene_from_dict
from compare.scene.gltf.builder import png_bytes

#: float32's machine epsilon.
EPS = float(np.finfo(np.float32).eps)


def checker(n: int = 8, lo: int = 30, hi: int = 230) -> np.ndarray:
    """An n×n RGB checkerboard (uint8) whose channels differ (red, green shifted a row, blue inverted)."""
    c = (np.indices((n, n)).sum(axis=0) % 2 * (hi - lo) + lo).astype(np.uint8)
    return np.stack([c, np.roll(c, 1, 0), (255 - c).astype(np.uint8)], -1)


def write_png(folder: Path, name: str, rgb: np.ndarray) -> Path:
    path = folder / name
    path.write_bytes(png_bytes(rgb))
    return path


def quad_scene(folder: Path, material: dict, *, lights: list | None = None, resolution=(40, 32), camera=None,
               extra_objects=(), materials: dict | None = None) -> object:
    """A rectangle tilted toward a camera, with ``material`` (its textures in ``folder``) and a point light."""
    data = {
        "name": "textured-quad",
        "camera": camera or {"origin": [0.3, 0.4, 3.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0],
                             "fov": 45.0, "resolution": list(resolution)},
        "materials": {"m": material, **(materials or {})},
        "objects": [{"name": "quad", "shape": "rectangle", "material": "m",
                     "transform": {"scale": [1.3, 1.1, 1.0], "rotate": {"axis": [1, 0, 0], "angle": -25}}},
                    *extra_objects],
        "lights": lights if lights is not None else [{"type": "point", "position": [0.6, 1.4, 2.0],
                                                      "intensity": 4.0}],
    }
    return scene_from_dict(data, source=folder / "scene.toml")
