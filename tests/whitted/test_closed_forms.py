"""Whitted ray tracing against closed forms: a mirror's reflected image, a glass slab's transmittance, total
internal reflection (docs/design.md §6).

Every expected value is computed here in float64 from the scene's numbers and the camera formula of
docs/design.md §2 (each pixel's centre ray, one stratified sample per pixel); W is float32 arithmetic along
at most a few dozen roundings per path, hence the tolerances of a few dozen float32 ε.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local.cameras import directions_from_film, film_positions
from compare.scene import scene_from_dict
from compare.whitted import WhittedRenderer

EPS32 = float(np.finfo(np.float32).eps)
#: W's roundings: a path of a few specular vertices, each a reflection or refraction (~10 operations),
#: then a shading of ~20: 64 ε is a bound, not a fit.
RTOL = 64 * EPS32


def pixel_directions(scene) -> np.ndarray:
    """World-space unit direction of every pixel centre's ray (H, W, 3), float64."""
    cam = scene.camera
    d_cam = directions_from_film(cam, film_positions(cam, 1)[:, :, 0, :])
    d = d_cam @ cam.world_from_camera[:3, :3].T
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def fresnel(cos_i: np.ndarray, eta: float) -> np.ndarray:
    """Unpolarised Fresnel reflectance of light arriving at cos θ_i from the side of index 1 into index ``eta``
    (float64, textbook form; 1 beyond the critical angle)."""
    sin_t2 = (1.0 - cos_i ** 2) / eta ** 2
    tir = sin_t2 >= 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin_t2))
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return np.where(tir, 1.0, 0.5 * (rs ** 2 + rp ** 2))


#: the mirror's reflectance and the quad's ρ of the mirror-and-quad scenes
REFLECTANCE, RHO = (0.9, 0.6, 0.3), 0.8


def _mirror_and_quad(light: dict) -> dict:
    """A mirror in x = 0 facing +x, the camera between it and a white diffuse quad in x = 3 facing −x; every
    pixel sees the mirror (|tan| ≤ tan 20° < 1/1.5), which shows the quad."""
    return {
        "name": "mirror",
        "camera": {"origin": [1.5, 0.0, 0.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "resolution": [24, 18]},
        "materials": {"mirror": {"model": "mirror", "reflectance": list(REFLECTANCE)},
                      "white": {"k_diffuse": RHO, "color_diffuse": [1.0, 1.0, 1.0]}},
        "objects": [
            {"name": "mirror", "shape": "rectangle", "material": "mirror",
             "transform": {"rotate": [{"axis": [0, 1, 0], "angle": 90.0}]}},
            {"name": "quad", "shape": "rectangle", "material": "white",
             "transform": {"scale": 2.5, "rotate": [{"axis": [0, 1, 0], "angle": -90.0}], "translate": [3.0, 0, 0]}},
        ],
        "lights": [light],
        "render": {"local_spp": 1},
    }


def mirror_facing_quad():
    """(scene, expected radiance) of :func:`_mirror_and_quad` under a directional light along (1, 0, −1)/√2: it
    lights the quad at cos θ = 1/√2 (the mirror's shadow falls on z < −2, outside what the mirror shows), so the
    quad's radiance is ρ/π·E/√2 everywhere the mirror shows it, and the mirror shows R times that."""
    e = 5.0
    scene = scene_from_dict(_mirror_and_quad({"type": "directional", "direction": [1.0, 0.0, -1.0], "irradiance": e}))
    return scene, np.asarray(REFLECTANCE) * RHO / math.pi * e / math.sqrt(2.0)


def test_a_mirror_shows_the_diffuse_quad_it_faces_times_its_reflectance(jit):
    scene, expected = mirror_facing_quad()
    w = WhittedRenderer(scene, spp=1, mi=jit).render()
    # every pixel sees the mirror, which shows the quad: W is that constant
    np.testing.assert_allclose(w, np.broadcast_to(expected, w.shape), rtol=RTOL, atol=0)
    # and a one-sided mirror seen from behind is black (Mitsuba's conductor)
    back = scene_from_dict({**scene.raw, "camera": {**scene.raw["camera"], "origin": [-1.5, 0.0, 0.0]}})
    assert not WhittedRenderer(back, spp=1, mi=jit).render().any()


def test_flat_w_shows_r_times_the_flat_colour_of_the_quads_triangle_each_reflected_ray_meets(jit):
    """Flat W under a point light: the quad's two triangles each have one colour, ρ/π·I·cos θ_c/r_c² at the
    centroid c (a diffuse colour, whatever the viewer), so each pixel shows R times the colour of the triangle its
    mirrored centre ray meets (the mirror is one plane: its face normal is its shading normal), while Phong W
    varies across each triangle."""
    intensity, light = 6.0, np.array([2.0, 0.5, 1.5])  # between mirror and quad: nothing shadows the quad
    scene = scene_from_dict(_mirror_and_quad({"type": "point", "position": light.tolist(), "intensity": intensity}))
    w_flat = WhittedRenderer(scene, spp=1, mi=jit).render(shading="flat").astype(np.float64)
    w = WhittedRenderer(scene, spp=1, mi=jit).render().astype(np.float64)
    d = pixel_directions(scene)
    m = scene.camera.origin + (-scene.camera.origin[0] / d[..., :1]) * d  # on the mirror, x = 0
    r = d * np.array([-1.0, 1.0, 1.0])  # mirrored about its normal (1, 0, 0)
    q = m + ((3.0 - m[..., :1]) / r[..., :1]) * r  # on the quad, x = 3
    quad = next(o for o in scene.objects if o.name == "quad").world_mesh()
    expected = np.full(d.shape, np.nan)
    for tri in quad.faces:
        a, b, c = quad.positions[tri]
        # barycentrics in the plane x = 3 (y, z), and the triangle's flat colour at its centroid
        t = np.linalg.solve(np.stack([(b - a)[1:], (c - a)[1:]], -1), (q - a)[..., 1:, None])[..., 0]
        lam = np.stack([1.0 - t[..., 0] - t[..., 1], t[..., 0], t[..., 1]], -1)
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n)
        to = light - (a + b + c) / 3.0
        colour = RHO / math.pi * intensity * (n @ to) / np.linalg.norm(to) ** 3
        expected[lam.min(axis=-1) > RTOL] = np.asarray(REFLECTANCE) * colour  # clear of the diagonal's rounding
    inside = ~np.isnan(expected[..., 0])
    assert inside.mean() > 0.9 and len(np.unique(expected[inside][:, 0])) == 2
    np.testing.assert_allclose(w_flat[inside], expected[inside], rtol=RTOL, atol=0)
    assert np.ptp(w[inside][:, 0]) > 100 * RTOL * w[inside][:, 0].max()  # Phong W is not flat


