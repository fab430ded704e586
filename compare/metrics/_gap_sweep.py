"""The decomposition's one sweep over its inputs: checks, means, component images and every sum, block by block.

:func:`reduce` reads every input once, block by block of pixels on the metric
threads (:mod:`compare.metrics._parallel`), checks its values and takes every
sum the decomposition needs while the block is in cache: the luminance sums
of every pass per object (energy fractions and their replicates), the
component images (each a combination of the images given by its
coefficients, :func:`compare.metrics.components.combine`) and the sums of
the relMSE shares (:mod:`compare.metrics._gap_shares`), and those of the
ambient fit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from . import _parallel
from ._checks import check_values
from .components import combine
from .display import LUMINANCE_WEIGHTS

__all__ = ["Reduction", "Row", "reduce"]

#: Pixels per block of the decomposition's sweep: with 8 float32 passes, 8192 pixels are 768 KiB per stack.
_BLOCK_PIXELS = 8192

#: A component image's definition: (image, coefficient) pairs over the sweep's images, in order.
Row = tuple[tuple[str, float], ...]


class _BadPasses(Exception):
    """Raised inside a block when an input holds NaN/±inf or negative values (the caller reports it)."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.name = name


def _per_channel_dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Σ_n x[p, n, c] · y[n, c, j] as (P, 3, J): einsum("pnc,ncj->pcj") through BLAS (2× faster)."""
    return (x.transpose(2, 0, 1) @ y.transpose(1, 0, 2)).transpose(1, 0, 2)


@dataclass
class Reduction:
    """What one blockwise sweep over the inputs gives (see :func:`reduce`).

    Stacks s: the noisy images, G first (s = 0); δ_{s,p} = pass p − mean of stack s; T = Ḡ − L̄ the
    total gap of the means and δ_{T,p} = Σ_s β_s δ_{s,p} its own deviation in pass p (β_s the total's
    coefficients over the stacks: +1 for G, −1 for L when L is given as passes); w = 1 / (Ḡ² + ε) per
    pixel and channel; sums run over every pixel and channel.  Sums "per label" have n_labels + 1
    entries: one per object id, the last over the whole image.  Rows are the component images, by their
    definition (:data:`Row`).
    """

    mean_g: np.ndarray           # (N, 3) float64 Ḡ, the mean of the global passes
    standard_error: np.ndarray   # (N, 3) float64 standard error of Ḡ
    luminance: list              # per stack, (P, n_labels + 1): Σ Y of each pass per label
    luminance_fixed: dict        # deterministic image → (n_labels + 1,): its Σ Y per label
    images: dict                 # row → (N, 3) signed image, in the passes' precision
    point: dict                  # row → Σ w c T
    linear_total: dict           # row → (P,) Σ w c δ_{T,p}
    linear_t: np.ndarray         # (S, P) Σ w T δ_{s,p}
    cross: np.ndarray            # (S, P, P) Σ w δ_{s,p} δ_{T,p'}, or its diagonals (S, P)
    rho_t_passes: np.ndarray | None   # (P, 3) Σ ρ T_p per channel (T_p = T + δ_{T,p}: pass p's total gap)
    rho_w_t: np.ndarray | None        # (3,) Σ w ρ T per channel
    rho_w_rho: np.ndarray | None      # (3,) Σ w ρ² per channel
    rho_w_dt: np.ndarray | None       # (P, 3) Σ w ρ δ_{T,p} per channel
    rho_rho: np.ndarray | None        # (3,) Σ ρ² per channel
    rho_labels: np.ndarray | None     # (n_labels + 1, 3) Σ ρ per label and channel


class _Blocks:
    """The work of :func:`reduce` on one block of pixels; full-size outputs written at the block's slice.

    Full-size outputs: Ḡ and its standard error in float64, the component images in the passes'
    precision (differences of means rounded to it anyway).  Nothing else is written full-size: the
    other stacks' means stay inside their block (every full-size array written costs memory traffic
    the sweep is bound by).  The 2-D BLAS products go through np.dot: measured here, a (7, n) × (n, 8)
    product ran 2× faster on two threads through np.dot, not at all through matmul.
    """

    def __init__(self, stacks: Sequence[tuple[str, np.ndarray]], fixed: Sequence[tuple[str, np.ndarray]],
                 rho: np.ndarray | None, rows: Sequence[Row], total: Row, labels: np.ndarray | None,
                 n_labels: int, epsilon: float, full_cross: bool) -> None:
        self.stacks, self.fixed, self.rho, self.rows, self.labels = stacks, fixed, rho, list(rows), labels
        self.n_labels, self.full_cross = n_labels, full_cross
        self.n_pix = n_pix = stacks[0][1].shape[1]
        self.P = P = stacks[0][1].shape[0]
        # the total's coefficients over the stacks: its per-pass deviation δ_T = Σ β_s δ_s
        index = {name: s for s, (name, _) in enumerate(stacks)}
        self.beta = [(index[name], c) for name, c in total if name in index]
        # float32 passes (what the renderers give) are reduced in float32 within a block, every sum over
        # a block's pixels then added up in float64: rounding stays ~1e-6 relative, far below the noise.
        dtype: type[np.floating] = np.float32 if all(p.dtype in (np.float16, np.float32) for _, p in stacks) \
            else np.float64
        self.dtype = dtype
        self.uniform = np.full(P, 1.0 / P, dtype=dtype)
        self.lum_w = LUMINANCE_WEIGHTS.astype(dtype)
        self.eps = dtype(epsilon)
        self.total = self.rows.index(total)
        self.checked = list(fixed) + ([("ambient_reflectance", rho)] if rho is not None else [])
        self.mean_g = np.empty((n_pix, 3))
        self.standard_error = np.empty((n_pix, 3))
        self.images_all = np.empty((len(self.rows), n_pix, 3), dtype=dtype)  # written in place by the blocks

    def __call__(self, b: slice) -> dict:
        nb = b.stop - b.start
        for name, image in self.checked:
            part = image[b]
            if not (np.isfinite(part).all() and part.min() >= 0):
                raise _BadPasses(name)
        per_label = self._per_label(b, nb)
        means, dev = self._stacks(b, nb)
        S, P = len(self.stacks), self.P
        out: dict = {}
        # Per-pass sums as Σ a·m (the same for every pass) + Σ a·δ_p: the part that differs between
        # passes, which the intervals are made of, is summed apart from the large common part.
        y = dev.reshape(S * P, nb, 3) @ self.lum_w
        y_mean = means.reshape(S, nb, 3) @ self.lum_w
        out["luminance"] = (per_label(y).reshape(S, P, -1) + per_label(y_mean)[:, None, :])
        g, dev_g = means[0].reshape(nb, 3), dev[0]
        self.mean_g[b] = g
        self.standard_error[b] = np.sqrt(np.einsum("pn,pn->n", dev_g, dev_g) / (P * (P - 1))).reshape(nb, 3)
        matrix = self._images(b, means.reshape(S, nb, 3))  # (rows, nb, 3): each row one component's block
        w = 1 / (g * g + self.eps)
        wt = (w * matrix[self.total]).ravel()  # w·T, T = Ḡ − L̄
        dev_t = self._total_deviation(dev)
        w_dt = dev_t * w.ravel()
        flat = dev.reshape(S * P, -1)
        out["linear_t"] = np.dot(flat, wt).reshape(S, P)
        out["cross"] = (np.dot(flat, w_dt.T).reshape(S, P, P) if self.full_cross
                        else np.einsum("spn,pn->sp", dev, w_dt))  # (np.vecdot holds the GIL)
        rows = matrix.reshape(len(self.rows), -1)  # a view: each block of a row is contiguous
        out["point"] = np.dot(rows, wt)
        out["linear_total"] = np.dot(rows, w_dt.T)
        # The deterministic images' sums, taken in float64 (they have no mean and deviation to split).
        out["luminance_fixed"] = (per_label(np.stack([image[b] @ LUMINANCE_WEIGHTS for _, image in self.fixed]))
                                  if self.fixed else np.zeros((0, self.n_labels + 1)))
        if self.rho is not None:
            out.update(self._ambient(b, nb, per_label, w, dev_t, matrix[self.total]))
        # Sums over the block's pixels are added up over blocks in float64.
        return {k: np.asarray(v, dtype=np.float64) for k, v in out.items()}

    def _total_deviation(self, dev: np.ndarray) -> np.ndarray:
        """δ_{T,p} = Σ_s β_s δ_{s,p} (P, 3 nb): the total gap's own deviation in each pass (δ_G when L is
        deterministic, a view then)."""
        (s0, c0), *rest = self.beta
        if not rest and c0 == 1.0:
            return dev[s0]
        out = dev[s0] * self.dtype(c0)
        for s, c in rest:
            out += dev[s] * self.dtype(c)
        return out

    def _per_label(self, b: slice, nb: int) -> Callable[[np.ndarray], np.ndarray]:
        """Sums of rows (M, nb) over each label and the whole block: (M, n_labels + 1), float64."""
        labels, n_labels = self.labels, self.n_labels
        if labels is None:
            return lambda rows: np.repeat(rows.sum(axis=1, keepdims=True, dtype=np.float64), 2, axis=1)
        onehot = np.zeros((nb, n_labels + 1), dtype=self.dtype)
        onehot[np.arange(nb), labels[b]] = 1.0
        onehot[:, -1] = 1.0
        return lambda rows: np.dot(rows, onehot.astype(rows.dtype, copy=False)).astype(np.float64, copy=False)

    def _stacks(self, b: slice, nb: int) -> tuple[np.ndarray, np.ndarray]:
        """Every stack's means (S, 3 nb) and deviations δ (S, P, 3 nb), side by side.

        Each sum over them is then one numpy call for all stacks (fewer, longer calls: measured
        faster on two threads).
        """
        S, P, dtype = len(self.stacks), self.P, self.dtype
        means = np.empty((S, 3 * nb), dtype=dtype)
        dev = np.empty((S, P, 3 * nb), dtype=dtype)
        for s, (name, passes) in enumerate(self.stacks):
            x = np.asarray(passes[:, b], dtype=dtype).reshape(P, -1)
            np.dot(self.uniform, x, out=means[s])
            if x.min() < 0:
                raise _BadPasses(name)
            np.subtract(x, means[s], out=dev[s])
        if not np.isfinite(means).all():  # NaN/±inf in any pass make its stack's mean non-finite
            raise _BadPasses(self.stacks[int(np.argmin(np.isfinite(means).all(axis=1)))][0])
        return means, dev

    def _images(self, b: slice, m: np.ndarray) -> np.ndarray:
        """The component images of the block, each from its coefficients, written into the full-size rows."""
        values = {name: m[s] for s, (name, _) in enumerate(self.stacks)}
        values.update({name: image[b].astype(self.dtype) for name, image in self.fixed})
        matrix = self.images_all[:, b]
        for row, terms in zip(matrix, self.rows, strict=True):
            combine(terms, values, out=row)
        return matrix

    def _ambient(self, b: slice, nb: int, per_label: Callable[[np.ndarray], np.ndarray], w: np.ndarray,
                 dev_t: np.ndarray, total: np.ndarray) -> dict:
        """The ambient fit's sums over the block (ρ_a against T and its per-pass deviations)."""
        P = self.P
        assert self.rho is not None  # only a sweep with ρ_a takes the ambient fit's sums
        r = self.rho[b].astype(self.dtype)
        r64 = self.rho[b].astype(np.float64, copy=False)
        wr = w * r
        rho_dt = _per_channel_dot(dev_t.reshape(P, nb, 3), np.stack([r, wr], axis=-1))  # (P, 3, 2)
        # Σ ρ T_p = Σ ρ T + Σ ρ δ_{T,p}; T in float64 from the block's float64 Ḡ and the total's row
        return {
            "rho_t_passes": (np.asarray(rho_dt[..., 0], dtype=np.float64)
                             + np.einsum("nc,nc->c", total.astype(np.float64), r64)),
            "rho_w_dt": rho_dt[..., 1],
            "rho_w_t": np.einsum("nc,nc->c", wr, total),
            "rho_w_rho": np.einsum("nc,nc->c", wr, r),
            "rho_rho": np.einsum("nc,nc->c", r64, r64),
            "rho_labels": per_label(np.ascontiguousarray(r64.T)).T,
        }


