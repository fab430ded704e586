"""The options of the radiosity renderer, validated in one place.

==================  ===========================================================
option              values
==================  ===========================================================
patch_size          longest edge of a patch [m], a positive finite number; None:
                    the scene's own triangles, uncut
rays                form-factor rays per element, a perfect square ≥ 4 (a k × k
                    stratified, cosine-weighted hemisphere)
light_samples       points per element for the first shot of the lights (a
                    perfect square ≥ 1), each with one shadow ray per light
solver              ``gauss-seidel`` or ``progressive`` (:data:`SOLVERS`)
tolerance           stop when the unshot power is at most this fraction of the
                    first shot's, in (0, 1)
==================  ===========================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType

__all__ = ["SOLVERS", "RadiosityError", "RadiositySettings", "check_patch_size"]

#: The solvers of the radiosity system and what each does.
SOLVERS = MappingProxyType({
    "gauss-seidel": "gathering sweeps B_i <- b_i + rho_i sum_j F_ij B_j over the elements in order "
                    "(sparse triangular solves), until the unshot power is below the tolerance",
    "progressive": "progressive refinement (Cohen et al. 1988): shoot the element of most unshot power, "
                   "one at a time, until the unshot power is below the tolerance",
})

#: Largest patch size accepted [m]: a coordinate's bound (compare.scene.bounds.COORDINATE_LIMIT).
PATCH_SIZE_MAX = 1e15


class RadiosityError(ValueError):
    """An option of the radiosity renderer is invalid, or the scene cannot be solved with it."""


def check_patch_size(patch_size: object) -> float | None:
    """Return ``patch_size`` as a float (or None), or raise naming what was wrong and what is valid."""
    if patch_size is None:
        return None
    if isinstance(patch_size, bool) or not isinstance(patch_size, (int, float)):
        raise RadiosityError(f"patch_size must be a number of metres (or None), got {patch_size!r}")
    value = float(patch_size)
    if not math.isfinite(value) or not 0.0 < value <= PATCH_SIZE_MAX:
        raise RadiosityError(f"patch_size must be a finite number of metres in (0, {PATCH_SIZE_MAX:g}], "
                             f"got {patch_size!r}")
    return value


def _check_square(name: str, value: object, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise RadiosityError(f"{name} must be an integer >= {low} (a perfect square), got {value!r}")
    if math.isqrt(value) ** 2 != value:
        raise RadiosityError(f"{name} {value} is not a perfect square (a k × k stratified grid: "
                             f"{', '.join(str(k * k) for k in range(max(1, math.isqrt(low)), 6))}, ...)")
    return value


@dataclass(frozen=True)
class RadiositySettings:
    """How a scene's radiosity is computed (module notes for each option).

    Attributes
    ----------
    patch_size : float or None
    rays : int
    light_samples : int
    solver : str
    tolerance : float
    max_iterations : int
        Gauss–Seidel sweeps, or shots of progressive refinement, at most.
    seed : int
        Seed of the form-factor and first-shot samples.
    """

    patch_size: float | None = None
    rays: int = 256
    light_samples: int = 16
    solver: str = "gauss-seidel"
    tolerance: float = 1e-6
    max_iterations: int = 100_000_000
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "patch_size", check_patch_size(self.patch_size))
        _check_square("rays", self.rays, 4)
        _check_square("light_samples", self.light_samples, 1)
        if self.solver not in SOLVERS:
            raise RadiosityError(f"unknown solver {self.solver!r}; valid solvers: {', '.join(SOLVERS)}")
        tol = self.tolerance
        if isinstance(tol, bool) or not isinstance(tol, (int, float)) or not 0.0 < float(tol) < 1.0:
            raise RadiosityError(f"tolerance must be a number in (0, 1), got {tol!r}")
        it = self.max_iterations
        if isinstance(it, bool) or not isinstance(it, int) or it < 1:
            raise RadiosityError(f"max_iterations must be a positive integer, got {it!r}")
        s = self.seed
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s < 2**32:
            raise RadiosityError(f"seed must be an integer in [0, 2^32), got {s!r}")
