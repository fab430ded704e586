"""The caustic tests' geometry: which floor pixels lie in a ball's shadow, from the scene itself.

A floor pixel is *under* a ball when every one of its local samples misses the lamp (the local model's
shadow rays take an area light as a point at its centre) and its centre's floor point sees that centre
through the ball's sphere: the segment from the floor point to the lamp's centre meets the sphere
(centre and radius from the object's transform; the tessellated sphere is inscribed in it, so a pixel
the mesh shadows entirely has its centre inside the sphere's shadow).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy import stats

from compare.local.cameras import directions_from_film, film_positions
from compare.pipeline import render_scene
from compare.presets import RenderOptions
from compare.scene import Scene, load_scene

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "scenes"))
from test_scene_library import _small  # noqa: E402


def render_small(name: str, long_side: int = 96, **render):
    """(scene, result): scenes/``name``.toml rendered small, with 16 reference passes (the per-pixel t tests
    need their degrees of freedom) and Whitted at the reference passes' samples."""
    scene = load_scene(ROOT / "scenes" / f"{name}.toml")
    small = _small(scene, long_side, **{"passes": 16, "local_spp": 4, **render})
    return small, render_scene(small, RenderOptions(quality="final"))


def object_pixels(scene: Scene, result, name: str) -> np.ndarray:
    """Pixels whose centre sees object ``name`` first (the object-id layer)."""
    return result.layers["object_id"] == 1 + [o.name for o in scene.objects].index(name)


def floor_points(scene: Scene, floor: str) -> np.ndarray:
    """World point, per pixel, where the ray through the pixel's centre meets the plane of object ``floor``
    (a flat shape), shape (H, W, 3)."""
    cam = scene.camera
    d_cam = directions_from_film(cam, film_positions(cam, 1)[:, :, 0])
    m = cam.world_from_camera
    d = d_cam @ m[:3, :3].T
    mesh = next(o for o in scene.objects if o.name == floor).world_mesh()
    p0 = mesh.positions[mesh.faces[0]]
    n = np.cross(p0[1] - p0[0], p0[2] - p0[0])
    t = ((p0[0] - m[:3, 3]) @ n) / (d @ n)
    return m[:3, 3] + t[..., None] * d


def sphere_of(scene: Scene, name: str) -> tuple[np.ndarray, float]:
    """(centre, radius) of the sphere object ``name``: the unit sphere under its (uniform) transform."""
    m = next(o for o in scene.objects if o.name == name).world_from_object
    return m[:3, 3], float(np.cbrt(abs(np.linalg.det(m[:3, :3]))))


def lamp_centre(scene: Scene) -> np.ndarray:
    """The world position the local model's shadow rays aim at: the scene's one light's centre."""
    (light,) = scene.lights
    if light.object is None:
        return np.asarray(light.position, dtype=np.float64)
    m = next(o for o in scene.objects if o.name == light.object).world_from_object
    return m[:3, 3]


def under_ball(scene: Scene, result, *, floor: str, ball: str) -> np.ndarray:
    """Floor pixels in ``ball``'s shadow: no local sample reaches the lamp, and the segment from the
    pixel centre's floor point to the lamp's centre meets the ball's sphere."""
    q = floor_points(scene, floor)
    c, r = sphere_of(scene, ball)
    to_lamp = lamp_centre(scene) - q
    t = np.clip(((c - q) * to_lamp).sum(-1) / (to_lamp * to_lamp).sum(-1), 0.0, 1.0)
    closest = q + t[..., None] * to_lamp
    through = np.linalg.norm(closest - c, axis=-1) < r
    dark = ~result.layers["local_shadowed"].any(axis=-1)
    return object_pixels(scene, result, floor) & dark & through


def one_sided_bound(count: int, passes: int, alpha: float = 0.05) -> float:
    """Student's t quantile (passes − 1 degrees of freedom) that ``count`` one-sided tests at once exceed
    with probability ``alpha`` (Šidák: each at 1 − (1 − alpha)^(1/count))."""
    return float(stats.t.ppf((1.0 - alpha) ** (1.0 / count), passes - 1))


def above_elsewhere(result, region: np.ndarray, elsewhere: np.ndarray, passes: int) -> np.ndarray:
    """Pixels of ``region`` whose G − W (the indirect component) is, in every channel, above its value on
    every pixel of ``elsewhere``, beyond both regions' noise: the lower confidence bound of each
    ``region`` pixel above the simultaneous upper confidence bound of all of ``elsewhere`` (95 % each)."""
    gap, se = result.layers["gap_indirect"], result.layers["stderr_gap_indirect"]
    hi = (gap[elsewhere] + one_sided_bound(3 * int(elsewhere.sum()), passes) * se[elsewhere]).max(axis=0)
    lo = gap[region] - one_sided_bound(3 * int(region.sum()), passes) * se[region]
    out = np.zeros_like(region)
    out[region] = (lo > hi).all(axis=-1)
    return out
