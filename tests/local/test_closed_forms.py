"""Closed-form physics of the local model (physical units), within 1e-4 relative.

Every expected value is computed here from the formula it tests (docs/design.md §1),
from hit points found analytically (``helpers.quad_hits``), never from the
renderer's own intermediate results.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local import LocalRenderer
from compare.local.lights import LocalLight
from compare.local.shading import MaterialTable, Shader
from compare.scene import lobe_albedo_max

from .helpers import lambert, load, quad_hits, quad_scene, sphere_scene, unit

RTOL = 1e-4


def assert_close(actual, expected, rtol=RTOL, atol=0.0, what=""):
    actual, expected = np.asarray(actual, np.float64), np.asarray(expected, np.float64)
    err = np.abs(actual - expected)
    bad = err > rtol * np.abs(expected) + atol
    if bad.any():
        i = np.unravel_index(np.argmax(err - rtol * np.abs(expected)), err.shape)
        raise AssertionError(f"{what}: {int(bad.sum())} values off; worst at {i}: got {actual[i]:.7g}, "
                             f"expected {expected[i]:.7g} (rtol {rtol})")


@pytest.mark.parametrize("theta_deg", [0.0, 30.0, 60.0, 85.0])
def test_diffuse_lambert_cosine_law(mi, theta_deg):
    """L = ρ/π·E·cos θ for a directional light at θ from the normal, on every pixel."""
    t = math.radians(theta_deg)
    e, rho = 2.0, 0.8
    scene = load(quad_scene([{"type": "directional", "direction": [-math.sin(t), 0.0, -math.cos(t)], "irradiance": e}]))
    img = LocalRenderer(scene, mi=mi).render()
    expected = lambert(rho, e, math.cos(t))
    assert_close(img.diffuse, np.full(img.diffuse.shape, expected), what=f"theta={theta_deg}")
    assert_close(img.total, img.diffuse, what="total = diffuse")


@pytest.mark.parametrize("height", [1.0, 2.0, 4.0])
def test_diffuse_inverse_square_law(mi, height):
    """A point light of intensity I at height h: L = ρ/π·I·cos θ/r² per pixel; at the foot, L·h² = ρ/π·I."""
    intensity, rho = 5.0, 0.8
    scene = load(quad_scene([{"type": "point", "position": [0.0, 0.0, height], "intensity": intensity}]))
    img = LocalRenderer(scene, mi=mi).render()
    x, _ = quad_hits(scene)
    to = np.array([0.0, 0.0, height]) - x
    r = np.linalg.norm(to, axis=-1)
    expected = lambert(rho, intensity / r**2, to[..., 2] / r)
    assert_close(img.total[..., 0], expected, what=f"h={height}")
    centre = img.total[4, 4, 0]  # the pixel centre straight below the light
    assert centre * height**2 == pytest.approx(rho / math.pi * intensity, rel=RTOL)


def test_spot_falloff_profile_across_its_ramp(mi):
    """A spot light pointing at the quad: L = ρ/π·I·s(θ)·cos θ_i/r², s being Mitsuba's profile."""
    intensity, rho, height = 10.0, 0.8, 3.0
    light = {"type": "spot", "position": [0.0, 0.0, height], "target": [0.0, 0.0, 0.0], "intensity": intensity,
             "cutoff_angle": 30.0, "beam_width": 15.0}
    scene = load(quad_scene([light], resolution=(41, 41)))
    img = LocalRenderer(scene, mi=mi).render()
    x, _ = quad_hits(scene)
    to = np.array([0.0, 0.0, height]) - x
    r = np.linalg.norm(to, axis=-1)
    cos_axis = to[..., 2] / r  # angle from the spot's axis (0, 0, −1) = angle of incidence here
    profile = scene.lights[0].falloff(cos_axis)
    expected = lambert(rho, intensity * profile / r**2, cos_axis)
    theta = np.degrees(np.arccos(cos_axis))
    ramp = (theta > 15.0) & (theta < 30.0)
    assert ramp.sum() > 100, "the image must sample the ramp"
    assert 0.0 < profile[ramp].min() < 0.1 and 0.9 < profile[ramp].max() < 1.0
    # relative where the profile is not vanishing; near θ = cutoff float32 acos limits the absolute error
    strong = ramp & (profile > 0.05)
    assert_close(img.total[..., 0][strong], expected[strong], what="ramp")
    assert_close(img.total[..., 0][theta < 15.0], expected[theta < 15.0], what="beam")
    assert np.abs(img.total[..., 0] - expected).max() <= 1e-4 * expected.max()
    assert np.all(img.total[..., 0][theta > 30.0 + 1e-3] == 0.0)


