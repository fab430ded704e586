"""The radiosity system: closed forms inside closed spheres, the energy balance, and the two solvers agreeing.

Every bound follows from the system B = ρ∘E⁰ + ρ∘(F B) with F reciprocal
and closed (``test_form_factors``): in the area-weighted norm ‖x‖_A = Σ A_i |x_i|
the operator ρ∘F has norm at most ρ_max, in the maximum norm too (its rows sum
to at most 1), so a residual r bounds the error by ‖r‖/(1 − ρ_max). The
solvers report the residual they stopped at (their unshot power).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp

from compare.radiosity import RadiosityRenderer, RadiositySettings
from compare.radiosity.solvers import energy_balance, residual, solve
from compare.scene import scene_from_dict
from tests.rounding import gamma, gamma32

from .helpers import closed_sphere_scene, emitting_sphere_scene, load, open_room_scene

K_SIGMA = 4.0


def solid_angle_terms(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Van Oosterom & Strackee's (1983) numerator |a·(b × c)| and denominator of each triangle (N, 3, 3) seen from
    the origin, and |a||b||c|, the size of the products in both."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
    num = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c)))
    den = la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb \
        + np.einsum("ij,ij->i", b, c) * la
    return num, den, la * lb * lc


def solid_angles(corners: np.ndarray) -> np.ndarray:
    """Solid angle of each triangle (N, 3, 3) seen from the origin: 2·arctan2(numerator, denominator)."""
    num, den, _ = solid_angle_terms(corners)
    return 2.0 * np.arctan2(num, den)


def _row_entries(ff) -> int:
    """The most entries a row of F has (the length of a row's sums)."""
    return int(np.diff(ff.matrix.indptr).max())


def _solution_rounding(ff) -> float:
    """How far rounding alone moves a solution B relative to itself: each update B_i = ρ_i(E_i + Σ_j F_ij B_j)
    is γ_{k+3} (k the row's entries), carried by (1 − ρ)⁻¹ (the caller's factor) through the iterations."""
    return gamma(_row_entries(ff) + 3)


def _balance_rounding(ff) -> float:
    """How far rounding moves an energy balance, relative to the sum of its terms' magnitudes: its sums over the
    E elements (γ_E), each term's row product (γ_{k+3}), and the identity's use of F's closure (γ_{k+6}) and
    reciprocity (2γ_4), a few roundings more for the combination."""
    e = int(ff.matrix.shape[0])
    return gamma(e + 3 * _row_entries(ff) + 20)


def test_inside_an_emitting_sphere_the_radiosity_is_emission_over_one_minus_rho(tmp_path, mi):
    """J = πL_e/(1 − ρ) on every patch of any closed tessellation: each sees only the emitter, with rows of F
    summing to 1, so B = ρπL_e/(1 − ρ) wherever the first shot E⁰ is πL_e, and by the maximum norm bound
    |B_i − ρπL_e/(1 − ρ)| ≤ ρ·max|E⁰ − πL_e|/(1 − ρ) (+ the solver's residual)."""
    rho, radiance = 0.6, 2.0
    scene = scene_from_dict(emitting_sphere_scene(tmp_path, rho, radiance), base_dir=tmp_path)
    r = RadiosityRenderer(scene, RadiositySettings(rays=256, light_samples=16, tolerance=1e-10))
    e0 = r.irradiance[:, 0]
    exact_e = math.pi * radiance
    # each element's first shot is an unbiased estimate of πL_e: their mean within its standard error
    n = e0.size
    # each estimate is summed on the device in float32: its rays' and emitter samples' terms (γ32 of their count
    # and a few roundings each), its rounding in the mean of the estimates beside the noise
    float32_sums = gamma32(r.settings.rays + r.settings.light_samples + 8) * exact_e
    assert abs(e0.mean() - exact_e) <= K_SIGMA * e0.std(ddof=1) / math.sqrt(n) + float32_sums
    assert r.solution.converged
    b = r.solution.radiosity[:, 0]
    solver_error = r.solution.unshot[0] / r.area.min() / (1 - rho)  # ‖r‖_∞ ≤ ‖r‖_A / min A
    bound = rho * np.abs(e0 - exact_e).max() / (1 - rho) + solver_error + _solution_rounding(r.form_factors) \
        * exact_e / (1 - rho)
    assert np.abs(b - rho * exact_e / (1 - rho)).max() <= bound
    total = r.radiosity[:, 0]
    assert np.abs(total - exact_e / (1 - rho)).max() <= bound  # J = πL_e + B = E/(1 − ρ), E = πL_e


@pytest.mark.parametrize("solver", ["gauss-seidel", "progressive"])
def test_inside_a_closed_sphere_lit_at_its_centre_the_power_balances_to_solver_tolerance(mi, solver):
    """A point light I at the centre of a closed two-sided sphere of albedo ρ (any tessellation).

    Every facet's irradiance is I·Ω_i/A_i exactly (Ω its solid angle from the light), so ΣA_iE⁰_i = 4πI
    within the stratified first shot's error; with F closed on the inside, Σ A_i B_i = ρ/(1 − ρ)·Σ A_i E⁰_i
    to the solver's residual (Σ A r = ρΣAE⁰ − (1 − ρ)ΣAB), and B = ρI/(R²(1 − ρ)) on a round sphere.
    """
    rho, intensity = 0.5, 3.0
    scene = load(closed_sphere_scene(rho, intensity, segments=24, rings=12))
    tol = 1e-9
    r = RadiosityRenderer(scene, RadiositySettings(rays=64, light_samples=16, solver=solver, tolerance=tol))
    p = r.patches
    inner = p.element_side == 1
    corners = p.corners[p.element_patch[inner]]
    omega = solid_angles(corners)
    # the facets close around the light, whatever their float32 corners: 4π but for each solid angle's
    # rounding (the triple product γ_5, the denominator γ_6 of sums of products ≤ |a||b||c| each, arctan2's
    # slope ≤ 1/√(num² + den²), and its own rounding) and the float64 sum's
    num, den, scale = solid_angle_terms(corners)
    each = 2 * (gamma(5) + 4 * gamma(6)) * scale / np.hypot(num, den) + gamma(2) * omega
    assert abs(omega.sum() - 4 * math.pi) <= each.sum() + gamma(omega.size) * omega.sum()
    area = r.area[inner]
    e0 = r.irradiance[inner, 0]
    exact = intensity * omega / area
    # a facet's estimate is a mean of its 16 stratified points' I·cosθ/r², each within [I·d, I/d²] (d the
    # plane's distance): σ_i ≤ I(1/d² − d)/(2√M) bounds each facet's standard error
    normal = p.element_normal[inner]
    d = np.abs(np.einsum("ij,ij->i", corners[:, 0], normal))
    sigma = intensity * (1 / d**2 - d) / (2 * math.sqrt(r.settings.light_samples))
    assert abs(area @ e0 - 4 * math.pi * intensity) <= K_SIGMA * math.sqrt(np.sum((area * sigma) ** 2))
    assert np.all(np.abs(e0 - exact) <= K_SIGMA * sigma)
    assert r.solution.converged and r.solution.unshot_fraction <= tol
    b = r.solution.radiosity[inner, 0]
    first = rho * (area @ e0)
    slack = _balance_rounding(r.form_factors) * (first + (1 + rho) * (area @ b))
    assert abs((1 - rho) * (area @ b) - first) <= r.solution.unshot[0] + slack
    # the outer side sees only the sky and no light: nothing there
    assert not r.solution.radiosity[~inner].any()
    # on a round sphere B = ρI/(1 − ρ) exactly; the facets' mean radiosity is that of their mean irradiance
    mean_e = (area @ e0) / area.sum()
    assert (area @ b) / area.sum() == pytest.approx(rho * mean_e / (1 - rho), rel=2 * tol / (1 - rho))


def test_the_energy_balance_closes_to_the_residual_in_an_open_scene(mi):
    """Incident = absorbed + escaped + absorbed by backs + Σ A r, exactly; converged, the imbalance is the
    residual's (point light, emitter, sky, a two-sided panel, a box sunk into the floor)."""
    scene = load(open_room_scene())
    r = RadiosityRenderer(scene, RadiositySettings(patch_size=0.25, rays=64, light_samples=4, tolerance=1e-8))
    ff = r.form_factors
    bal = r.stats.balance
    assert np.all(bal.incident > 0) and np.all(bal.escaped > 0) and np.all(bal.absorbed > 0)
    assert r.solution.converged
    magnitude = bal.incident + bal.absorbed + bal.escaped + bal.absorbed_by_backs + r.area @ r.solution.radiosity
    assert np.all(np.abs(bal.imbalance) <= r.solution.unshot + _balance_rounding(ff) * magnitude)
    # an unconverged solution: the identity still holds with its residual
    rho = r.patches.rho
    early = solve(ff.matrix, rho, r.irradiance, r.area, tolerance=1e-12, max_iterations=1)
    assert not early.converged
    res = residual(ff.matrix, rho, rho * r.irradiance, early.radiosity)
    bal1 = energy_balance(ff.matrix, ff.sky, ff.back, rho, r.irradiance, r.area, early.radiosity)
    # r = ρ∘H − B: the same identity, now far from 0, to the rounding of both sides' sums
    fb = ff.matrix @ early.radiosity
    magnitude = bal1.incident + bal1.absorbed + bal1.escaped + bal1.absorbed_by_backs \
        + r.area @ (rho * r.irradiance + rho * fb + early.radiosity)
    assert np.all(np.abs(bal1.imbalance - r.area @ res) <= _balance_rounding(ff) * magnitude)
    assert np.abs(bal1.imbalance).max() > 1e3 * np.abs(bal.imbalance).max()  # the check is not blind


def test_progressive_refinement_and_gauss_seidel_agree_within_their_residuals(mi):
    """Both solve the same system: ‖B_GS − B_PR‖_A ≤ (unshot_GS + ρ_max·unshot_PR)/(1 − ρ_max), and both
    the dense solution's (numpy's LU) within their own bound."""
    scene = load(open_room_scene())
    r = RadiosityRenderer(scene, RadiositySettings(patch_size=0.5, rays=64, light_samples=4))
    ff, rho, area = r.form_factors, r.patches.rho, r.area
    tol = 1e-7
    gs = solve(ff.matrix, rho, r.irradiance, area, solver="gauss-seidel", tolerance=tol)
    pr = solve(ff.matrix, rho, r.irradiance, area, solver="progressive", tolerance=tol)
    assert gs.converged and pr.converged and pr.iterations > gs.iterations
    rho_max = float(rho.max())
    diff = area @ np.abs(gs.radiosity - pr.radiosity)
    rounding = 2 * _solution_rounding(ff) * (area @ (gs.radiosity + pr.radiosity)) / (1 - rho_max)
    assert np.all(diff <= (gs.unshot + rho_max * pr.unshot) / (1 - rho_max) + rounding)
    n = area.size
    dense = ff.matrix.toarray()
    for c in range(3):
        exact = np.linalg.solve(np.eye(n) - rho[:, c, None] * dense, rho[:, c] * r.irradiance[:, c])
        # LU of the diagonally dominant I − ρF (no growth): γ_{3n} times its condition, ≤ (1 + ρ)/(1 − ρ)
        scale = gamma(3 * n) * (1 + rho_max) / (1 - rho_max) * (area @ np.abs(exact)) + rounding[c]
        assert area @ np.abs(gs.radiosity[:, c] - exact) <= gs.unshot[c] / (1 - rho_max) + scale
        assert area @ np.abs(pr.radiosity[:, c] - exact) <= rho_max * pr.unshot[c] / (1 - rho_max) + scale
    assert np.abs(diff).max() > 0  # two different algorithms: not the same arithmetic


def test_the_form_factor_rows_give_the_sky_what_the_rays_saw(mi):
    """An element's sky fraction is its share of escaping rays, after the scaling moved what it must; a buried
    element (inside the box sunk into the floor: no ray of it counted) sends nothing anywhere."""
    scene = load(open_room_scene())
    r = RadiosityRenderer(scene, RadiositySettings(patch_size=0.5, rays=64, light_samples=1))
    ff = r.form_factors
    rows = np.asarray(ff.matrix.sum(axis=1)).reshape(-1)
    exposed = ff.raw.exposed > 0
    assert (~exposed).any() and exposed.any()
    # closure by construction: the row's sum (γ_k), 1 minus it, the two products by the sky's share, the test's
    # additions (as in tests/radiosity/test_form_factors.py)
    assert np.abs(rows + ff.sky + ff.back - 1)[exposed].max() <= gamma(_row_entries(ff) + 6)
    assert not (rows[~exposed].any() or ff.sky[~exposed].any() or ff.back[~exposed].any())
    # sky − raw sky = share·(hit fraction − row sum): the closure residual, and the share's and row's rounding
    assert np.abs(ff.sky - ff.raw.sky).max() <= ff.closure_residual + gamma(_row_entries(ff) + 8)
    assert sp.issparse(ff.matrix)
