"""The reflection models: Phong and Blinn-Phong, in physical and classic units.

Notes
-----
For unit vectors n (normal), l (toward the light) and v (toward the eye), all
in the same space, with l·n > 0 (no light from behind the surface, for the
specular term too):

==============  =================================  ==================================
term            physical: BRDF f [sr⁻¹]            classic: the lecture's factor
==============  =================================  ==================================
diffuse         ρ_d / π                            k_d·(l·n)   (× L, see below)
Phong           ρ_s (n+2)/(2π) max(0, r·v)ⁿ,       k_s·max(0, r·v)ⁿ
                r = 2(l·n)n − l
Blinn-Phong     ρ_s (n+8)/(8π) max(0, n·h)ⁿ,       k_s·max(0, n·h)ⁿ
                h = (l+v)/‖l+v‖
==============  =================================  ==================================

Physical radiance is f·E·(l·n) with E the irradiance on a surface facing the
light (docs/design.md §1); classic radiance is the lecture's
k_d(l·n)L + k_s(·)ⁿL, with k_d = ρ_d and k_s = ρ_s.
"""

from __future__ import annotations

import math

from .arrays import Array, Namespace

INV_PI = 1.0 / math.pi


def phong_factor(xp: Namespace, n: Array, l_dir: Array, v: Array, exponent: Array) -> Array:
    """max(0, r·v)ⁿ with r = 2(l·n)n − l, the mirror direction of l = ``l_dir`` about n (arrays of ``xp``)."""
    r = 2.0 * xp.dot(l_dir, n) * n - l_dir
    return xp.power(xp.maximum(xp.dot(r, v), 0.0), exponent)


def blinn_phong_factor(xp: Namespace, n: Array, l_dir: Array, v: Array, exponent: Array) -> Array:
    """max(0, n·h)ⁿ with h = (l + v)/‖l + v‖, the half vector, l = ``l_dir`` (arrays of ``xp``)."""
    h = xp.normalize(l_dir + v)
    return xp.power(xp.maximum(xp.dot(n, h), 0.0), exponent)


def phong_normalisation(exponent: Array) -> Array:
    """(n + 2)/(2π): Phong's lobe reflects exactly ρ_s at normal incidence."""
    return (exponent + 2.0) * (0.5 * INV_PI)


def blinn_phong_normalisation(exponent: Array) -> Array:
    """(n + 8)/(8π), the usual approximate normalisation of Blinn-Phong's lobe."""
    return (exponent + 8.0) * (0.125 * INV_PI)


def specular_lobe(xp: Namespace, n: Array, l_dir: Array, v: Array, exponent: Array, blinn: Array, units: str,
                  models: frozenset) -> Array:
    """The specular lobe without ρ_s, per sample.

    Parameters
    ----------
    xp : namespace
        The array operations (:mod:`compare.local.arrays`).
    n, l_dir, v : vectors of ``xp``
        Unit normal, direction to the light and to the eye (same space).
    exponent : scalars of ``xp``
        Exponent n > 0.
    blinn : booleans of ``xp``
        Per sample: Blinn-Phong (True) or Phong (False).
    units : str
        ``"physical"``: the energy-normalised lobe [sr⁻¹]; ``"classic"``:
        the bare factor (·)ⁿ.
    models : frozenset of str
        The models present in the scene; only those are evaluated.
    """
    physical = units == "physical"
    out = []
    if "phong" in models:
        f = phong_factor(xp, n, l_dir, v, exponent)
        out.append(f * phong_normalisation(exponent) if physical else f)
    if "blinn-phong" in models:
        f = blinn_phong_factor(xp, n, l_dir, v, exponent)
        out.append(f * blinn_phong_normalisation(exponent) if physical else f)
    if len(out) == 1:
        return out[0]
    return xp.select(blinn, out[1], out[0])


def diffuse_lobe(units: str) -> float:
    """1/π [sr⁻¹] in physical units, 1 in classic units (the BRDF ρ_d/π, or the lecture's k_d)."""
    return INV_PI if units == "physical" else 1.0
