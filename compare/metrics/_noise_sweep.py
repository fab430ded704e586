"""The noise-aware metrics' sweeps over the passes: every value and every replicate from one read of the inputs.

:func:`sweep` reads the reference passes (and the test image or its passes)
block by block of pixels on the metric threads and takes every sum the
linear metrics' values and their replicates are made of;
:func:`replicate_values` turns those sums into the values and the replicate
values (the algebra is in its docstring and in :mod:`compare.metrics.noise`).
:func:`difference_standard_error` is the per-pixel standard error of the
difference, for the significance map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from . import _parallel
from ._checks import ImageValueError, check_channels, check_passes, check_values
from .display import LUMINANCE_WEIGHTS, channel_mean
from .linear import energy_ratio_value

__all__ = ["SMOOTH", "SWEPT", "Sweep", "check_noise_inputs", "difference_standard_error", "replicate_values",
           "sweep"]

#: Pixels per block of the noise-aware sweep.
_BLOCK_PIXELS = 8192

#: Metrics whose per-value term is a smooth function (d² − v)·h(r) of the difference d and the reference r.
SMOOTH = ("mse", "relmse", "mrse")

#: The linear metrics whose values and replicates :func:`sweep` gives (the others are recomputed per replicate).
SWEPT = ("mse", "rmse", "mae", "relmse", "mrse", "smape", "psnr", "energy_ratio")


def check_noise_inputs(reference_passes: ArrayLike, test: ArrayLike | None,
                       test_passes: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray, bool]:
    """(reference passes, test image or passes, whether the test is passes), checked; passes keep their dtype.

    Raises
    ------
    TypeError
        Neither or both of ``test`` and ``test_passes``.
    ImageValueError
        Shapes, values or pass counts that disagree.
    """
    if (test is None) == (test_passes is None):
        raise TypeError("give either test (a deterministic image) or test_passes (passes of a noisy one)")
    if test_passes is None:
        assert test is not None  # one of them is given (checked above)
        tst = check_channels("test", test)
        passes = check_passes("reference_passes", reference_passes, image_shape=tst.shape, convert=False)
        return passes, check_values("test", tst, convert=False), False
    ref = check_passes("reference_passes", reference_passes, convert=False)
    tst = check_passes("test_passes", test_passes, image_shape=ref.shape[1:], convert=False)
    if tst.shape[0] != ref.shape[0]:
        raise ImageValueError(f"test_passes and reference_passes must hold the same number of passes (pass p "
                              f"of both is left out together), got {tst.shape[0]} and {ref.shape[0]}")
    return ref, tst, True


def _weights(name: str, r: np.ndarray,
             epsilon: np.floating) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """h(r), h'(r), h''(r)/2 of a smooth metric (None for a constant h = 1)."""
    if name == "mse":
        return None
    if name == "relmse":
        h = 1.0 / (r * r + epsilon)
        return h, -2.0 * r * h * h, (3.0 * r * r - epsilon) * h * h * h
    s = 1.0 / (r + epsilon)
    h = s * s
    return h, -2.0 * h * s, 3.0 * h * h


@dataclass
class Sweep:
    """Everything the noise-aware metrics need, from one blockwise sweep over the passes.

    Values i run over pixels and channels; δr_p, δx_p are the passes' deviations
    from their means, e_p = δx_p − δr_p those of the difference d = x̄ − r̄ (e_p = −δr_p
    for a deterministic test), v = Σ_p e_p² / (P(P − 1)) the variance of d̄.
    """

    reference: np.ndarray          # r̄, (..., 3)
    test: np.ndarray               # x̄ (or x), (..., 3)
    variance: np.ndarray           # v, (..., 3)
    maps: dict                     # metric → per-pixel term (corrected where correctable), (...)
    point: dict                    # key → Σ over values
    linear: dict                   # key → (P,)
    quadratic: dict                # key → (P, P), or (P,) diagonals for the jackknife
    absolute: np.ndarray           # (R, 2) replicate Σ |d'| and Σ |d'|·g (MAE, SMAPE)
    luminance: np.ndarray          # (P, 2) Σ Y of each pass of (reference, test)
    values: int


