"""Scenes, closed forms and small statistics shared by the radiosity tests.

Scenes are plain dicts (as a TOML file gives them) validated by
:func:`compare.scene.scene_from_dict`. The closed forms are Howell's catalogue
of configuration factors (J. R. Howell, *A Catalog of Radiation Heat Transfer
Configuration Factors*, 3rd ed., factors C-11 and C-41), written here from the
formulas, never from a run.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np

from compare import geometry
from compare.radiosity.device import DeviceScene
from compare.radiosity.formfactors import RayCounts, trace_form_factors
from compare.radiosity.patches import Patches
from compare.scene import scene_from_dict

CAMERA = {"origin": [0.0, 0.0, 5.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
          "resolution": [16, 16]}


def load(d: dict):
    return scene_from_dict(copy.deepcopy(d))


# ------------------------------------------------------------------ closed forms

def coaxial_discs(r1: float, r2: float, h: float) -> float:
    """F from a disc of radius r1 to a parallel coaxial disc of radius r2 at distance h (Howell C-41).

    R_i = r_i/h, X = 1 + (1 + R₂²)/R₁², F₁₂ = ½·(X − √(X² − 4·(R₂/R₁)²)).
    """
    big_r1, big_r2 = r1 / h, r2 / h
    x = 1.0 + (1.0 + big_r2**2) / big_r1**2
    return 0.5 * (x - math.sqrt(x * x - 4.0 * (big_r2 / big_r1) ** 2))


def perpendicular_rectangles(w: float, h: float, length: float) -> float:
    """F from a rectangle w × l to a perpendicular one h × l sharing the edge of length l (Howell C-11).

    With W = w/l, H = h/l:
    F = 1/(πW)·[W·atan(1/W) + H·atan(1/H) − √(H²+W²)·atan(1/√(H²+W²))
        + ¼·ln( (1+W²)(1+H²)/(1+W²+H²) · (W²(1+W²+H²)/((1+W²)(W²+H²)))^{W²}
                · (H²(1+H²+W²)/((1+H²)(H²+W²)))^{H²} )].
    """
    big_w, big_h = w / length, h / length
    s = math.sqrt(big_h**2 + big_w**2)
    a = big_w * math.atan(1 / big_w) + big_h * math.atan(1 / big_h) - s * math.atan(1 / s)
    b = (1 + big_w**2) * (1 + big_h**2) / (1 + big_w**2 + big_h**2)
    c = (big_w**2 * (1 + big_w**2 + big_h**2) / ((1 + big_w**2) * (big_w**2 + big_h**2))) ** (big_w**2)
    d = (big_h**2 * (1 + big_h**2 + big_w**2) / ((1 + big_h**2) * (big_h**2 + big_w**2))) ** (big_h**2)
    return (a + 0.25 * math.log(b * c * d)) / (math.pi * big_w)


# ------------------------------------------------------------------ scenes

def discs_scene(r1: float, r2: float, h: float, segments: int = 64) -> dict:
    """Disc 1 (radius r1) in z = 0 facing +z, disc 2 (radius r2) in z = h facing −z; no lights."""
    return {
        "name": "discs", "camera": CAMERA, "materials": {"m": {"color_diffuse": [0.5, 0.5, 0.5]}},
        "objects": [
            {"name": "d1", "shape": "disk", "material": "m", "segments": segments, "transform": {"scale": r1}},
            {"name": "d2", "shape": "disk", "material": "m", "segments": segments,
             "transform": {"scale": r2, "rotate": {"axis": [1, 0, 0], "angle": 180}, "translate": [0, 0, h]}},
        ],
        "lights": [],
    }


def perpendicular_scene(w: float, h: float, length: float) -> dict:
    """Rectangle 1 (x ∈ [0, w], y ∈ [0, l], z = 0, facing +z) and 2 (x = 0, z ∈ [0, h], facing +x); no lights."""
    return {
        "name": "perpendicular", "camera": CAMERA, "materials": {"m": {"color_diffuse": [0.5, 0.5, 0.5]}},
        "objects": [
            {"name": "r1", "shape": "rectangle", "material": "m",
             "transform": {"scale": [w / 2, length / 2, 1], "translate": [w / 2, length / 2, 0]}},
            {"name": "r2", "shape": "rectangle", "material": "m",
             "transform": {"scale": [h / 2, length / 2, 1], "rotate": {"axis": [0, 1, 0], "angle": 90},
                           "translate": [0, length / 2, h / 2]}},
        ],
        "lights": [],
    }


def closed_sphere_scene(rho: float = 0.5, intensity: float = 3.0, segments: int = 24, rings: int = 12) -> dict:
    """The inside of a closed two-sided diffuse sphere of albedo ρ, a point light at its centre (faceted)."""
    return {
        "name": "closed-sphere",
        "camera": {"origin": [0.0, 0.0, 0.4], "target": [0.0, 0.0, -1.0], "up": [0.0, 1.0, 0.0], "fov": 70.0,
                   "resolution": [24, 24]},
        "materials": {"inside": {"k_diffuse": rho, "color_diffuse": [1.0, 1.0, 1.0], "two_sided": True}},
        "objects": [{"name": "sphere", "shape": "sphere", "segments": segments, "rings": rings, "smooth": False,
                     "material": "inside", "transform": {"rotate": {"axis": [0.31, 1.0, 0.17], "angle": 23.7}}}],
        "lights": [{"type": "point", "position": [0.0, 0.0, 0.0], "intensity": [intensity] * 3}],
    }


def inward_sphere_file(folder: Path, segments: int = 24, rings: int = 12) -> Path:
    """An OBJ unit sphere wound inward (its face normals point to the centre), faceted."""
    mesh = geometry.sphere(segments, rings, smooth=False)
    path = folder / "inward.obj"
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in mesh.positions]
    lines += [f"f {a + 1} {c + 1} {b + 1}" for a, b, c in mesh.faces]  # reversed winding
    path.write_text("\n".join(lines) + "\n")
    return path


def emitting_sphere_scene(folder: Path, rho: float = 0.6, radiance: float = 2.0) -> dict:
    """A closed sphere whose inside emits L_e and reflects with albedo ρ (one-sided, normals inward)."""
    inward_sphere_file(folder)
    return {
        "name": "glowing-sphere",
        "camera": {"origin": [0.0, 0.0, 0.3], "target": [0.0, 0.0, -1.0], "up": [0.0, 1.0, 0.0], "fov": 70.0,
                   "resolution": [16, 16]},
        "materials": {"glow": {"k_diffuse": rho, "color_diffuse": [1.0, 1.0, 1.0], "emission": [radiance] * 3}},
        "objects": [{"name": "sphere", "shape": "mesh", "file": "inward.obj", "smooth": False, "material": "glow"}],
        "lights": [{"type": "area", "name": "glow-light", "object": "sphere"}],
    }


def closed_box_scene(radiance: float = 5.0) -> dict:
    """A closed two-sided white room (a cube seen from inside) lit by a one-sided lamp under its ceiling."""
    return {
        "name": "closed-box",
        "camera": {"origin": [0.0, 0.0, 0.9], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 60.0,
                   "resolution": [16, 16]},
        "materials": {"walls": {"color_diffuse": [0.7, 0.6, 0.5], "two_sided": True},
                      "lamp": {"color_diffuse": [0.8, 0.8, 0.8], "emission": [radiance] * 3}},
        "objects": [
            {"name": "room", "shape": "cube", "material": "walls"},
            {"name": "lamp", "shape": "rectangle", "material": "lamp",
             "transform": {"scale": [0.3, 0.25, 1], "rotate": {"axis": [1, 0, 0], "angle": 90},
                           "translate": [0.1, 0.95, -0.05]}},
        ],
        "lights": [{"type": "area", "name": "lamp-light", "object": "lamp"}],
    }


def open_room_scene() -> dict:
    """Three walls of an open room, a box on the floor, a two-sided panel, a point light, a lamp and a sky."""
    return {
        "name": "open-room",
        "camera": {"origin": [0.0, 0.0, 3.5], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 45.0,
                   "resolution": [24, 24]},
        "materials": {"white": {"color_diffuse": [0.8, 0.75, 0.7]}, "red": {"color_diffuse": [0.6, 0.1, 0.1]},
                      "panel": {"color_diffuse": [0.3, 0.7, 0.4], "two_sided": True},
                      "lamp": {"color_diffuse": [0.5, 0.5, 0.5], "emission": [6.0, 5.0, 4.0]}},
        "objects": [
            {"name": "floor", "shape": "rectangle", "material": "white",
             "transform": {"rotate": {"axis": [1, 0, 0], "angle": -90}, "translate": [0, -1, 0]}},
            {"name": "back", "shape": "rectangle", "material": "white", "transform": {"translate": [0, 0, -1]}},
            {"name": "left", "shape": "rectangle", "material": "red",
             "transform": {"rotate": {"axis": [0, 1, 0], "angle": 90}, "translate": [-1, 0, 0]}},
            {"name": "box", "shape": "cube", "material": "white",
             "transform": {"scale": 0.3, "translate": [0.3, -0.7, -0.2]}},
            {"name": "panel", "shape": "rectangle", "material": "panel",
             "transform": {"scale": 0.3, "rotate": {"axis": [0, 1, 0], "angle": 60}, "translate": [-0.4, 0.2, 0]}},
            {"name": "lamp", "shape": "rectangle", "material": "lamp",
             "transform": {"scale": 0.2, "rotate": {"axis": [1, 0, 0], "angle": 90}, "translate": [0, 0.98, -0.3]}},
        ],
        "lights": [{"type": "area", "name": "lamp-light", "object": "lamp"},
                   {"type": "point", "position": [0.5, 0.6, 0.4], "intensity": [2.0, 2.0, 2.0]},
                   {"type": "ambient", "radiance": [0.2, 0.3, 0.4]}],
    }


# ------------------------------------------------------------------ form factors between objects

def trace(mi, scene, patch_size=None, *, rays=256, light_samples=1, seed=0) -> tuple[Patches, RayCounts]:
    """The patches of ``scene`` and their form-factor rays' counts."""
    patches = Patches.from_scene(scene, patch_size, rays=rays)
    device = DeviceScene(scene, patches, mi)
    return patches, trace_form_factors(device, rays=rays, light_samples=light_samples, seed=seed)


