"""Le, local illumination with reflection probes (docs/design.md §6), against Whitted ray tracing and Lv.

Where the probe is exact (a mirror alone under the sky: no parallax, and a convex ball never sees itself) Le
is W to float precision; a lit quad beside the ball makes them differ by far more than precision, and less
the farther it stands (parallax); where the samples see no mirror or glass Le is Lv bit for bit; glass
follows the refraction model of :mod:`compare.probes.render` in closed form.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from compare.local.render import LocalRenderer
from compare.probes import ProbeRenderer, render_probe
from compare.scene import scene_from_dict
from compare.whitted import WhittedRenderer
from tests.rounding import U32
from tests.rounding import gamma32 as _gamma
from tests.whitted.test_closed_forms import RTOL, mirror_facing_quad

SKY = 0.7
BALL = {"name": "ball", "shape": "sphere", "material": "mirror", "segments": 32, "rings": 16}


def _ball_scene(material: dict, *, extra: list | None = None, lights: list | None = None, size=(24, 24)) -> dict:
    return copy.deepcopy({
        "name": "probe",
        "camera": {"origin": [0.0, 0.0, 4.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0], "fov": 40.0,
                   "resolution": list(size)},
        "materials": {"mirror": material, "white": {"k_diffuse": 0.8}},
        "objects": [BALL] + (extra or []),
        "lights": [{"type": "ambient", "radiance": SKY}] + (lights or []),
        "render": {"local_spp": 1},
    })


def _delta_pixels(scene, mi) -> np.ndarray:
    """(H, W) pixels every sample of which sees a mirror or glass object."""
    loc = LocalRenderer(scene, spp=1, mi=mi)
    faces = loc.faces_seen()
    delta = np.array([scene.material_of(o).is_delta for o in scene.objects])
    seen = faces >= 0
    return (seen & delta[loc.vertices.face_object[np.maximum(faces, 0)]]).all(axis=-1)


def test_a_mirror_ball_alone_under_the_sky_is_whitted_to_float_precision(jit):
    r = np.array([0.9, 0.6, 0.3])
    scene = scene_from_dict(_ball_scene({"model": "mirror", "reflectance": r.tolist()}))
    probe = render_probe(scene, 0, size=8, mi=jit)
    assert probe.hidden and (probe.texels == np.float32(SKY)).all()  # the ball does not see itself
    le = ProbeRenderer(scene, spp=1, size=8, mi=jit).render()
    w = WhittedRenderer(scene, spp=1, mi=jit).render()
    ball = _delta_pixels(scene, jit)
    assert 0.2 < ball.mean() < 0.8
    # both are R·L_a rounded once (the probe's bilinear look-up of equal texels is exact, the other terms are
    # exact zeros): each within u·R·L_a of the exact value, so within 2u·R·L_a of each other
    exact = r * np.float64(np.float32(SKY))
    np.testing.assert_allclose(le[ball], np.broadcast_to(exact, le[ball].shape), rtol=_gamma(1), atol=0)
    assert (np.abs(le - w) <= 2 * U32 * exact).all()
    np.testing.assert_array_equal(le[~ball], w[~ball])  # the sky, and the ball's silhouette pixels


def _quad(distance: float) -> dict:
    """A diffuse quad facing the ball from +x at ``distance`` from its centre, subtending the same angle."""
    scale = 1.5 * distance
    return {"name": "quad", "shape": "rectangle", "material": "white",
            "transform": {"scale": scale, "rotate": [{"axis": [0, 1, 0], "angle": -90.0}],
                          "translate": [distance, 0.0, 0.0]}}


def _probe_error(distance: float, mi) -> tuple[float, float, np.ndarray]:
    """(mean |W − Le| / mean W over the ball, the float32 resolution of W there, Le − W) with the quad lit by a
    directional light (radiance ρ/π·E·cos θ wherever it stands)."""
    sun = {"type": "directional", "direction": [1.0, -0.3, 0.0], "irradiance": 3.0}
    scene = scene_from_dict(_ball_scene({"model": "mirror", "reflectance": 0.9}, extra=[_quad(distance)],
                                        lights=[sun]))
    le = ProbeRenderer(scene, spp=1, size=32, mi=mi).render().astype(np.float64)
    w = WhittedRenderer(scene, spp=1, mi=mi).render().astype(np.float64)
    ball = _delta_pixels(scene, mi)
    diff = np.abs(w - le)[ball]
    return float(diff.mean() / w[ball].mean()), float(_gamma(4) * w[ball].max()), (le - w)[ball]


def test_a_lit_quad_near_the_ball_makes_le_differ_from_w_by_its_parallax(jit):
    near, resolution, d_near = _probe_error(1.6, jit)
    far, _, _ = _probe_error(12.0, jit)
    # far beyond float precision: a tenth of the ball's pixels differ by more than 1000× its resolution
    assert (np.abs(d_near).max(axis=-1) > 1000 * resolution).mean() > 0.1
    assert near > 0.02  # the mean error over the ball: 4 % of W here
    # parallax: the ball's radius against the quad's distance; the farther quad's error is much smaller
    assert far < near / 3


def _ball_and_quad_scene():
    sun = {"type": "point", "position": [0.5, 3.0, 3.0], "intensity": 20.0}
    s = _ball_scene({"model": "mirror", "reflectance": 0.8}, extra=[_quad(1.6)], lights=[sun], size=(32, 24))
    s["materials"]["white"] = {"model": "phong", "k_diffuse": 0.6, "k_specular": 0.3, "exponent": 20.0}
    return scene_from_dict(s)


@pytest.mark.parametrize("shading", ["phong", "flat", "gouraud"])
def test_where_the_samples_see_no_mirror_or_glass_le_is_lv_bit_for_bit(jit, shading):
    """In each shading Le is that shading's shadowed local frame (Lv, flat or Gouraud + shadow rays) there."""
    scene = _ball_and_quad_scene()
    for spp in (1, 4):
        le = ProbeRenderer(scene, spp=spp, size=8, mi=jit).render(shading=shading)
        lv = LocalRenderer(scene, spp=spp, mi=jit).render(shading=shading, shadows=True).total
        loc = LocalRenderer(scene, spp=spp, mi=jit)
        faces = loc.faces_seen()
        plain = ((faces < 0) | (loc.vertices.face_object[np.maximum(faces, 0)] == 1)).all(axis=-1)
        assert plain.mean() > 0.3 and lv[plain].any()
        np.testing.assert_array_equal(le[plain], lv[plain])
        assert (le[~plain] > lv[~plain]).any()  # the ball shows its probe