class _Blocks:
    """The work of :func:`sweep` on one block of pixels, writing the full-size outputs at the block's slice."""

    def __init__(self, ref_passes: np.ndarray, test: np.ndarray, test_passes: bool, weights: np.ndarray,
                 full: bool, epsilon: float, corrected: bool) -> None:
        P = ref_passes.shape[0]
        self.shape = ref_passes.shape[1:]
        self.n_pix = n_pix = int(np.prod(self.shape[:-1], dtype=np.int64))
        self.P, self.test_passes, self.weights, self.full, self.corrected = P, test_passes, weights, full, corrected
        self.refs = ref_passes.reshape(P, n_pix, 3)
        self.tests = test.reshape((P, n_pix, 3) if test_passes else (n_pix, 3))
        # float32 inputs (what the renderers give) are computed in float32 within a block, and every sum
        # over a block's pixels is added up in float64 (rounding ~1e-6 relative, far below the noise).
        small = (np.float16, np.float32)
        dtype: type[np.floating] = np.float32 if ref_passes.dtype in small and test.dtype in small else np.float64
        self.dtype = dtype
        self.uniform = np.full(P, 1.0 / P, dtype=dtype)
        self.lum_w = LUMINANCE_WEIGHTS.astype(dtype)
        self.eps = dtype(epsilon)
        self.r_mean, self.x_mean, self.var = (np.empty((n_pix, 3)) for _ in range(3))
        self.maps = {n: np.empty(n_pix) for n in ("mse", "relmse", "mrse", "mae", "smape")}

    def gram(self, a: np.ndarray, b: np.ndarray, h: np.ndarray | None) -> np.ndarray:
        """Σ_i h a_p b_p' over values: (P, P), or its diagonal (P,) for the jackknife."""
        ah = a if h is None else a * h
        return ah @ b.T if self.full else np.einsum("pn,pn->p", ah, b)

    def __call__(self, b: slice) -> dict:
        nb = b.stop - b.start
        P, dtype = self.P, self.dtype
        r, dr, x, e, lum = self._means(b, nb)
        d = x - r
        v = np.einsum("pn,pn->n", e, e) / dtype(P * (P - 1))
        self.r_mean[b], self.x_mean[b], self.var[b] = r.reshape(nb, 3), x.reshape(nb, 3), v.reshape(nb, 3)
        out: dict = {"point": {}, "linear": {}, "quadratic": {}, "luminance": lum}
        self._smooth(out, b, nb, r, dr, e, d, v)
        self._absolute(out, b, nb, r, dr, x, e, d)
        # Sums over the block's pixels are added up over blocks in float64.
        for kind in ("linear", "quadratic"):
            out[kind] = {k: np.asarray(v, dtype=np.float64) for k, v in out[kind].items()}
        out["absolute"] = np.asarray(out["absolute"], dtype=np.float64)
        return out

    def _means(self, b: slice, nb: int) -> tuple:
        """r̄, δr, x̄ (or x), e and the per-pass Σ Y (P, 2) of the block (values flattened)."""
        P, dtype, uniform, lum_w = self.P, self.dtype, self.uniform, self.lum_w
        r2 = np.asarray(self.refs[:, b], dtype=dtype).reshape(P, -1)
        r = uniform @ r2
        dr = r2 - r
        # Per-pass sums of Y as Σ Y(mean) (float64, common to every pass) + Σ Y(δ_p): the part that
        # differs between passes, which the intervals are made of, is summed apart from the common part.
        lum = np.empty((P, 2))
        lum[:, 0] = float((np.asarray(r, dtype=np.float64).reshape(nb, 3) @ LUMINANCE_WEIGHTS).sum()) \
            + (dr.reshape(P, nb, 3) @ lum_w).sum(axis=1, dtype=np.float64)
        if self.test_passes:
            x2 = np.asarray(self.tests[:, b], dtype=dtype).reshape(P, -1)
            x = uniform @ x2
            dx = x2 - x
            e = dx - dr
            lum[:, 1] = float((np.asarray(x, dtype=np.float64).reshape(nb, 3) @ LUMINANCE_WEIGHTS).sum()) \
                + (dx.reshape(P, nb, 3) @ lum_w).sum(axis=1, dtype=np.float64)
        else:
            x = np.asarray(self.tests[b], dtype=dtype).ravel()
            e = -dr
            lum[:, 1] = float((x.reshape(nb, 3) @ lum_w).sum(dtype=np.float64))  # the same in every pass
        return r, dr, x, e, lum

    def _smooth(self, out: dict, b: slice, nb: int, r: np.ndarray, dr: np.ndarray, e: np.ndarray, d: np.ndarray,
                v: np.ndarray) -> None:
        """MSE's, relMSE's and MRSE's sums: Σ d²h, Σ vh, and their linear and quadratic terms in the passes."""
        d2 = d * d
        sq = d2 - v if self.corrected else d2
        for name in SMOOTH:
            hw = _weights(name, r, self.eps)
            if hw is None:
                h = None
                out["point"][name] = float(d2.sum())
                out["point"][name + ".v"] = float(v.sum())
                out["linear"][name] = e @ (2.0 * d)
                out["quadratic"][name] = self.gram(e, e, None)
                out["quadratic"][name + ".v"] = out["quadratic"][name]
                self.maps[name][b] = channel_mean(sq.reshape(nb, 3))
                continue
            h, h1, h2 = hw
            out["point"][name] = float(d2 @ h)
            out["point"][name + ".v"] = float(v @ h)
            out["linear"][name] = e @ (2.0 * d * h) + dr @ (d2 * h1)
            q_ee = self.gram(e, e, h)
            out["quadratic"][name + ".v"] = q_ee
            out["quadratic"][name] = q_ee + self.gram(e, dr, 2.0 * d * h1) + self.gram(dr, dr, d2 * h2)
            self.maps[name][b] = channel_mean((sq * h).reshape(nb, 3))

    def _absolute(self, out: dict, b: slice, nb: int, r: np.ndarray, dr: np.ndarray, x: np.ndarray,
                  e: np.ndarray, d: np.ndarray) -> None:
        """MAE's and SMAPE's sums: |d| is not smooth at 0, so every replicate's Σ|d'| is exact."""
        ad = np.abs(d)
        g = 1 / (x + r + self.eps)
        out["point"]["mae"], out["point"]["smape"] = float(ad.sum()), float(ad @ g)
        shifted = np.abs(d + self.weights.astype(self.dtype) @ e)  # (R, values): |d'| of every replicate
        out["absolute"] = shifted @ np.stack([np.ones_like(g), g], axis=1)
        # SMAPE's denominator moves with the means too (first order): −|d| g² (δx + δr).
        moved = (e + 2.0 * dr) if self.test_passes else dr
        out["linear"]["smape"] = moved @ (-ad * g * g)
        self.maps["mae"][b] = channel_mean(ad.reshape(nb, 3))
        self.maps["smape"][b] = channel_mean((ad * g).reshape(nb, 3))


