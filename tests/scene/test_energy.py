"""The materials' energy (compare.scene.energy): no material reflects more than it receives."""

from __future__ import annotations

import pytest

from compare.scene import Material, lobe_albedo_max
from compare.scene.energy import energy_problem

from .helpers import assert_rejected


def _material(model="phong", k_d=0.5, k_s=0.0, n=32.0) -> Material:
    return Material("m", model, None, None, k_d, (1.0, 1.0, 1.0), k_s, (1.0, 1.0, 1.0), n)


def test_too_much_specular_is_rejected_at_k_specular():
    assert_rejected("materials.shiny.k_specular", 0.7, "materials.shiny.k_specular", "more than it receives")


def test_energy_problem_blames_the_key_that_adds_the_energy():
    assert energy_problem(_material(k_d=0.5, k_s=0.5)) is None  # Phong's lobe reflects at most ρ_s
    key, message = energy_problem(_material(k_d=0.6, k_s=0.5))
    assert key == "k_specular" and "in channel R" in message and "lower k_diffuse or k_specular" in message
    assert energy_problem(_material(k_d=1.0)) is None


@pytest.mark.parametrize("n", [1.0, 30.0, 1000.0])
def test_blinn_phong_lobe_reflects_slightly_more_than_phong(n):
    """Phong's normalised lobe reflects exactly 1 at normal incidence; Blinn-Phong's approximation a little more."""
    assert lobe_albedo_max("phong", n) == pytest.approx(1.0, abs=1e-3)
    assert lobe_albedo_max("blinn-phong", n) >= lobe_albedo_max("phong", n) - 1e-3
