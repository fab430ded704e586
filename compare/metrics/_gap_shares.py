"""The relMSE shares of the gap's components and their replicates, from the sums of one sweep.

A component's share is its projection on the total gap (:mod:`compare.metrics.gap`);
:class:`Shares` computes it, noise-corrected, for the full sample and every
replicate, from the sums of :func:`compare.metrics._gap_sweep.reduce` and the
component's coefficients over the noisy images (:attr:`Component.terms
<compare.metrics.components.Component.terms>`).
"""

from __future__ import annotations

import numpy as np

from ._gap_sweep import Reduction
from ._resampling import Resampling
from .components import Component
from .results import Estimate

__all__ = ["Shares"]


class Shares:
    """relMSE shares and their replicates from the sums of one :func:`~compare.metrics._gap_sweep.reduce` sweep.

    A replicate re-weights the passes (weights ω summing to 1, from pass counts
    n): each stack's mean moves by Δ_s = Σ_p ω_p δ_{s,p}, and the total gap's by
    Δ_T = Σ_s β_s Δ_s (β_s its coefficients over the stacks).  With w held at
    Ḡ, the sums Σ w c T are bilinear in the stack means, so a replicate's sums
    are exact from per-pass sums:

        Σ w c' T' = Σ w c T + ω·Σ w c δ_T + Σ_s α_cs ω·Σ w T δ_s + Σ_s α_cs ωᵀ (Σ w δ_s δ_Tᵀ) ω,

    c = Σ_s α_cs X̄_s + (deterministic images): α_cs is the component's
    coefficient of stack s.  The noise correction: E[c̄ T̄] = c T + Cov(c̄, T̄),
    so Σ w Cov'(c̄, T̄) is subtracted, the covariance of the replicate's own
    means estimated from the paired passes:

        (Σ_s α_cs (Σ_p n_p Σ w δ_{s,p} δ_{T,p} − k ωᵀ (Σ w δ_s δ_Tᵀ) ω)) / ((k − 1) k),  k = Σ n

    (for the total, Var'(T̄)).  Pass p of every image may share its samples
    with pass p of the others (the local images rendered at the reference
    pass's film samples, D and G of one pass sharing their first bounce):
    these covariances are then what the correction needs, where an
    independence assumption would leave Cov(D̄, Ḡ) in the shares.

    Parameters
    ----------
    red : Reduction
        The sweep's sums.
    weights, counts : numpy.ndarray, shape (R, P)
        The replicates' pass weights and pass counts.
    stacks : Mapping of str to int
        Stack index of every noisy image (0: G).
    total : Component
        The total gap, whose Σ w T² the shares divide.
    n_values, passes : int
        Values summed (3 × pixels) and passes P.
    """

    def __init__(self, red: Reduction, weights: np.ndarray, counts: np.ndarray, stacks: dict[str, int],
                 total: Component, *, n_values: int, passes: int) -> None:
        self.red, self.weights, self.counts, self.n, self.stacks = red, weights, counts, n_values, stacks
        self.k = counts.sum(axis=1)
        self.passes = passes
        self.jackknife = red.cross.ndim == 2  # only the diagonals Σ w δ_{s,p} δ_{T,p}
        if self.jackknife and not np.array_equal(counts, 1 - np.eye(passes)):
            raise ValueError("diagonal cross sums need the delete-one jackknife's replicates")
        self.bias, self.bias_reps = self._covariance(total)  # Σ w Var(T̄), for the full sample and each replicate
        self._quad_t = self._quadratic(total)
        self.total_error = (self._quad_t[0] - self.bias) / self.n
        self._total_reps = (self._quad_t[1] - self.bias_reps) / self.n
        self.ambient_after = float("nan")
        self._residual: tuple[float, np.ndarray] | None = None

    def alpha(self, component: Component) -> dict[int, float]:
        """α_cs of ``component``: stack index → its coefficient, in the order of its terms."""
        return {self.stacks[image]: c for image, c in component.terms if image in self.stacks}

    def _covariance(self, component: Component) -> tuple[float, np.ndarray]:
        """(Σ w Cov(c̄, T̄), its replicates (R,)) from the paired passes (0 for a deterministic component)."""
        P, k = self.passes, self.k
        full, reps = 0.0, np.zeros(self.weights.shape[0])
        for s, a in self.alpha(component).items():
            cross = self.red.cross[s]
            diagonal = cross if self.jackknife else np.diag(cross)
            full += a * float(diagonal.sum()) / (P * (P - 1))
            with np.errstate(divide="ignore", invalid="ignore"):
                reps = reps + a * np.where(k > 1, (self.counts @ diagonal - k * self._quad(s)) / ((k - 1) * k), np.nan)
        return full, reps

    def _quadratic(self, component: Component) -> tuple[float, np.ndarray]:
        """(Σ w c T, its replicates (R,)) for ``component``."""
        red, om, row = self.red, self.weights, component.terms
        reps = red.point[row] + om @ red.linear_total[row]
        for s, a in self.alpha(component).items():
            reps = reps + a * (om @ red.linear_t[s] + self._quad(s))
        return float(red.point[row]), reps

    def _quad(self, s: int) -> np.ndarray:
        """ωᵀ (Σ w δ_s δ_Tᵀ) ω for every replicate (R,).

        Leaving pass q out, ω = (1 − e_q)/(P − 1); the rows and columns of the
        matrix sum to 0 (Σ_p δ_p = 0), so the form is its diagonal term
        M_qq / (P − 1)²: the jackknife needs only the diagonal.
        """
        cross = self.red.cross[s]
        if self.jackknife:
            return cross / (cross.shape[0] - 1) ** 2
        return np.einsum("rp,pq,rq->r", self.weights, cross, self.weights)

    def share(self, component: Component) -> tuple[float, np.ndarray]:
        """(share, replicate shares) of a component: its noise-corrected Σ w c T over the total's.

        A fitted component (the ambient residual) needs :meth:`add_ambient` first.
        """
        if component.fit is not None:
            if self._residual is None:
                raise ValueError("the residual's share needs add_ambient first")
            num, reps = self._residual
        else:
            num, reps = self._quadratic(component)
            cov, cov_reps = self._covariance(component)
            num, reps = num - cov, reps - cov_reps
        if not self.total_error > 0.0:
            return float("nan"), np.full(reps.shape, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            return num / self.n / self.total_error, reps / self.n / self._total_reps

    def add_ambient(self, c_full: np.ndarray, c_reps: np.ndarray) -> None:
        """The residual T − c·ρ: its Σ w R T, and the relMSE left after the fit (point only)."""
        red, om = self.red, self.weights
        q_full, q_reps = self._quad_t
        w_rho_t_reps = red.rho_w_t + om @ red.rho_w_dt  # (R, 3): Σ w ρ T' per channel
        self._residual = (q_full - float(c_full @ red.rho_w_t) - self.bias,
                          q_reps - np.einsum("rc,rc->r", c_reps, w_rho_t_reps) - self.bias_reps)
        after = q_full - 2.0 * float(c_full @ red.rho_w_t) + float((c_full * c_full) @ red.rho_w_rho)
        self.ambient_after = after / self.n - self.bias / self.n

    @staticmethod
    def interval(rs: Resampling, value: float, reps: np.ndarray) -> Estimate:
        """The share's Estimate; nan bounds where a replicate or the value is not finite."""
        if not np.all(np.isfinite(reps)) or not np.isfinite(value):
            return Estimate(value, float("nan"), float("nan"), float("nan"), rs.confidence, rs.method)
        return rs.interval(value, reps)
