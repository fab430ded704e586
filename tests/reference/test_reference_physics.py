"""Closed-form physics through the real pipeline: scene dict → compare.scene → compare.mitsuba.bridge → Mitsuba."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.lobes import directional_albedo
from compare.mitsuba import bsdf as ref_bsdf
from compare.reference import ReferenceRenderer

from .helpers import furnace_scene, inside_sphere_scene, pixel_directions, quad_scene


def image_mean_and_se(passes: np.ndarray, mask: np.ndarray | None = None) -> tuple[float, float]:
    """Mean of the (masked) image over passes, and its standard error from the per-pass means."""
    per_pass = passes[:, mask].reshape(passes.shape[0], -1).mean(axis=1) if mask is not None else \
        passes.reshape(passes.shape[0], -1).mean(axis=1)
    return float(per_pass.mean()), float(per_pass.std(ddof=1) / math.sqrt(per_pass.size))


# --------------------------------------------------------------------------- white furnace


@pytest.mark.parametrize("force_plugin", [False, True], ids=["diffuse", "plugin"])
@pytest.mark.parametrize("two_sided", [False, True], ids=["one-sided", "two-sided"])
def test_white_furnace_diffuse_sphere_renders_the_emitter_radiance(mi, variant_choice, make_scene, force_plugin,
                                                                   two_sided):
    """ρ = 1 sphere under a uniform sky L: every pixel is L (unbounded depth).

    The sphere is faceted (flat shading normals = geometric normals): a convex
    polyhedron under a uniform sky reflects exactly what it receives. (With
    interpolated normals the cosine uses a normal that is not the surface's,
    and a tessellated sphere would not conserve energy exactly.)
    """
    L = 0.5
    scene = make_scene(furnace_scene(two_sided=two_sided, radiance=L, rho_d=1.0))
    res = ReferenceRenderer(scene, variant_choice=variant_choice, force_plugin=force_plugin).render(
        spp=64, passes=8, max_depth=-1, bounces=1)
    on = res.aov.object_id == 1
    assert on.mean() > 0.3
    mean, se = image_mean_and_se(res.global_passes, on)
    assert abs(mean - L) < 4 * se + 1e-4, f"sphere {mean:.6f} ± {se:.1e}, emitter {L}"
    # per pixel: the error is noise, |z| < 6 (t with 7 dof: P(|t| > 6) ≈ 5e-4 per value)
    z = (res.global_ - L)[on] / np.maximum(res.global_stderr[on], 1e-12)
    assert np.mean(np.abs(z) > 6) < 0.01
    assert res.stop_reason == "passes"


@pytest.mark.parametrize("lobe", ["phong", "blinn-phong"])
@pytest.mark.parametrize("tilt", [0.0, 40.0, 70.0])
def test_glossy_furnace_follows_the_lobe_albedo(mi, variant_choice, make_scene, lobe, tilt):
    """A flat plugin quad with ρ_d + ρ_s = 1 under a uniform sky L: L_o = L·(ρ_d + ρ_s·A(θ_v)).

    A plane sees only sky over its hemisphere, so one bounce is exact; A(θ) is
    the directional albedo of the normalised lobe (1 for Phong at θ = 0, less at
    grazing; above 1 near normal incidence for Blinn-Phong's approximate
    (n+8)/(8π)). The expectation is the per-pixel A of the pixel-centre view
    angle (the lobe is broad, n = 5: its albedo varies slowly across a pixel).
    The ρ = 1 furnace holds only for the pure diffuse material; physics says
    the glossy one is darker at grazing — this test checks exactly that.
    """
    L, rho_d, rho_s, n = 0.5, 0.4, 0.6, 5.0
    if lobe == "blinn-phong":
        rho_s = 0.6 / directional_albedo(lobe, n, 0.0) * 0.999  # keep ρ_d + A_max·ρ_s <= 1 for validation
    material = {"model": lobe, "k_diffuse": rho_d, "color_diffuse": [1.0, 1.0, 1.0], "k_specular": rho_s,
                "exponent": n}
    d = quad_scene(material=material, tilt=tilt, lights=[{"type": "ambient", "radiance": L}], resolution=12, fov=5.0)
    scene = make_scene(d)
    res = ReferenceRenderer(scene, variant_choice=variant_choice).render(spp=256, passes=4, bounces=1)
    on = res.aov.object_id == 1
    assert on.all()
    view = -pixel_directions(scene.camera)  # towards the eye
    cos_v = np.clip(np.einsum("hwc,hwc->hw", view, res.aov.normal), -1.0, 1.0)
    table_t = np.radians(np.linspace(0.0, 89.0, 90))
    table_a = np.array([directional_albedo(lobe, n, t) for t in table_t])
    expected = L * (rho_d + rho_s * np.interp(np.arccos(cos_v), table_t, table_a))
    mean, se = image_mean_and_se(res.global_passes)
    target = float(expected.mean())
    assert abs(mean - target) < 5 * se + 2e-4 * target, f"rendered {mean:.5f} ± {se:.1e}, lobe albedo says {target:.5f}"
    if lobe == "phong":
        assert mean <= L * (1 + 4 * se)


# --------------------------------------------------------------------------- the inside of a sphere


@pytest.mark.parametrize("rho", [0.5, 0.8])
def test_closed_sphere_global_over_direct_is_one_over_one_minus_rho(mi, variant_choice, make_scene, rho):
    """Inside a closed diffuse sphere of albedo ρ with a point light at its centre: G / D = 1/(1 − ρ).

    Two points of a sphere exchange light with the constant form factor
    dA'/(4πR²), so every bounce after the first spreads the previous one's
    average radiosity uniformly: G_k − G_{k−1} = ρ^{k−1}·D̄ and G = D + ρ/(1−ρ)·D̄
    (D̄ the area average of the direct radiance). For an exact sphere D is
    uniform and G/D = 1/(1−ρ). The mesh (128 × 64 segments) is inscribed: its
    faces lie up to 1 − cos(π/64) ≈ 1.2e-3 inside the sphere, so D varies by
    ≈ 0.25 % over the surface and the image's ratio by less; that, plus the
    Monte Carlo error (measured, required ≤ 0.3 %), is well inside 1 %.
    """
    scene = make_scene(inside_sphere_scene(rho))
    res = ReferenceRenderer(scene, variant_choice=variant_choice).render(spp=64, passes=8, bounces=4)
    g = res.global_passes.reshape(res.passes, -1).mean(axis=1)
    d = res.direct_passes.reshape(res.passes, -1).mean(axis=1)
    ratio = g.mean() / d.mean()
    per_pass = g / d
    se = per_pass.std(ddof=1) / math.sqrt(per_pass.size)
    expected = 1.0 / (1.0 - rho)
    assert se / expected < 3e-3, f"too noisy to test: {se / expected:.2%}"
    assert abs(ratio / expected - 1) < 0.01, f"G/D = {ratio:.4f} ± {se:.4f}, 1/(1-ρ) = {expected:.4f}"
    # the direct radiance itself: ρ/π · I/R² (I = 1 W/sr, R = 1), the faces being up to 0.12 % closer
    assert d.mean() == pytest.approx(rho / math.pi, rel=5e-3)


@pytest.mark.parametrize("rho", [0.5, 0.8])
def test_closed_sphere_bounce_increments_fall_as_rho_to_the_k(mi, variant_choice, make_scene, rho):
    """(G_k − G_{k−1}) / D = ρ^{k−1} for k = 2..4 (same sphere; increments from the per-pass differences)."""
    scene = make_scene(inside_sphere_scene(rho))
    res = ReferenceRenderer(scene, variant_choice=variant_choice).render(spp=64, passes=8, bounces=4)
    d_mean, _ = image_mean_and_se(res.direct_passes)
    for k in (2, 3, 4):
        inc = res.bounce_passes[k - 1] - res.bounce_passes[k - 2]
        mean, se = image_mean_and_se(inc)
        expected = rho ** (k - 1) * d_mean
        assert abs(mean - expected) < 5 * se + 0.01 * expected, (
            f"bounce {k}: {mean:.5f} ± {se:.1e}, ρ^{k - 1}·D = {expected:.5f}")
    # and G_k is cumulative: each image at least the previous one, on average
    means = [res.bounce(k)[0].mean() for k in range(1, 5)] + [res.global_.mean()]
    assert all(a < b for a, b in zip(means, means[1:]))


# --------------------------------------------------------------------------- direct light, closed form


@pytest.mark.parametrize("lobe", ["phong", "blinn-phong"])
def test_direct_image_of_a_quad_matches_the_brdf_closed_form(mi, variant_choice, make_scene, lobe):
    """A glossy quad under a point light: D = I·cos θ_l/r² · f(ω_v, ω_l), averaged over each pixel's square.

    Mitsuba's box filter makes a pixel the mean over its square; the closed
    form (:func:`compare.mitsuba.bsdf.brdf_cos`) is averaged over 8×8
    sub-pixel rays intersected with the plane, so what is left is Monte Carlo
    noise, checked per pixel with the standard-error map.
    """
    rho_d, rho_s, n, intensity, tilt = 0.5, 0.4, 8.0, 10.0, 20.0
    material = {"model": lobe, "k_diffuse": rho_d, "color_diffuse": [1.0, 1.0, 1.0], "k_specular": rho_s,
                "exponent": n}
    light = np.array([0.6, 0.3, 2.0])
    d = quad_scene(material=material, tilt=tilt, resolution=16, fov=20.0,
                   lights=[{"type": "point", "position": light.tolist(), "intensity": intensity}])
    scene = make_scene(d)
    res = ReferenceRenderer(scene, variant_choice=variant_choice).render(spp=16, passes=16, bounces=1)
    assert (res.aov.object_id == 1).all()
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    normal = np.array([math.sin(math.radians(tilt)), 0.0, math.cos(math.radians(tilt))])  # +z turned about y
    # the mesh normal rounded to float32, interpolated and renormalised by Mitsuba: ≤ 8 half-ulps per component
    np.testing.assert_allclose(res.aov.normal, np.broadcast_to(normal, res.aov.normal.shape),
                               atol=4 * float(np.finfo(np.float32).eps))
    t_axis = np.array([0.0, 1.0, 0.0])
    b_axis = np.cross(normal, t_axis)
    local = lambda v: np.stack([v @ t_axis, v @ b_axis, v @ normal], -1)  # noqa: E731  (normal = +z)
    expected = np.zeros(res.direct.shape)
    sub = (np.arange(8) + 0.5) / 8
    for ox in sub:
        for oy in sub:
            dirs = pixel_directions(scene.camera, (ox, oy))
            p = eye + dirs * (-(eye @ normal) / (dirs @ normal))[..., None]  # the plane n·x = 0
            to_light = light - p
            r2 = np.sum(to_light**2, axis=-1)
            wl = to_light / np.sqrt(r2)[..., None]
            f_cos = ref_bsdf.brdf_cos(lobe, [rho_d] * 3, [rho_s] * 3, n, local(-dirs), local(wl))
            expected += intensity / r2[..., None] * f_cos / 64
    mean, se = image_mean_and_se(res.direct_passes)
    assert abs(mean / expected.mean() - 1) < 5 * se / expected.mean() + 1e-3
    # per pixel, the error is noise (t with 15 dof: P(|t| > 5) ≈ 2e-4 per value)
    z = (res.direct - expected) / np.maximum(res.direct_stderr, 1e-12)
    assert np.mean(np.abs(z) > 5) < 0.01, np.sort(np.abs(z).ravel())[-10:]


@pytest.mark.slow
def test_closed_sphere_high_albedo(mi, variant_choice, make_scene):
    """ρ = 0.9: G/D = 10 within 1 %, with 8× the samples of the default test (long paths, Russian roulette)."""
    scene = make_scene(inside_sphere_scene(0.9))
    res = ReferenceRenderer(scene, variant_choice=variant_choice).render(spp=256, passes=16, bounces=4)
    g = res.global_passes.reshape(res.passes, -1).mean(axis=1)
    d = res.direct_passes.reshape(res.passes, -1).mean(axis=1)
    per_pass = g / d
    se = per_pass.std(ddof=1) / math.sqrt(per_pass.size)
    assert se / 10 < 3e-3
    assert abs(g.mean() / d.mean() / 10 - 1) < 0.01
