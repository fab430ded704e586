"""The radiosity system B = b + ρ∘(F B) and its two solvers, with the unshot power and the energy balance.

With F the reciprocal form factors (:mod:`~compare.radiosity.formfactors`),
E⁰ the first-shot irradiance (:mod:`~compare.radiosity.firstshot`) and ρ the
diffuse albedo, the reflected radiosity B [W/m²] of the elements solves, per
RGB channel::

    B_i = ρ_i·E⁰_i + ρ_i·Σ_j F_ij B_j          (b = ρ∘E⁰: the first shot's radiosity)

(an emitter's own exitance π·L_e is not in B: it reached the elements through
the first shot). Both solvers stop when the *unshot power* is at most
``tolerance`` times the first shot's reflected power Σ A_i b_i, in every channel:

==================  ==========================================================
solver              unshot power
==================  ==========================================================
``gauss-seidel``    Σ A_i |r_i| with r = b + ρ∘(F B) − B: what one more sweep
                    would still move (sweeps are sparse triangular solves of
                    (I − ρ∘L) B' = b + ρ∘(U B), L and U the parts of F below
                    and above its diagonal)
``progressive``     Σ A_i ΔB_i: the radiosity not yet shot (Cohen, Chen, Wallace
                    & Greenberg 1988). The element of most unshot power shoots
                    it to every element j it sees, ΔB_j += ρ_j F_ji (A_i/A_j)
                    ΔB_i = ρ_j F_ij ΔB_i (reciprocity), one element at a time
==================  ==========================================================

Error. Reciprocity bounds the area-weighted norm ‖x‖ = Σ A_i |x_i| of ρ∘F x by
ρ_max‖x‖, so the solution's error is at most ‖r‖ / (1 − ρ_max): unshot/(1 − ρ_max)
for Gauss–Seidel, ρ_max·unshot/(1 − ρ_max) for progressive refinement (whose
residual is ρ∘F ΔB). :func:`energy_balance` checks that what the first shot
brings in is absorbed, escapes or reaches an absorbing side, to the residual.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from .options import SOLVERS, RadiosityError

__all__ = ["EnergyBalance", "Solution", "energy_balance", "residual", "solve"]

#: Shots of progressive refinement between two exact sums of the unshot power.
RESUM_EVERY = 256


@dataclass(frozen=True, eq=False)
class Solution:
    """The reflected radiosity of every element and how the solver got there.

    Attributes
    ----------
    radiosity : ndarray, (E, 3)
        Reflected radiosity B [W/m²] (radiance B/π).
    solver : str
    iterations : int
        Sweeps (Gauss–Seidel) or shots (progressive refinement).
    first_shot : ndarray, (3,)
        Σ A_i b_i [W]: the power the first shot's reflection puts in.
    unshot : ndarray, (3,)
        The unshot power at the end [W] (module notes).
    tolerance : float
    converged : bool
        Whether unshot ≤ tolerance·first_shot in every channel.
    seconds : float
    """

    radiosity: np.ndarray
    solver: str
    iterations: int
    first_shot: np.ndarray
    unshot: np.ndarray
    tolerance: float
    converged: bool
    seconds: float

    @property
    def unshot_fraction(self) -> float:
        """The largest unshot/first_shot over the channels (0 for a scene with no light)."""
        ratio = np.where(self.first_shot > 0, self.unshot / np.where(self.first_shot > 0, self.first_shot, 1.0), 0.0)
        return float(ratio.max(initial=0.0))


def residual(matrix: sp.csr_array, rho: np.ndarray, b: np.ndarray, radiosity: np.ndarray) -> np.ndarray:
    """r = b + ρ∘(F B) − B, (E, 3)."""
    return b + rho * (matrix @ radiosity) - radiosity


def solve(matrix: sp.csr_array, rho: np.ndarray, irradiance: np.ndarray, area: np.ndarray, *,
          solver: str = "gauss-seidel", tolerance: float = 1e-6, max_iterations: int = 100_000_000) -> Solution:
    """Solve B = ρ∘E⁰ + ρ∘(F B) (module notes).

    Parameters
    ----------
    matrix : scipy.sparse.csr_array, (E, E)
        Reciprocal form factors F.
    rho : ndarray, (E, 3)
        Diffuse albedo, each in [0, 1).
    irradiance : ndarray, (E, 3)
        First-shot irradiance E⁰ [W/m²].
    area : ndarray, (E,)
        Element areas [m²].
    solver : {"gauss-seidel", "progressive"}
    tolerance : float
        Stop at unshot power ≤ tolerance·Σ A_i b_i.
    max_iterations : int
        Sweeps or shots at most (then ``converged`` is False).
    """
    if solver not in SOLVERS:
        raise RadiosityError(f"unknown solver {solver!r}; valid solvers: {', '.join(SOLVERS)}")
    rho = np.asarray(rho, dtype=np.float64)
    if rho.size and rho.max() >= 1.0:
        raise RadiosityError(f"an albedo of {rho.max():g} reflects everything it receives: the radiosity system "
                             f"has no solution unless every albedo is below 1")
    b = rho * np.asarray(irradiance, dtype=np.float64)
    area = np.asarray(area, dtype=np.float64)
    first = area @ b
    t0 = time.perf_counter()
    run = _gauss_seidel if solver == "gauss-seidel" else _progressive
    radiosity, iterations, unshot = run(matrix, rho, b, area, first * tolerance, max_iterations)
    converged = bool(np.all(unshot <= first * tolerance))
    return Solution(radiosity=radiosity, solver=solver, iterations=iterations, first_shot=first, unshot=unshot,
                    tolerance=float(tolerance), converged=converged, seconds=time.perf_counter() - t0)


def _gauss_seidel(matrix: sp.csr_array, rho: np.ndarray, b: np.ndarray, area: np.ndarray, stop: np.ndarray,
                  max_iterations: int) -> tuple[np.ndarray, int, np.ndarray]:
    n = matrix.shape[0]
    lower = sp.tril(matrix, 0, format="csr")
    upper = sp.csr_array(sp.triu(matrix, 1, format="csr"))
    eye = sp.eye_array(n, format="csr")
    # channels of equal albedo everywhere share one triangular matrix (a grey scene solves once per sweep)
    groups: dict[bytes, list[int]] = {}
    for c in range(3):
        groups.setdefault(rho[:, c].tobytes(), []).append(c)
    # each sweep's triangular solve, factored once: an LU in the natural order without pivoting leaves a
    # triangular matrix as it is (no fill), and each solve is then one pass over its non-zeros
    systems = [(cs, splu(sp.csc_matrix(eye - sp.diags_array(rho[:, cs[0]]) @ lower), permc_spec="NATURAL",
                         diag_pivot_thresh=0.0, options={"SymmetricMode": True}))
               for cs in groups.values()]
    radiosity = b.copy()
    unshot = area @ np.abs(residual(matrix, rho, b, radiosity))
    it = 0
    while it < max_iterations and np.any(unshot > stop):
        it += 1
        rhs = b + rho * (upper @ radiosity)
        for cs, system in systems:
            radiosity[:, cs] = system.solve(np.ascontiguousarray(rhs[:, cs])).reshape(n, len(cs))
        unshot = area @ np.abs(residual(matrix, rho, b, radiosity))
    return radiosity, it, unshot


def _progressive(matrix: sp.csr_array, rho: np.ndarray, b: np.ndarray, area: np.ndarray, stop: np.ndarray,
                 max_iterations: int) -> tuple[np.ndarray, int, np.ndarray]:
    columns = sp.csc_array(matrix)  # column i: the elements j that receive from i, with F_ji
    indptr, indices, data = columns.indptr, columns.indices, columns.data
    radiosity = b.copy()
    unshot_b = b.copy()
    power = area * unshot_b.sum(axis=1)  # what decides who shoots next: the unshot power over the channels
    unshot = area @ unshot_b
    shots = 0
    while shots < max_iterations and np.any(unshot > stop):
        for _ in range(min(RESUM_EVERY, max_iterations - shots)):
            i = int(np.argmax(power))
            if power[i] <= 0:
                break
            shot = unshot_b[i].copy()
            unshot_b[i] = 0.0
            power[i] = 0.0
            j = indices[indptr[i]:indptr[i + 1]]
            delta = rho[j] * data[indptr[i]:indptr[i + 1], None] * shot  # ΔB_j = ρ_j F_ji ΔB_i
            radiosity[j] += delta
            unshot_b[j] += delta
            power[j] = area[j] * unshot_b[j].sum(axis=1)
            shots += 1
        unshot = area @ unshot_b
        if not power.any():
            break
    return radiosity, shots, unshot


@dataclass(frozen=True)
class EnergyBalance:
    """Where the power of the first shot goes, per RGB channel [W].

    ``incident`` = ``absorbed`` + ``escaped`` + ``absorbed_by_backs`` + Σ A_i r_i,
    exactly (r the solution's residual; module notes).

    Attributes
    ----------
    incident : ndarray, (3,)
        Σ A_i E⁰_i: what the lights, the emitters and the sky deliver directly.
    absorbed : ndarray, (3,)
        Σ A_i (1 − ρ_i) H_i, H = E⁰ + F B the total irradiance.
    escaped : ndarray, (3,)
        Σ A_i B_i s_i: reflected light that leaves the scene.
    absorbed_by_backs : ndarray, (3,)
        Σ A_i B_i b_i: reflected light that reaches the back of a one-sided patch.
    """

    incident: np.ndarray
    absorbed: np.ndarray
    escaped: np.ndarray
    absorbed_by_backs: np.ndarray

    @property
    def imbalance(self) -> np.ndarray:
        """incident − (absorbed + escaped + absorbed_by_backs), (3,)."""
        return self.incident - (self.absorbed + self.escaped + self.absorbed_by_backs)


def energy_balance(matrix: sp.csr_array, sky: np.ndarray, back: np.ndarray, rho: np.ndarray,
                   irradiance: np.ndarray, area: np.ndarray, radiosity: np.ndarray) -> EnergyBalance:
    """The :class:`EnergyBalance` of a solution ``radiosity`` (E, 3) of the system (module notes)."""
    h = irradiance + matrix @ radiosity
    return EnergyBalance(incident=area @ irradiance, absorbed=area @ ((1.0 - rho) * h),
                         escaped=(area * sky) @ radiosity, absorbed_by_backs=(area * back) @ radiosity)