def test_flat_le_gives_each_mirror_triangle_one_colour_and_gouraud_and_phong_do_not(jit):
    """Flat Le looks the probe up once per triangle: pixels whose one sample sees the same face of the ball are
    equal bit for bit; Phong and Gouraud Le vary across a face (the normal, the colours interpolated)."""
    scene = _ball_and_quad_scene()
    renderer = ProbeRenderer(scene, spp=1, size=16, mi=jit)
    faces = LocalRenderer(scene, spp=1, mi=jit).faces_seen()[..., 0]
    ball = (faces >= 0) & (faces < renderer.local.vertices.face_offsets[1])
    frames = {s: renderer.render(shading=s) for s in ("flat", "gouraud", "phong")}
    shared = [f for f in np.unique(faces[ball]) if (faces == f).sum() >= 2]  # faces seen by 2 pixels or more
    assert len(shared) >= 10

    def spread(image):
        return max(float(np.ptp(image[faces == f], axis=0).max()) for f in shared)

    assert spread(frames["flat"]) == 0.0
    assert spread(frames["gouraud"]) > 0 and spread(frames["phong"]) > 0
    assert (frames["flat"][ball] != frames["phong"][ball]).any()


@pytest.mark.parametrize("shading", ["phong", "flat", "gouraud"])
def test_a_mirror_facing_a_diffuse_quad_shows_r_times_its_radiance_in_every_shading(jit, shading):
    """The closed form of the Whitted test (tests/whitted/test_closed_forms.py): the quad's radiance is the same
    everywhere (a directional light, a diffuse surface, nothing in the probe to shadow it), so every point of
    the mirror, vertex, centroid or sample, looks up R times it, and interpolating equal colours keeps it."""
    scene, expected = mirror_facing_quad()
    le = ProbeRenderer(scene, spp=1, size=32, mi=jit).render(shading=shading)
    np.testing.assert_allclose(le, np.broadcast_to(expected, le.shape), rtol=RTOL, atol=0)


def test_a_clear_glass_ball_under_the_sky_is_the_sky_and_a_tinted_one_follows_the_model(jit):
    """Le = L_a·(F + (1 − F)·T²) per sample: L_a exactly where T = 1 (each pixel's F cancels), and the same
    mean Fresnel F̄ = (Le/L_a − T²)/(1 − T²) in every tinted channel, at least F(0) = ((η − 1)/(η + 1))²."""
    t = np.array([1.0, 0.5, 0.25])
    scene = scene_from_dict(_ball_scene({"model": "dielectric", "ior": 1.5, "transmittance": t.tolist()}))
    le = ProbeRenderer(scene, spp=1, size=8, mi=jit).render().astype(np.float64)
    ball = _delta_pixels(scene, jit)
    sky = np.float64(np.float32(SKY))
    assert np.isfinite(le).all() and ball.mean() > 0.2
    # F·L (1 rounding) + fl(1 − F)·T²·L (3) summed (1): γ_4 of L_a
    np.testing.assert_allclose(le[ball][:, 0], sky, rtol=_gamma(4), atol=0)
    f_bar = (le[ball][:, 1:] / sky - t[1:] ** 2) / (1 - t[1:] ** 2)
    tol = _gamma(4) * (1 / (1 - t[1] ** 2) + 1 / (1 - t[2] ** 2))
    assert np.abs(f_bar[:, 0] - f_bar[:, 1]).max() <= tol
    f0 = (0.5 / 2.5) ** 2
    assert f_bar.min() >= f0 * (1 - 1e-3) and f_bar.max() <= 1 and f_bar.max() > 2 * f0  # grazing at the rim


