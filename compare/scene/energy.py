"""Energy of the materials: the lobes' largest albedo, and the check that no material reflects more than it receives."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .. import geometry
from .model import Material


@lru_cache(maxsize=256)
def lobe_albedo_max(model: str, exponent: float) -> float:
    """Largest directional albedo over incidence angles of the normalised lobe with ρ_s = 1.

    Phong's (n+2)/(2π)·(r·v)ⁿ reflects exactly 1 at normal incidence and less
    elsewhere; Blinn-Phong's (n+8)/(8π)·(n·h)ⁿ is an approximation that
    reflects slightly more than 1 at some angles (DESIGN.md §1).

    Notes
    -----
    Quadrature around the lobe axis a (the mirror direction for Phong, the
    normal for the half vector of Blinn-Phong) in s = cosⁿ⁺¹(α), where
    cosⁿα d(cos α) = ds/(n+1) turns the peak into a smooth integrand:
    Gauss-Legendre in s, midpoints in φ.
    """
    n = float(exponent)
    s, ws = np.polynomial.legendre.leggauss(96)
    s, ws = 0.5 * (s + 1.0), 0.5 * ws
    m_phi = 192
    phi = 2 * np.pi * (np.arange(m_phi) + 0.5) / m_phi
    cos_a = s ** (1.0 / (n + 1.0))
    sin_a = np.sqrt(np.maximum(0.0, 1.0 - cos_a**2))
    z = np.array([0.0, 0.0, 1.0])
    best = 0.0
    for theta_i in np.radians([0, 5, 10, 20, 30, 40, 50, 60, 70, 80, 85, 89]):
        wi = np.array([math.sin(theta_i), 0.0, math.cos(theta_i)])
        axis = np.array([-wi[0], -wi[1], wi[2]]) if model == "phong" else z
        t = geometry.any_perpendicular(axis)
        b = np.cross(axis, t)
        d = (sin_a[:, None, None] * (np.cos(phi)[None, :, None] * t + np.sin(phi)[None, :, None] * b)
             + cos_a[:, None, None] * axis)  # (S, Φ, 3) directions around the axis
        weight = ws[:, None] * (2 * np.pi / m_phi) / (n + 1.0)
        if model == "phong":
            cos_o = d[..., 2]  # d is ω_o
            integrand = (n + 2) / (2 * np.pi) * np.maximum(cos_o, 0.0)
        else:
            h_dot_i = d @ wi  # d is the half vector h
            wo = 2 * h_dot_i[..., None] * d - wi
            cos_o = wo[..., 2]
            ok = (cos_o > 0) & (h_dot_i > 0)
            integrand = np.where(ok, (n + 8) / (8 * np.pi) * cos_o * 4 * h_dot_i, 0.0)  # dω_o = 4(ω_i·h) dω_h
        best = max(best, float(np.sum(integrand * weight)))
    return best


def energy_problem(m: Material) -> tuple[str, str] | None:
    """What makes ``m`` reflect more than it receives, as (key, message); None if nothing does.

    With a specular lobe ρ_d + A_max(n)·ρ_s must not exceed 1 in any channel
    (A_max = :func:`lobe_albedo_max`, the largest directional albedo of the
    lobe; the key blamed is ``k_specular``); without one ρ_d must not (the key
    is ``k_diffuse``).
    """
    if m.has_specular:
        a_max = lobe_albedo_max(m.model, m.exponent)
        total = m.rho_d + a_max * m.rho_s
        worst = int(np.argmax(total))
        if total[worst] > 1.0 + 1e-4:  # quadrature accuracy of lobe_albedo_max
            return "k_specular", (
                f"reflects more than it receives: ρ_d + {a_max:.4f}·ρ_s = {total[worst]:.4f} > 1 in channel "
                f"{'RGB'[worst]} (the {m.model} lobe with n = {m.exponent:g} has directional albedo up to "
                f"{a_max:.4f}·ρ_s); lower k_diffuse or k_specular"
            )
    elif (m.rho_d > 1.0 + 1e-12).any():
        return "k_diffuse", f"diffuse albedo {list(m.rho_d)} is above 1"
    return None