@pytest.mark.parametrize("model,k_s,norm", [("phong", 1.0, lambda n: (n + 2) / (2 * math.pi)),
                                            ("blinn-phong", 0.9, lambda n: (n + 8) / (8 * math.pi))])
def test_specular_peak_in_mirror_direction(mi, model, k_s, norm):
    """The specular lobe peaks where the eye sees the light's mirror image; there (r·v = 1, n·h = 1)
    L = ρ_s·norm(n)·I·cos θ_i/r²; elsewhere it follows the lobe formula pixel by pixel.

    Light at (8/9, 0, 3), eye at (0, 0, 5): the mirror point on z = 0 is (5/9, 0, 0), the centre of
    pixel (4, 5) (see ``quad_scene``).
    """
    n_exp, intensity = 50.0, 4.0
    mat = {"model": model, "k_diffuse": 0.0, "k_specular": k_s, "color_specular": [1.0, 1.0, 1.0], "exponent": n_exp}
    lpos = np.array([8.0 / 9.0, 0.0, 3.0])
    scene = load(quad_scene([{"type": "point", "position": list(lpos), "intensity": intensity}], material=mat))
    img = LocalRenderer(scene, mi=mi).render()
    spec = img.specular[..., 0]
    assert np.unravel_index(np.argmax(spec), spec.shape) == (4, 5)
    x, v = quad_hits(scene)
    to = lpos - x
    r = np.linalg.norm(to, axis=-1)
    l = to / r[..., None]
    nrm = np.array([0.0, 0.0, 1.0])
    cos_i = l[..., 2]
    if model == "phong":
        refl = 2 * cos_i[..., None] * nrm - l
        factor = np.maximum((refl * v).sum(-1), 0.0) ** n_exp
    else:
        h = unit(l + v)
        factor = np.maximum(h[..., 2], 0.0) ** n_exp
    expected = k_s * norm(n_exp) * factor * intensity * cos_i / r**2
    assert factor[4, 5] == pytest.approx(1.0, abs=1e-12)  # float64 here: (1 − few ε₆₄)ⁿ, n·4ε₆₄ ≈ 4e-14 at most
    assert spec[4, 5] == pytest.approx(expected[4, 5], rel=RTOL)
    visible = expected > 1e-3 * expected.max()
    assert_close(spec[visible], expected[visible], rtol=5e-4 * n_exp / 50.0, what="lobe")  # (·)ⁿ amplifies float32 rounding n-fold
    assert np.all(img.diffuse == 0.0)


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("model", ["phong", "blinn-phong"])
def test_light_behind_surface_contributes_nothing(mi, shading, model):
    """A light below the quad's plane adds neither diffuse nor specular light (Blinn-Phong's
    n·h would still be positive for a grazing light from behind)."""
    mat = {"model": model, "k_diffuse": 0.5, "k_specular": 0.4, "exponent": 8.0}
    lights = [{"type": "point", "position": [0.3, 0.0, -0.05], "intensity": 50.0},
              {"type": "directional", "direction": [-1.0, 0.0, 0.02], "irradiance": 3.0}]
    scene = load(quad_scene(lights, material=mat, resolution=(12, 10)))
    img = LocalRenderer(scene, mi=mi).render(shading=shading)
    assert np.all(img.diffuse == 0.0) and np.all(img.specular == 0.0) and np.all(img.total == 0.0)


