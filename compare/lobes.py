"""The energy of the Phong and Blinn-Phong lobes: their directional albedo by quadrature, in NumPy.

The lobes are the energy-normalised ones of docs/design.md §1 with ρ_s = 1:

.. math::

    D_{phong} = (n+2)/(2π) · max(0, r·ω_o)ⁿ,   D_{blinn-phong} = (n+8)/(8π) · max(0, n·h)ⁿ.

Their directional albedo A(θ_i) = ∫ D cos θ_o dω_o is what a material with
specular albedo ρ_s reflects, A(θ_i)·ρ_s, of light arriving at θ_i. Phong's
is exactly 1 at normal incidence and less elsewhere; Blinn-Phong's
normalisation is an approximation that reflects slightly more than 1 at some
angles, so scene validation bounds ρ_d + A_max·ρ_s by 1
(:func:`lobe_albedo_max`), and the tests of the ``lightgap_phong`` plugin
compare its sampled albedo with :func:`directional_albedo`.

Quadrature: around the lobe axis a (the mirror direction for Phong, the
normal for the half vector of Blinn-Phong) in s = cosⁿ⁺¹(α), where
cosⁿα d(cos α) = ds/(n+1) turns the peak into a smooth integrand:
Gauss-Legendre in s, midpoints in φ.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from functools import lru_cache

import numpy as np

from .geometry import any_perpendicular

__all__ = ["ALBEDO_TABLE_SIZE", "INCIDENCE_DEGREES", "albedo_table", "directional_albedo", "directional_albedos",
           "lobe_albedo_max"]

#: The incidence angles (degrees) over which :func:`lobe_albedo_max` takes its maximum.
INCIDENCE_DEGREES = (0, 5, 10, 20, 30, 40, 50, 60, 70, 80, 85, 89)


def directional_albedo(model: str, exponent: float, theta_i: float, *, nodes: int = 96,
                       azimuths: int = 192) -> float:
    """Directional albedo A(θ_i) of the normalised lobe with ρ_s = 1 (and ρ_d = 0).

    Parameters
    ----------
    model : {"phong", "blinn-phong"}
        Any other value is taken as Blinn-Phong.
    exponent : float
        n > 0.
    theta_i : float
        Angle of ω_i from the normal, radians, in [0, π/2).
    nodes, azimuths : int
        Gauss-Legendre nodes in s = cosⁿ⁺¹ α and midpoints in φ.

    Returns
    -------
    float
        The reflected fraction of light arriving at θ_i (module notes).
    """
    return directional_albedos(model, exponent, (theta_i,), nodes=nodes, azimuths=azimuths)[0]


def directional_albedos(model: str, exponent: float, thetas: Iterable[float], *, nodes: int = 96,
                        azimuths: int = 192) -> list[float]:
    """:func:`directional_albedo` at several angles, the quadrature's nodes computed once (the same numbers)."""
    n = float(exponent)
    s, ws = np.polynomial.legendre.leggauss(nodes)
    s, ws = 0.5 * (s + 1.0), 0.5 * ws
    phi = 2 * np.pi * (np.arange(azimuths) + 0.5) / azimuths
    cos_a = s ** (1.0 / (n + 1.0))
    sin_a = np.sqrt(np.maximum(0.0, 1.0 - cos_a**2))
    weight = ws[:, None] * (2 * np.pi / azimuths) / (n + 1.0)  # cosⁿα dω = ds dφ/(n+1)
    out = []
    for theta_i in thetas:
        wi = np.array([math.sin(theta_i), 0.0, math.cos(theta_i)])
        axis = np.array([-wi[0], -wi[1], wi[2]]) if model == "phong" else np.array([0.0, 0.0, 1.0])
        t = any_perpendicular(axis)
        b = np.cross(axis, t)
        d = (sin_a[:, None, None] * (np.cos(phi)[None, :, None] * t + np.sin(phi)[None, :, None] * b)
             + cos_a[:, None, None] * axis)  # (S, Φ, 3) directions around the axis
        if model == "phong":
            cos_o = d[..., 2]  # d is ω_o
            integrand = (n + 2) / (2 * np.pi) * np.maximum(cos_o, 0.0)
        else:
            h_dot_i = d @ wi  # d is the half vector h
            cos_o = 2 * h_dot_i * d[..., 2] - wi[2]  # z of ω_o = 2(ω_i·h)h − ω_i
            ok = (cos_o > 0) & (h_dot_i > 0)
            integrand = np.where(ok, (n + 8) / (8 * np.pi) * cos_o * 4 * h_dot_i, 0.0)  # dω_o = 4(ω_i·h) dω_h
        out.append(float(np.sum(integrand * weight)))
    return out


#: Points of :func:`albedo_table` (its interpolation error: ``tests/lobes/test_lobes.py``).
ALBEDO_TABLE_SIZE = 129
#: The table's last point is at this cosine, not 0: the quadrature's ω_i must stay above the horizon.
_COS_GRAZING = 1e-3


@lru_cache(maxsize=256)
def albedo_table(model: str, exponent: float, size: int = ALBEDO_TABLE_SIZE) -> np.ndarray:
    """A(θ) at ``size`` cosines evenly spaced in [0, 1] (index k: cos θ = k/(size − 1)), read-only float64.

    By reciprocity it is also the lobe's albedo *toward* a viewer at θ: what
    a uniform sky of radiance L_a, unoccluded, reflects to an eye at θ from
    the normal is L_a·(ρ_d + ρ_s·A(θ)) — the exact counterpart of the local
    model's ambient term ρ_a·L_a (docs/design.md §4). Between the points the
    local renderer interpolates linearly in cos θ.
    """
    cosines = np.linspace(0.0, 1.0, size)
    thetas = np.arccos(np.clip(np.maximum(cosines, _COS_GRAZING), 0.0, 1.0))
    table = np.asarray(directional_albedos(model, exponent, thetas))
    table.setflags(write=False)
    return table


@lru_cache(maxsize=256)
def lobe_albedo_max(model: str, exponent: float) -> float:
    """Largest directional albedo of the normalised lobe with ρ_s = 1 over :data:`INCIDENCE_DEGREES`.

    Phong's (n+2)/(2π)·(r·v)ⁿ reflects exactly 1 at normal incidence and less
    elsewhere; Blinn-Phong's (n+8)/(8π)·(n·h)ⁿ is an approximation that
    reflects slightly more than 1 at some angles (docs/design.md §1). The
    quadrature (:func:`directional_albedo`) is accurate to about 1e-4.
    """
    return max(directional_albedos(model, exponent, np.radians(INCIDENCE_DEGREES)))
