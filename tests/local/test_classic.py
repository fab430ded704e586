"""The classic mode: the lecture's formula verbatim, k_a·L_a + Σ k_d(l·n)L + k_s(·)ⁿL.

Light values enter as the scene gives them (a point or spot light's intensity, a directional
light's irradiance, the ambient radiance), with no 1/π, no lobe normalisation and no distance
falloff. The hand computations below follow the lecture's slides step by step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local import LocalRenderer

from .helpers import load, quad_scene


def hand_phong(k_a, l_a, k_d, k_s, n_exp, light, point, eye, model):
    """The lecture's f_Phong at one point of the plane z = 0 (normal +z), by hand."""
    n = np.array([0.0, 0.0, 1.0])
    l = np.asarray(light, float) - point
    l = l / math.sqrt(l @ l)  # l̂ toward the light
    v = np.asarray(eye, float) - point
    v = v / math.sqrt(v @ v)  # v̂ toward the eye
    diffuse = k_d * max(l @ n, 0.0) * light_value
    if model == "phong":
        r = 2 * (l @ n) * n - l  # r̂ = 2(l̂·n̂)n̂ − l̂
        spec = k_s * max(r @ v, 0.0) ** n_exp * light_value
    else:
        h = (l + v) / math.sqrt((l + v) @ (l + v))  # ĥ = (l̂ + v̂)/‖l̂ + v̂‖
        spec = k_s * max(n @ h, 0.0) ** n_exp * light_value
    return k_a * l_a + diffuse + spec


light_value = 3.0  # the point light's intensity, used as the lecture's L_light

#: float32 machine epsilon (2⁻²³): the renderer's arithmetic.
EPS32 = float(np.finfo(np.float32).eps)

#: How far a float32 dot product of unit vectors (and the normalisations before it) may round, in ε,
#: on either of two machines' JIT code (FMA or not): see tests/local/test_scalar.py (K_DOT).
K_DOT = 10.0


def lobe_rtol(exponent: float) -> float:
    """Relative tolerance of a float32 shading against a float64 hand computation: the dot products round
    by ≤ K_DOT·ε, and (·)ⁿ multiplies that by n in the specular term (≤ the total): K_DOT·(1 + n)·ε."""
    return K_DOT * (1.0 + exponent) * EPS32


@pytest.mark.parametrize("model", ["phong", "blinn-phong"])
def test_classic_reproduces_the_lecture_formula_on_hand_computed_pixels(mi, model):
    """Eye at (0, 0, 5), light L = 3 at (0, 0, 2), k_a = 0.2 (L_a = 0.5), k_d = 0.6, k_s = 0.3, n = 10.

    Centre pixel (4, 4) sees the origin, where l̂ = v̂ = n̂: 0.2·0.5 + 0.6·1·3 + 0.3·1ⁿ·3 = 2.8.
    Pixel (4, 3) sees (−5/9, 0, 0) (``quad_scene``): l̂ = (5/9, 0, 2)/2.0757, l̂·n̂ = 0.96352; Phong's
    r̂·v̂ = (−25/81 + 10)/(2.0757·5.0308) = 0.92807; the other pixels likewise.
    """
    mat = {"model": model, "k_ambient": 0.2, "k_diffuse": 0.6, "color_diffuse": [1.0, 1.0, 1.0],
           "k_specular": 0.3, "exponent": 10.0}
    lights = [{"type": "point", "position": [0.0, 0.0, 2.0], "intensity": light_value},
              {"type": "ambient", "radiance": 0.5}]
    scene = load(quad_scene(lights, material=mat))
    img = LocalRenderer(scene, mi=mi).render(units="classic")
    assert img.total[4, 4, 0] == pytest.approx(2.8, rel=lobe_rtol(10.0))
    eye = (0.0, 0.0, 5.0)
    for (row, col), x in {(4, 3): (-5 / 9, 0.0), (4, 5): (5 / 9, 0.0), (2, 6): (10 / 9, 10 / 9), (8, 0): (-20 / 9, -20 / 9)}.items():
        expected = hand_phong(0.2, 0.5, 0.6, 0.3, 10.0, (0.0, 0.0, 2.0), np.array([x[0], x[1], 0.0]), eye, model)
        assert img.total[row, col, 0] == pytest.approx(expected, rel=lobe_rtol(10.0)), (row, col)
    if model == "phong":  # the worked numbers of the docstring, printed to 5 decimals: within half a unit of the last
        l = np.array([5 / 9, 0, 2]) / math.hypot(5 / 9, 2)
        assert l[2] == pytest.approx(0.96352, abs=5e-6)
        v = np.array([5 / 9, 0, 5]) / math.hypot(5 / 9, 5)
        assert (2 * l[2] * np.array([0, 0, 1.0]) - l) @ v == pytest.approx(0.92807, abs=5e-6)


def test_classic_has_no_distance_falloff(mi):
    """Moving the light along the normal changes nothing at the pixel below it."""
    values = []
    for h in (1.0, 2.0, 8.0):
        scene = load(quad_scene([{"type": "point", "position": [0.0, 0.0, h], "intensity": 2.0}]))
        values.append(LocalRenderer(scene, mi=mi).render(units="classic").total[4, 4, 0])
    np.testing.assert_allclose(values, 0.8 * 2.0, rtol=lobe_rtol(0.0))  # k_d (l·n) L with l·n = 1 up to rounding


def test_classic_diffuse_is_physical_times_pi(mi):
    """For a directional light (no falloff on either side) classic k_d(l·n)E = π × physical ρ/π·E·cos θ."""
    scene = load(quad_scene([{"type": "directional", "direction": [-0.3, 0.2, -1.0], "irradiance": 1.5}]))
    r = LocalRenderer(scene, mi=mi)
    # the same l·n on both sides; they differ in the diffuse factor (1/π rounded to float32, and at most 4
    # rounded products on each side): 8 half-ulps, 4ε
    np.testing.assert_allclose(r.render(units="classic").total, math.pi * r.render().total, rtol=4 * EPS32)


def test_classic_spot_keeps_its_cone(mi):
    """A spot's value is I·s(θ): the cone stays, the 1/r² goes."""
    light = {"type": "spot", "position": [0.0, 0.0, 3.0], "target": [0.0, 0.0, 0.0], "intensity": 2.0,
             "cutoff_angle": 30.0, "beam_width": 15.0}
    scene = load(quad_scene([light], resolution=(41, 41)))
    img = LocalRenderer(scene, mi=mi).render(units="classic")
    from .helpers import quad_hits

    x, _ = quad_hits(scene)
    to = np.array([0.0, 0.0, 3.0]) - x
    cos_t = to[..., 2] / np.linalg.norm(to, axis=-1)
    expected = 0.8 * cos_t * 2.0 * scene.lights[0].falloff(cos_t)
    strong = scene.lights[0].falloff(cos_t) > 0.05
    np.testing.assert_allclose(img.total[..., 0][strong], expected[strong], rtol=1e-4)
    assert np.all(img.total[..., 0][~strong & (expected == 0)] == 0.0)