def reduce(stacks: Sequence[tuple[str, np.ndarray]], fixed: Sequence[tuple[str, np.ndarray]],
           rho: np.ndarray | None, rows: Sequence[Row], total: Row, labels: np.ndarray | None, n_labels: int,
           epsilon: float, full_cross: bool, originals: Mapping[str, np.ndarray]) -> Reduction:
    """One sweep over blocks of pixels: checks, means, per-pass sums, component images and the share sums.

    Parameters
    ----------
    stacks : sequence of (str, numpy.ndarray)
        The noisy images by name, their passes (P, N, 3): ``"global"`` first,
        then the others given as passes (D, Ds, and the local images paired
        with the reference's passes), then the bounce counts G_1 … G_K.
    fixed : sequence of (str, numpy.ndarray)
        The deterministic images by name, (N, 3) as given (possibly none).
    rho : numpy.ndarray or None
        ρ_a (N, 3) as given, for the ambient fit.
    rows : sequence of Row
        The component images to compute, each by its coefficients over the
        images of ``stacks`` and ``fixed``.
    total : Row
        The total gap's row (T, which weighs every share; its coefficients
        over the stacks give δ_T).
    labels : numpy.ndarray or None
        Object id per pixel (N,), int64.
    n_labels : int
        Largest id + 1.
    epsilon : float
        ε of the weights w = 1 / (Ḡ² + ε).
    full_cross : bool
        The (P, P) matrices Σ w δ_{s,p} δ_{G,p'} (for the bootstrap); otherwise
        only their diagonals, all the jackknife needs.
    originals : Mapping of str to numpy.ndarray
        Every input as given, by argument name, in argument order (for the
        error messages).

    Returns
    -------
    Reduction

    Raises
    ------
    ImageValueError
        An input holds NaN/±inf or negative values: the first such input in
        argument order, with the count and index of its bad pixels, as a
        check before the sweep would (blocks may fail on different inputs).
    """
    blocks = _Blocks(stacks, fixed, rho, rows, total, labels, n_labels, epsilon, full_cross)
    try:
        parts = _parallel.for_blocks(blocks, blocks.n_pix, _BLOCK_PIXELS)
    except _BadPasses:
        # Report the count and the index in the whole input, (pass, pixel…) or (k, pass, pixel…) for the stacks.
        for name in originals:
            check_values(name, originals[name], convert=False)
        raise  # pragma: no cover - check_values raises

    def total_of(key: str) -> np.ndarray:
        return sum(part[key] for part in parts)

    def total_or_none(key: str) -> np.ndarray | None:
        return total_of(key) if rho is not None else None

    rows = blocks.rows
    point, linear_total = total_of("point"), total_of("linear_total")
    return Reduction(
        blocks.mean_g, blocks.standard_error,
        list(total_of("luminance")),
        dict(zip((name for name, _ in fixed), total_of("luminance_fixed"), strict=True)),
        dict(zip(rows, blocks.images_all, strict=True)), dict(zip(rows, point, strict=True)),
        dict(zip(rows, linear_total, strict=True)),
        total_of("linear_t"), total_of("cross"),
        *(total_or_none(k) for k in ("rho_t_passes", "rho_w_t", "rho_w_rho", "rho_w_dt", "rho_rho",
                                     "rho_labels")),
    )