@pytest.mark.parametrize("origin, tir", [([0.0, -3.0, -1.0], True), ([0.0, -0.3, -3.0], False)])
def test_glass_seen_from_inside_reflects_totally_beyond_the_critical_angle_and_is_whitted_below(jit, origin, tir):
    """A glass sheet seen from its glass side under the sky: beyond the critical angle (41.8° for η = 1.5)
    F = 1 and Le = L_a; below it one interface, F·L_a + (1 − F)·T·η²·L_a, exactly as W."""
    s = _ball_scene({"model": "dielectric", "ior": 1.5, "transmittance": 0.8})
    s["objects"] = [{"name": "sheet", "shape": "rectangle", "material": "mirror", "transform": {"scale": 20.0}}]
    s["camera"].update(origin=origin, up=[0.0, 0.0, 1.0])
    scene = scene_from_dict(s)
    le = ProbeRenderer(scene, spp=1, size=8, mi=jit).render().astype(np.float64)
    w = WhittedRenderer(scene, spp=1, mi=jit).render().astype(np.float64)
    sky = np.float64(np.float32(SKY))
    sheet = _delta_pixels(scene, jit)
    assert np.isfinite(le).all() and sheet.mean() > 0.3
    np.testing.assert_allclose(le, w, rtol=_gamma(4), atol=0)
    if tir:
        np.testing.assert_array_equal(le[sheet], sky)
    else:
        assert (le[sheet] > sky).all()  # radiance inside glass: η² times what it sees outside, less the reflection


def test_a_probe_face_is_the_local_renderers_shadowed_frame_from_the_objects_centre(jit):
    """Face +z of a probe is Lv of a 90° camera at the probe's centre looking along +z, the ball hidden: the same
    texel-centre directions (the camera's +x is world +x, its columns and rows run against u and v), shaded by
    the same code; they differ only by the rounding of the two ways of computing the ray directions."""
    s = _ball_scene({"model": "mirror", "reflectance": 0.9}, extra=[_quad(1.6)],
                    lights=[{"type": "point", "position": [0.5, 0.0, 2.0], "intensity": 8.0}])
    scene = scene_from_dict(s)
    n = 16
    probe = render_probe(scene, 0, size=n, mi=jit)
    c = [float(x) for x in probe.centre]
    t = copy.deepcopy(s)
    t["objects"] = t["objects"][1:]
    t["camera"] = {"origin": c, "target": [c[0], c[1], c[2] + 1.0], "up": [0.0, 1.0, 0.0], "fov": 90.0,
                   "fov_axis": "x", "resolution": [n, n]}
    frame = LocalRenderer(scene_from_dict(t), spp=1, mi=jit).render(shadows=True).total[::-1, ::-1]
    assert (frame != np.float32(SKY)).any(axis=-1).mean() > 0.1  # the quad, lit and in shadow, beside the sky
    # Each way rounds a texel's direction by a few float32 roundings (δ ≤ 2γ_8 apart). Where the ray meets the
    # quad (x = 1.6, normal −x) at distance t, that moves the point by t·δ/cos θ_v, and its diffuse radiance
    # ∝ cos θ_l/r² by (2 + 1/cos θ_l)/r per unit of that (r, θ_l: to the light); the shading's own
    # rounding is a few ulps more (γ_16). Where the ray meets nothing both are the sky.
    i = (2 * np.arange(n) + 1) / n - 1
    d = np.stack(np.broadcast_arrays(i[None, :], i[:, None], 1.0), axis=-1)  # face +z: (u, v, 1), row j column i
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    toward = d[..., 0] > 0
    hit_t = np.where(toward, (1.6 - c[0]) / np.where(toward, d[..., 0], 1.0), np.inf)
    point = np.asarray(c) + np.where(toward, hit_t, 0.0)[..., None] * d
    on_quad = toward & (np.abs(point[..., 1]) <= 2.4) & (np.abs(point[..., 2]) <= 2.4)
    to_light = np.array([0.5, 0.0, 2.0]) - point
    r = np.linalg.norm(to_light, axis=-1)
    cos_l = -to_light[..., 0] / r  # the quad's normal is −x
    assert np.all(cos_l[on_quad] > 0) and on_quad.mean() > 0.1
    kappa = np.where(on_quad, hit_t / np.where(on_quad, d[..., 0], 1.0) * (2 + 1 / np.where(on_quad, cos_l, 1.0))
                     / r, 0.0)
    rel = kappa * 2 * _gamma(8) + _gamma(16)
    assert np.all(np.abs(probe.texels[4] - frame) <= rel[..., None] * np.abs(frame))
