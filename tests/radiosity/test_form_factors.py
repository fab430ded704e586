"""Form factors: Howell's closed forms within the Monte Carlo error, converging; reciprocity and closure.

The expected values are Howell's configuration factors (``helpers``), from
their formulas. The Monte Carlo error of an estimate is its standard error
from the rays themselves (``helpers.standard_error``); a tolerance of 4σ
(two-sided p ≈ 6e-5 for a normal estimate of some 10⁴–10⁵ rays).
"""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from compare.radiosity.formfactors import pairing, reciprocal
from tests.rounding import gamma

from .helpers import (
    closed_sphere_scene,
    coaxial_discs,
    discs_scene,
    load,
    object_form_factor,
    perpendicular_rectangles,
    perpendicular_scene,
    standard_error,
    trace,
)

K_SIGMA = 4.0


def polygon_disc_bounds(r1: float, r2: float, h: float, segments: int) -> tuple[float, float]:
    """Bounds on F between the inscribed regular polygons (the tessellated discs) of two coaxial discs.

    The exchange area A₁F₁₂ = ∫∫ cos θ₁ cos θ₂ /(π r²) dA₁ dA₂ grows with either surface (its integrand
    is positive), and each polygon lies between the discs of radius r·cos(π/S) and r: A₁F₁₂ of the polygons
    lies between those of the two pairs of discs; divided by the polygon's area, F does.
    """
    c = math.cos(math.pi / segments)
    polygon_area = 0.5 * segments * r1**2 * math.sin(2 * math.pi / segments)
    inner = math.pi * (r1 * c) ** 2 * coaxial_discs(r1 * c, r2 * c, h)
    outer = math.pi * r1**2 * coaxial_discs(r1, r2, h)
    return inner / polygon_area, outer / polygon_area


@pytest.mark.parametrize("r1, r2, h", [(1.0, 0.8, 1.0), (0.5, 1.0, 0.4)])
def test_coaxial_discs_match_howell_within_the_monte_carlo_error(mi, r1, r2, h):
    segments, rays = 128, 1024
    scene = load(discs_scene(r1, r2, h, segments))
    patches, raw = trace(mi, scene, rays=rays, seed=3)
    for src, dst, (a, b) in ((0, 1, (r1, r2)), (1, 0, (r2, r1))):
        lo, hi = polygon_disc_bounds(a, b, h, segments)
        f, w, f_i = object_form_factor(patches, raw.hits, src, dst)
        sigma = standard_error(w, f_i, rays)
        assert lo - K_SIGMA * sigma <= f <= hi + K_SIGMA * sigma, \
            f"F{src + 1}{dst + 1} = {f:.5f}, Howell (tessellated) in [{lo:.5f}, {hi:.5f}], sigma {sigma:.2e}"


def test_perpendicular_rectangles_match_howell_within_the_monte_carlo_error(mi):
    w, h, length, rays = 1.0, 2.0, 1.0, 1024
    scene = load(perpendicular_scene(w, h, length))
    patches, raw = trace(mi, scene, 0.5, rays=rays, seed=5)
    exact = {(0, 1): perpendicular_rectangles(w, h, length), (1, 0): perpendicular_rectangles(h, w, length)}
    for (src, dst), expected in exact.items():
        f, wt, f_i = object_form_factor(patches, raw.hits, src, dst)
        sigma = standard_error(wt, f_i, rays)
        assert abs(f - expected) <= K_SIGMA * sigma, \
            f"F{src + 1}{dst + 1} = {f:.5f}, Howell {expected:.5f}, σ {sigma:.2e}"


def test_form_factor_estimates_converge_as_rays_grow(mi):
    """The RMS error over seeds falls by more than half from 16 to 1024 rays (1/√N predicts 8×)."""
    w, h, length = 1.0, 2.0, 1.0
    expected = perpendicular_rectangles(w, h, length)
    scene = load(perpendicular_scene(w, h, length))
    rms = {}
    for rays in (16, 1024):
        errors = []
        for seed in range(4):
            patches, raw = trace(mi, scene, 1.0, rays=rays, seed=seed)
            errors.append(object_form_factor(patches, raw.hits, 0, 1)[0] - expected)
        rms[rays] = math.sqrt(np.mean(np.square(errors)))
    assert rms[1024] < 0.5 * rms[16], rms