def _slab(depth_camera: float = 6.0) -> dict:
    return {
        "name": "slab",
        "camera": {"origin": [0.0, 0.0, depth_camera], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": 10.0, "resolution": [12, 8]},
        "materials": {"glass": {"model": "dielectric", "ior": 1.5},
                      "lamp": {"k_diffuse": 0.0, "emission": [2.0, 1.0, 0.5]}},
        "objects": [
            # a slab 0.2 thick across the view, and an emitter behind it facing the camera
            {"name": "slab", "shape": "cube", "material": "glass", "transform": {"scale": [3.0, 3.0, 0.1]}},
            {"name": "lamp", "shape": "rectangle", "material": "lamp",
             "transform": {"scale": 10.0, "translate": [0.0, 0.0, -2.0]}},
        ],
        "lights": [],
        "render": {"local_spp": 1},
    }


@pytest.mark.parametrize("depth", [2, 8])
def test_a_glass_slab_transmits_one_minus_f_squared_and_its_internal_reflections_to_the_depth(jit, depth):
    # depth 2: the two crossings only, (1 − F)² (no internal reflection); depth 8: the paths of 2 + 2k ≤ 8
    # specular vertices, (1 − F)²·(1 + F² + F⁴ + F⁶). The radiance factors 1/η² in and η² out cancel.
    scene = scene_from_dict(_slab())
    w = WhittedRenderer(scene, spp=1, depth=depth, mi=jit).render()
    cos_i = np.abs(pixel_directions(scene)[..., 2])  # the slab's faces are z = ±0.1
    f = fresnel(cos_i, 1.5)
    series = sum(f ** (2 * k) for k in range((depth - 2) // 2 + 1))
    expected = (1.0 - f)[..., None] ** 2 * series[..., None] * np.array([2.0, 1.0, 0.5])
    np.testing.assert_allclose(w, expected, rtol=RTOL, atol=0)
    # at normal incidence F = ((η − 1)/(η + 1))² = 0.04: the slab's rays are within 5° of it
    assert np.allclose(f, 0.04, rtol=0.01)


def test_total_internal_reflection_beyond_the_critical_angle(jit):
    # the camera inside a wide glass block 4 thick looks up at its top face at 30°…60° from the normal; above
    # the face an emitter L_e; nothing else emits. Below the critical angle asin(1/η) = 41.8° each path out of
    # the top face carries (1 − F)·η² (the radiance out of glass grows by η²) after 2k internal reflections,
    # F^{2k}; beyond it every ray is reflected back and forth (the bottom face too) and never reaches the lamp.
    eta, le = 1.5, 3.0
    scene = scene_from_dict({
        "name": "tir",
        "camera": {"origin": [0.0, 0.0, 0.0], "target": [0.0, 1.0, 1.0], "up": [0.0, 1.0, -1.0], "fov": 30.0,
                   "fov_axis": "y", "resolution": [6, 40]},
        "materials": {"glass": {"model": "dielectric", "ior": eta},
                      "lamp": {"k_diffuse": 0.0, "emission": le}},
        "objects": [
            {"name": "block", "shape": "cube", "material": "glass", "transform": {"scale": [60.0, 2.0, 60.0]}},
            {"name": "lamp", "shape": "rectangle", "material": "lamp",
             "transform": {"scale": 60.0, "rotate": [{"axis": [1, 0, 0], "angle": 90.0}],
                           "translate": [0.0, 2.5, 0.0]}},
        ],
        "lights": [],
        "render": {"local_spp": 1},
    })
    depth = 8
    w = WhittedRenderer(scene, spp=1, depth=depth, mi=jit).render()[..., 0]
    cos_t = pixel_directions(scene)[..., 1]  # against the top face's normal, inside
    theta = np.degrees(np.arccos(cos_t))
    critical = math.degrees(math.asin(1.0 / eta))
    # F of the inside → outside crossing is that of the outside ray at the refracted angle (reciprocity)
    sin_out = np.minimum(1.0, eta * np.sqrt(1.0 - cos_t ** 2))
    f = np.where(theta < critical, fresnel(np.sqrt(1.0 - sin_out ** 2), eta), 1.0)
    series = sum(f ** (2 * k) for k in range((depth - 1) // 2 + 1))
    expected = (1.0 - f) * eta ** 2 * le * series
    far = np.abs(theta - critical) > 0.5  # F is steep at the critical angle: rounding there is not a test
    assert (theta[far] > critical).sum() >= 20 and (theta[far] < critical).sum() >= 20
    np.testing.assert_allclose(w[far], expected[far], rtol=RTOL, atol=0)
    assert not w[theta > critical + 0.5].any()  # total internal reflection: exactly nothing
