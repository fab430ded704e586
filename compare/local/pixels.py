"""The pixel filter: a box (the mean of a pixel's samples, as Mitsuba's ``box`` filter) and the object-id vote.

In a JIT variant the box filter is summed in the frame's kernel itself
(:meth:`compare.local.LocalRenderer.render`); :func:`box_filter` is the same
sum on NumPy arrays, in the same order. A pixel's object id is the id most of
its samples see (:func:`majority_unrolled` in a Dr.Jit kernel,
:func:`majority` in NumPy).
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from ..geometry import frozen_array

__all__ = ["UNROLLED_MAJORITY", "box_filter", "majority", "majority_unrolled"]


def box_filter(x: np.ndarray, shape: tuple[int, int], spp: int) -> np.ndarray:
    """The mean over each pixel's ``spp`` samples, summed in the JIT kernel's order, read-only.

    Parameters
    ----------
    x : array_like, (..., H·W·spp) or broadcastable to it
        A value per sample (the samples of a pixel contiguous), e.g. (3, N)
        colours or (N,) scalars.
    shape : (int, int)
        (H, W) of the film.
    spp : int

    Returns
    -------
    ndarray, (H, W, ...) float32
    """
    h, w = shape
    n_pix = h * w
    x = np.asarray(x, dtype=np.float32)
    x = np.broadcast_to(x, x.shape[:-1] + (n_pix * spp,)).reshape(x.shape[:-1] + (n_pix, spp))
    acc = x[..., 0]
    for j in range(1, spp):  # the box filter, summed in the JIT kernel's order
        acc = acc + x[..., j]
    acc = acc * (1.0 / spp)
    return frozen_array(acc.T.reshape((h, w) + acc.shape[:-1]))


#: Up to this many samples per pixel, the object-id vote runs unrolled in a Dr.Jit kernel.
UNROLLED_MAJORITY = 16
_ID_LIMIT = 1 << 20  # object ids above this tie-break as if equal (far more objects than any scene has)


def majority_unrolled(mi: ModuleType, ids: Any, spp: int) -> Any:
    """Per pixel, the id most of its ``spp`` samples carry (ties: non-zero first, then the smaller).

    ``ids`` holds one id per sample, the samples of a pixel contiguous; every
    candidate's count is unrolled (spp² comparisons), for the small sample
    counts of the local renderer.
    """
    import drjit as dr

    if spp == 1:
        return mi.UInt32(ids)
    base = dr.arange(mi.UInt32, dr.width(ids) // spp) * spp
    cand = [dr.gather(mi.UInt32, ids, base + j) for j in range(spp)]
    best, best_score = cand[0], mi.UInt32(0)
    for j in range(spp):
        count = mi.UInt32(0)
        for k in range(spp):
            count += dr.select(cand[j] == cand[k], 1, 0)
        # count first, then an object over the background, then the smaller id
        score = (count * (2 * _ID_LIMIT) + dr.select(cand[j] > 0, _ID_LIMIT, 0)
                 + (_ID_LIMIT - 1 - dr.minimum(cand[j], _ID_LIMIT - 1)))
        better = score > best_score
        best = dr.select(better, cand[j], best)
        best_score = dr.select(better, score, best_score)
    return best


def majority(ids: np.ndarray) -> np.ndarray:
    """The same vote as :func:`majority_unrolled` for ids of shape (P, spp), by sorting each row."""
    s = np.sort(ids.astype(np.int64), axis=1)
    n, k = s.shape
    col = np.broadcast_to(np.arange(k), s.shape)
    new_run = np.ones(s.shape, dtype=bool)
    new_run[:, 1:] = s[:, 1:] != s[:, :-1]
    start = np.maximum.accumulate(np.where(new_run, col, 0), axis=1)
    end_run = np.ones(s.shape, dtype=bool)
    end_run[:, :-1] = new_run[:, 1:]
    end = np.minimum.accumulate(np.where(end_run, col, k - 1)[:, ::-1], axis=1)[:, ::-1]
    count = end - start + 1
    limit = _ID_LIMIT
    score = count * (2 * limit) + (s > 0) * limit + (limit - 1 - np.minimum(s, limit - 1))
    return s[np.arange(n), np.argmax(score, axis=1)]
