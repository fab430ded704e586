"""The options of the local renderer, validated in one place.

==========  =================================================================
option      values
==========  =================================================================
shading     ``flat``: one colour per triangle, from the face normal
            (v₂ − v₁) × (v₃ − v₁) at the triangle's centroid;
            ``gouraud``: one colour per vertex, interpolated;
            ``phong``: the normal interpolated, one colour per sample
units       ``physical``: BRDF ρ_d/π + energy-normalised lobe, inverse-square
            falloff, radiance in W·m⁻²·sr⁻¹ (equal to Mitsuba's direct light
            where unoccluded); ``classic``: the lecture's formula verbatim
spp         sub-pixel samples per pixel, a perfect square (stratified grid)
==========  =================================================================
"""

from __future__ import annotations

import math
from types import MappingProxyType

#: Shading frequencies and what each evaluates where.
SHADINGS = MappingProxyType({
    "flat": "one colour per triangle: face normal (v2 - v1) x (v3 - v1), evaluated at the centroid",
    "gouraud": "one colour per vertex (vertex normal), colours interpolated across the triangle",
    "phong": "vertex normals interpolated, the reflection model evaluated per sample",
})

#: Unit systems of the reflection model.
UNITS = MappingProxyType({
    "physical": "rho_d/pi + energy-normalised lobe, inverse-square falloff: radiance in W m^-2 sr^-1",
    "classic": "the lecture's k_a L_a + sum k_d (l.n) L + k_s (.)^n L, no 1/pi, no normalisation, no falloff",
})


class LocalRenderError(ValueError):
    """An option of the local renderer is invalid, or Mitsuba cannot run it."""


def check_shading(shading: str) -> str:
    """Return ``shading`` if it is one of :data:`SHADINGS`, else raise naming the valid ones."""
    if shading not in SHADINGS:
        raise LocalRenderError(f"unknown shading {shading!r}; valid shadings: {', '.join(SHADINGS)}")
    return shading


def check_units(units: str) -> str:
    """Return ``units`` if it is one of :data:`UNITS`, else raise naming the valid ones."""
    if units not in UNITS:
        raise LocalRenderError(f"unknown units {units!r}; valid units: {', '.join(UNITS)}")
    return units


def check_spp(spp: object) -> int:
    """Return ``spp`` as an int if it is a perfect square >= 1 (a k × k stratified grid)."""
    if isinstance(spp, bool) or not isinstance(spp, int) or spp < 1:
        raise LocalRenderError(f"spp must be a positive integer (a perfect square), got {spp!r}")
    if math.isqrt(spp) ** 2 != spp:
        raise LocalRenderError(f"spp {spp} is not a perfect square (stratified sub-pixel samples: 1, 4, 9, 16, ...)")
    return spp