def sweep(ref_passes: np.ndarray, test: np.ndarray, test_passes: bool, weights: np.ndarray,
          full: bool, epsilon: float, corrected: bool) -> Sweep:
    """One pass over blocks of pixels (metric threads) giving every sum of :class:`Sweep`.

    Parameters
    ----------
    ref_passes : numpy.ndarray, shape (P, ..., 3)
        The reference passes, checked.
    test : numpy.ndarray, shape (..., 3) or (P, ..., 3)
        The test image, or its passes when ``test_passes``.
    test_passes : bool
        Whether ``test`` holds passes.
    weights : numpy.ndarray, shape (R, P)
        The replicates' pass weights.
    full : bool
        Full (P, P) quadratic sums (bootstrap), or their diagonals (jackknife).
    epsilon : float
        ε of relMSE, MRSE and SMAPE.
    corrected : bool
        Whether the maps are noise-corrected.
    """
    blocks = _Blocks(ref_passes, test, test_passes, weights, full, epsilon, corrected)
    parts = _parallel.for_blocks(blocks, blocks.n_pix, _BLOCK_PIXELS)

    def total(kind: str) -> dict:
        return {k: sum(part[kind][k] for part in parts) for k in parts[0][kind]}

    shape = blocks.shape
    pixel_shape = shape[:-1]
    return Sweep(blocks.r_mean.reshape(shape), blocks.x_mean.reshape(shape), blocks.var.reshape(shape),
                 {k: m.reshape(pixel_shape) for k, m in blocks.maps.items()},
                 total("point"), total("linear"), total("quadratic"),
                 sum(part["absolute"] for part in parts), sum(part["luminance"] for part in parts),
                 3 * blocks.n_pix)