def object_form_factor(patches: Patches, matrix, src: int, dst: int) -> tuple[float, np.ndarray, np.ndarray]:
    """F from object ``src`` to object ``dst`` (area-weighted over the source's elements).

    Returns F, the source elements' area weights w_i and their F̂_i (for :func:`standard_error`).
    """
    obj = patches.element_object
    a = patches.element_area
    rows = np.flatnonzero(obj == src)
    sub = matrix[rows][:, np.flatnonzero(obj == dst)]
    f_i = np.asarray(sub.sum(axis=1)).reshape(-1)
    w = a[rows] / a[rows].sum()
    return float(w @ f_i), w, f_i


def standard_error(w: np.ndarray, f_i: np.ndarray, rays: int) -> float:
    """The standard error of Σ w_i F̂_i when each element casts ``rays`` rays.

    It treats each element's N rays as independent Bernoulli draws of
    probability F̂_i, with the factor N/(N − 1) by which a Latin-hypercube
    design can at most exceed independent sampling (Owen 1997; the rays' area
    and direction strata are paired that way, and stratification lowers the
    variance of smooth integrands far more): σ² = Σ_i w_i²·F̂_i(1 − F̂_i)/(N − 1).
    """
    return float(math.sqrt(np.sum(w**2 * f_i * (1.0 - f_i)) / (rays - 1)))
