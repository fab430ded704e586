"""compare.lobes: the directional albedo of the normalised lobes against closed forms and 1-D integrals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.lobes import (
    ALBEDO_TABLE_SIZE,
    INCIDENCE_DEGREES,
    albedo_table,
    directional_albedo,
    directional_albedos,
    lobe_albedo_max,
)


def _phong_albedo(n: float, theta_i: float) -> float:
    """∫ (n+2)/(2π)·max(0, r·ω)ⁿ cos θ dω by a dense 2-D midpoint rule around r (an independent check)."""
    alpha = (np.arange(2000) + 0.5) * (math.pi / 2) / 2000
    phi = (np.arange(256) + 0.5) * 2 * math.pi / 256
    a, p = np.meshgrid(alpha, phi, indexing="ij")
    r = np.array([-math.sin(theta_i), 0.0, math.cos(theta_i)])
    t = np.array([math.cos(theta_i), 0.0, math.sin(theta_i)])  # ⊥ r, in the plane of incidence
    b = np.cross(r, t)
    d = (np.sin(a)[..., None] * (np.cos(p)[..., None] * t + np.sin(p)[..., None] * b) + np.cos(a)[..., None] * r)
    f = (n + 2) / (2 * math.pi) * np.cos(a) ** n * np.maximum(d[..., 2], 0.0) * np.sin(a)
    return float(f.sum() * (math.pi / 2 / 2000) * (2 * math.pi / 256))


@pytest.mark.parametrize("n", [1.0, 10.0, 100.0, 1000.0])
def test_phong_reflects_one_at_normal_incidence(n):
    """Exactly 1 in closed form; the quadrature's own error is a few 1e-6 there (about 1e-4 at worst)."""
    assert directional_albedo("phong", n, 0.0) == pytest.approx(1.0, abs=1e-5)
    assert lobe_albedo_max("phong", n) == pytest.approx(1.0, abs=1e-5)  # the maximum is at normal incidence


@pytest.mark.parametrize("theta_deg", [30.0, 60.0, 80.0])
def test_phong_at_oblique_incidence_matches_a_dense_integral(theta_deg):
    t = math.radians(theta_deg)
    assert directional_albedo("phong", 10.0, t) == pytest.approx(_phong_albedo(10.0, t), abs=2e-4)


@pytest.mark.parametrize("n", [1.0, 10.0, 100.0])
def test_blinn_phong_at_normal_incidence_matches_the_1d_integral(n):
    th = np.linspace(0.0, math.pi / 2, 400_001)
    f = (n + 8) / (8 * math.pi) * np.cos(th / 2) ** n * np.cos(th) * np.sin(th) * 2 * math.pi
    assert directional_albedo("blinn-phong", n, 0.0) == pytest.approx(float(np.trapezoid(f, th)), abs=1e-4)


@pytest.mark.parametrize("model", ["phong", "blinn-phong"])
@pytest.mark.parametrize("n", [0.5, 50.0])
def test_the_maximum_is_over_the_listed_angles(model, n):
    values = [directional_albedo(model, n, t) for t in np.radians(INCIDENCE_DEGREES)]
    assert lobe_albedo_max(model, n) == max(values)
    assert all(0.0 < v < 1.1 for v in values)


@pytest.mark.parametrize("model", ["phong", "blinn-phong"])
@pytest.mark.parametrize("n", [1.0, 50.0, 1000.0])
def test_the_albedo_table_interpolates_within_the_quadratures_own_accuracy(model, n):
    """Linear interpolation in cos θ between the table's points adds less than the quadrature's own error
    (1e-4) away from grazing, and stays within a few times it at grazing (where A bends sharply)."""
    table = albedo_table(model, n)
    assert table.shape == (ALBEDO_TABLE_SIZE,) and not table.flags.writeable
    points = np.linspace(0.0, 1.0, ALBEDO_TABLE_SIZE)
    mid = 0.5 * (points[1:] + points[:-1])  # halfway between the points: where interpolation is worst
    exact = np.asarray(directional_albedos(model, n, np.arccos(mid)))
    error = np.abs(np.interp(mid, points, table) - exact)
    assert error[mid >= 0.05].max() <= 1e-4
    assert error.max() <= 5e-4
    assert table[-1] == directional_albedo(model, n, 0.0)  # the last point is normal incidence itself


def test_blinn_phong_n50_albedo_falls_from_above_one_at_normal_view():
    """The values the attribution issue quotes: A ≈ 1.03 at normal incidence, ≈ 0.17 at 69° (the lobe loses
    what falls below the horizon)."""
    assert directional_albedo("blinn-phong", 50.0, 0.0) == pytest.approx(1.033, abs=2e-3)
    assert directional_albedo("blinn-phong", 50.0, math.radians(69.0)) == pytest.approx(0.17, abs=5e-3)