def replicate_values(sw: Sweep, counts: np.ndarray, full: bool,
                     corrected: bool) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """(full-sample values, replicate values (R,)) of the linear metrics from one sweep.

    A replicate re-weights the passes by ω = n / k (pass counts n, k = Σ n): d
    moves by D = Σ_p ω_p e_p, r̄ by Σ_p ω_p δr_p.  The smooth terms are expanded
    to second order in those shifts (exact for MSE, whose term is quadratic);
    the noise correction of a replicate uses the variance of its own mean,
    (Σ_p n_p Σ h e_p² − k ωᵀ(Σ h e eᵀ)ω) / ((k − 1) k).  With the jackknife's
    ω = (1 − e_q)/(P − 1), every ωᵀMω is M_qq/(P − 1)² (M's rows sum to 0).
    """
    P = counts.shape[1]
    k = counts.sum(axis=1).astype(np.float64)
    om = counts / k[:, None]

    def form(q):
        if full:
            return np.einsum("rp,pq,rq->r", om, q, om)
        return q / (P - 1) ** 2  # row r of the jackknife leaves pass r out

    def diag(q):
        return q if not full else np.diag(q)

    n = sw.values
    full_values: dict[str, float] = {}
    reps: dict[str, np.ndarray] = {}
    for name in SMOOTH:
        point = sw.point[name] - (sw.point[name + ".v"] if corrected else 0.0)
        rep = sw.point[name] + om @ sw.linear[name] + form(sw.quadratic[name])
        if corrected:
            # Σ h v' with v' = (Σ_p n_p (e_p − D)²) / ((k − 1) k) = (Σ_p n_p e_p² − k D²) / ((k − 1) k)
            q_v = sw.quadratic[name + ".v"]
            with np.errstate(divide="ignore", invalid="ignore"):
                rep = rep - (counts @ diag(q_v) - k * form(q_v)) / ((k - 1) * k)
        full_values[name], reps[name] = point / n, rep / n
    full_values["mae"], reps["mae"] = sw.point["mae"] / n, sw.absolute[:, 0] / n
    full_values["smape"] = sw.point["smape"] / n
    reps["smape"] = (sw.absolute[:, 1] + om @ sw.linear["smape"]) / n
    ref_energy, test_energy = sw.luminance.mean(axis=0)
    full_values["energy_ratio"] = energy_ratio_value(float(ref_energy), float(test_energy))
    with np.errstate(divide="ignore", invalid="ignore"):
        reps["energy_ratio"] = (om @ sw.luminance[:, 1]) / (om @ sw.luminance[:, 0])
    return full_values, reps


def difference_standard_error(passes: np.ndarray, test: np.ndarray | None,
                              noisy_test: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray]:
    """(r̄, x̄, standard error of x̄ − r̄) per pixel and channel, blockwise on the metric threads.

    Without a test (``None``), x̄ is None and the standard error is that of r̄.
    """
    P = passes.shape[0]
    shape = passes.shape[1:]
    n_pix = int(np.prod(shape[:-1], dtype=np.int64))
    refs = passes.reshape(P, n_pix, 3)
    tests = None if test is None else test.reshape((P, n_pix, 3) if noisy_test else (n_pix, 3))
    r_mean, x_mean, se = (np.empty((n_pix, 3)) for _ in range(3))

    def block(b: slice) -> None:
        r = np.asarray(refs[:, b], dtype=np.float64)
        r_mean[b] = m = r.mean(axis=0)
        e = r - m
        if noisy_test:
            assert tests is not None  # test passes were given
            x = np.asarray(tests[:, b], dtype=np.float64)
            x_mean[b] = mx = x.mean(axis=0)
            e = (x - mx) - e
        elif tests is not None:
            x_mean[b] = tests[b]
        se[b] = np.sqrt(np.einsum("pnc,pnc->nc", e, e) / (P * (P - 1)))

    _parallel.for_blocks(block, n_pix, _BLOCK_PIXELS)
    return r_mean.reshape(shape), None if test is None else x_mean.reshape(shape), se.reshape(shape)