def test_the_rays_estimates_are_reciprocal_within_their_error(mi):
    """A₁F̂₁₂ and A₂F̂₂₁ are independent estimates of the same exchange area."""
    rays = 256
    scene = load(perpendicular_scene(1.0, 2.0, 1.0))
    patches, raw = trace(mi, scene, 0.5, rays=rays, seed=11)
    a = np.bincount(patches.element_object, weights=patches.element_area)
    f12, w12, fi12 = object_form_factor(patches, raw.hits, 0, 1)
    f21, w21, fi21 = object_form_factor(patches, raw.hits, 1, 0)
    sigma = math.hypot(a[0] * standard_error(w12, fi12, rays), a[1] * standard_error(w21, fi21, rays))
    assert abs(a[0] * f12 - a[1] * f21) <= K_SIGMA * sigma


@pytest.mark.parametrize("which", ["discs", "perpendicular", "closed-sphere"])
def test_the_form_factors_are_exactly_reciprocal_and_closed(mi, which):
    """A_i F_ij = A_j F_ji and Σ_j F_ij + sky_i + back_i = 1 to float64 rounding, whatever the rays."""
    d = {"discs": discs_scene(1.0, 0.8, 1.0, 32), "perpendicular": perpendicular_scene(1.0, 2.0, 1.0),
         "closed-sphere": closed_sphere_scene()}[which]
    patches, raw = trace(mi, load(d), 0.6, rays=64, seed=1)
    ff = reciprocal(raw, patches.element_area)
    area = patches.element_area * raw.exposed
    g = ff.matrix.multiply(area[:, None]).tocsr()
    scale = float(abs(g).max())
    # g_ij = (G_ij·d_i·d_j/A_i)·A_i from the exactly symmetric G: 4 roundings on either side of the diagonal
    assert abs(g - g.T).max() <= 2 * gamma(4) * scale
    rows = np.asarray(ff.matrix.sum(axis=1)).reshape(-1)
    # sky + back = lost·share + lost·(1 − share), lost = 1 − Σ_j F_ij: the row's sum (γ_k, k its entries), the
    # difference, the products and the test's two additions: γ_{k+6} of values ≤ 1
    per_row = int(np.diff(ff.matrix.indptr).max())
    assert np.abs(rows + ff.sky + ff.back - 1.0).max() <= gamma(per_row + 6)
    assert ff.matrix.min() >= 0


def test_inside_a_closed_sphere_every_ray_lands_and_the_rows_sum_to_one(mi):
    """The inner side (the backs of a two-sided sphere) sees only itself: closure 1 per row, met by the scaling."""
    patches, raw = trace(mi, load(closed_sphere_scene()), None, rays=64, seed=2)
    inner = patches.element_side == 1
    assert np.all(raw.sky[inner] == 0) and np.all(raw.back[inner] == 0) and np.all(raw.exposed == 1)
    ff = reciprocal(raw, patches.element_area)
    rows = np.asarray(ff.matrix.sum(axis=1)).reshape(-1)
    # the scaling stops once every row of exchange areas is within tol·max A of its target: a row of F (over
    # A_i) within tol·max A/min A of 1, and its sum's rounding (γ_{k+4}, k the row's entries)
    tol = inspect.signature(reciprocal).parameters["tol"].default
    area = patches.element_area * raw.exposed
    bound = tol * area.max() / area[area > 0].min() + gamma(int(np.diff(ff.matrix.indptr).max()) + 4)
    assert np.abs(rows[inner] - 1.0).max() <= bound
    assert ff.closure_residual <= bound
    assert np.all(raw.sky[~inner] == 1)  # the outside looks out


@pytest.mark.parametrize("n", [4, 16, 64, 256, 1024, 4096])
def test_the_stratum_pairing_is_a_permutation(n):
    g = pairing(n)
    assert math.gcd(g, n) == 1
    assert sorted((np.arange(n) * g) % n) == list(range(n))