def _shader_albedo(mi, material: dict, theta_i: float, n_theta: int = 512, n_phi: int = 512) -> np.ndarray:
    """Directional albedo ∫ f·cos θ_o dω_o of the local model's shader (physical units), per channel.

    Each view direction ω_o is a separate shaded point p = −ω_o (unit distance from the eye, so
    v = ω_o), all with normal +z, under a directional light from ω_i of irradiance 1:
    L_o = f·cos θ_i, integrated with Gauss-Legendre in cos θ_o and midpoints in φ.
    """
    scene = load(quad_scene([{"type": "ambient", "radiance": 0.0}], material=material))
    table = MaterialTable.from_scene(scene)
    wi = np.array([math.sin(theta_i), 0.0, math.cos(theta_i)])
    light = LocalLight(0, "sun", "directional", np.ones(3), direction=-wi)
    shader = Shader(mi, table, (light,), np.zeros(3), "physical")
    mu, w_mu = np.polynomial.legendre.leggauss(n_theta)
    mu, w_mu = 0.5 * (mu + 1.0), 0.5 * w_mu  # cos θ_o in (0, 1)
    phi = 2 * math.pi * (np.arange(n_phi) + 0.5) / n_phi
    s = np.sqrt(1.0 - mu**2)
    wo = np.stack(np.broadcast_arrays(s[:, None] * np.cos(phi), s[:, None] * np.sin(phi), mu[:, None]), -1).reshape(-1, 3)
    count = wo.shape[0]
    xp = shader.xp  # the arrays of the session's variant (Dr.Jit or NumPy)
    out = shader.shade(xp.vectors(-wo), xp.vectors(np.tile([0.0, 0.0, 1.0], (count, 1))), xp.uints(np.zeros(count)),
                       xp.trues(count), per_light=False)
    lo = xp.to_numpy(out.diffuse[0] + out.specular[0], count).astype(np.float64)
    weights = (w_mu[:, None] * np.full(n_phi, 2 * math.pi / n_phi)).reshape(-1)
    return (lo * (mu.repeat(n_phi))[:, None] * weights[:, None]).sum(0) / max(math.cos(theta_i), 1e-300)


def test_energy_phong_albedo_at_normal_incidence(mi):
    """Phong's (n+2)/(2π) normalisation: the shader reflects exactly ρ_d + ρ_s at normal incidence."""
    mat = {"model": "phong", "k_diffuse": 0.3, "color_diffuse": [1.0, 0.5, 0.0], "k_specular": 0.6, "exponent": 20.0}
    a = _shader_albedo(mi, mat, 0.0)
    np.testing.assert_allclose(a, 0.3 * np.array([1.0, 0.5, 0.0]) + 0.6, rtol=1e-3, atol=1e-4)


@pytest.mark.parametrize("model,k_s", [("phong", 0.7), ("blinn-phong", 0.65)])
@pytest.mark.parametrize("theta_deg", [10.0, 45.0, 75.0])
def test_energy_shader_never_reflects_more_than_the_model_allows(mi, model, k_s, theta_deg):
    """Directional albedo ≤ ρ_d + A_max(n)·ρ_s ≤ 1 at every incidence (A_max from scene.lobe_albedo_max)."""
    n_exp, k_d = 10.0, 0.25
    mat = {"model": model, "k_diffuse": k_d, "k_specular": k_s, "exponent": n_exp}
    a = _shader_albedo(mi, mat, math.radians(theta_deg))
    bound = k_d + lobe_albedo_max(model, n_exp) * k_s
    assert bound <= 1.0 + 1e-4
    assert np.all(a <= bound * (1 + 1e-3)), f"albedo {a} above the bound {bound}"
    assert np.all(a > k_d), "the specular lobe must reflect something"


def test_energy_no_pixel_brighter_than_the_model_allows(mi):
    """Sphere under a point light: no pixel above max f × max E = (ρ_d/π + ρ_s(n+2)/(2π))·I/(|x_L| − 1)²."""
    n_exp, k_d, k_s, intensity = 30.0, 0.4, 0.5, 6.0
    mat = {"model": "phong", "k_diffuse": k_d, "k_specular": k_s, "exponent": n_exp}
    lpos = np.array([0.8, 1.2, 2.5])
    scene = load(sphere_scene([{"type": "point", "position": list(lpos), "intensity": intensity}], material=mat))
    bound = (k_d / math.pi + k_s * (n_exp + 2) / (2 * math.pi)) * intensity / (np.linalg.norm(lpos) - 1.0) ** 2
    for shading in ("flat", "gouraud", "phong"):
        img = LocalRenderer(scene, mi=mi).render(shading=shading)
        assert img.total.max() <= bound, f"{shading}: {img.total.max()} > {bound}"
        assert img.total.max() > 0.2 * bound
        assert np.all(img.total >= 0.0) and np.all(np.isfinite(img.total))
