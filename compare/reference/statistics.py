"""The reference's noise statistics: means and standard errors over independent passes, the error measures.

The passes of a reference render are independent (different seeds, TEA-
scrambled streams), so the mean over P passes has the standard error std/√P
per pixel (std over passes, ddof = 1). The convergence measures that
:meth:`compare.reference.ReferenceRenderer.render` compares with a target
error are :func:`image_mean_rse` and :func:`pixel_rms_rse`, updated pass by
pass by :class:`RunningError`.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ERROR_MEASURES", "STDERR_RESOLUTION", "RunningError", "image_mean_rse", "mean_and_stderr", "pass_seed",
           "pixel_rms_rse", "stderr_bits", "stored_stderr"]

#: Names of the built-in convergence measures (see :func:`image_mean_rse`, :func:`pixel_rms_rse`).
ERROR_MEASURES = ("image-mean", "pixel-rms")


def mean_and_stderr(passes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean over the first axis and its standard error std/√P (ddof = 1), float32.

    Parameters
    ----------
    passes : ndarray, (P, ...)
        P ≥ 2 independent estimates.
    """
    passes = np.asarray(passes)
    if passes.ndim < 1 or passes.shape[0] < 2:
        raise ValueError(f"a standard error needs at least 2 passes; got shape {passes.shape}")
    p = passes.shape[0]
    mean = passes.mean(axis=0, dtype=np.float64)
    std = passes.std(axis=0, ddof=1, dtype=np.float64)
    return mean.astype(np.float32), (std / math.sqrt(p)).astype(np.float32)


#: How finely a stored standard error resolves its own uncertainty: rounding it for storage moves it by less
#: than this fraction of the standard error's own sampling spread (:func:`stored_stderr`).
STDERR_RESOLUTION = 0.01


def stderr_bits(passes: int) -> int:
    """The mantissa bits a standard error over ``passes`` passes keeps in storage (at most float32's 23).

    The standard error s of P passes is itself an estimate: its relative
    spread is about 1/√(2(P − 1)) (for normal pass means; 41 % for 4 passes,
    9 % for 64).  Its digits below that are sampling noise.  Kept to m
    mantissa bits, s moves by less than 2⁻ᵐ of itself; m is the fewest bits
    with 2⁻ᵐ ≤ :data:`STDERR_RESOLUTION`/√(2(P − 1)): 8 bits for 4 passes,
    11 for 64.
    """
    spread = 1.0 / math.sqrt(2.0 * (max(int(passes), 2) - 1))
    return min(23, math.ceil(math.log2(1.0 / (STDERR_RESOLUTION * spread))))


def stored_stderr(stderr: np.ndarray, passes: int) -> np.ndarray:
    """A standard-error image as it is stored: float32, each value rounded *up* to :func:`stderr_bits` bits.

    Rounding up keeps every interval and significance test at least as wide
    as computed (never below the rounding floor of
    :func:`compare.comparison.measure.rounding_floor`), and the zeroed low
    bits pack to nothing: the standard errors, two fifths of the report's
    data, take about half the bytes (docs/design.md §5).  Zero, non-finite
    and subnormal values (below 2⁻¹²⁶: fewer bits than that to start with)
    and values that would round to infinity are kept as they are.
    """
    a = np.array(stderr, dtype=np.float32)
    drop = 23 - stderr_bits(passes)
    if drop <= 0 or a.size == 0:
        return a
    bits = a.view(np.uint32)
    mask = np.uint32((1 << drop) - 1)
    up = ((bits.astype(np.uint64) + int(mask)) & ~np.uint64(mask)).astype(np.uint32)  # positive floats: bits order
    keep = ~np.isfinite(a) | (a <= 0) | (bits < np.uint32(1 << 23)) | ~np.isfinite(up.view(np.float32))
    return np.where(keep, bits, up).view(np.float32)


def image_mean_rse(passes: np.ndarray) -> float:
    """Relative standard error of the image mean (over pixels and channels), from P ≥ 2 passes.

    m_p is the mean of pass p over every pixel and channel; the result is
    std_p(m_p) / √P / |mean_p(m_p)| (ddof = 1). 0 for an exactly black image,
    inf when the mean is 0 but the passes differ.
    """
    passes = np.asarray(passes)
    if passes.shape[0] < 2:
        return math.inf
    m = passes.reshape(passes.shape[0], -1).mean(axis=1, dtype=np.float64)
    se = float(m.std(ddof=1) / math.sqrt(m.size))
    mu = abs(float(m.mean()))
    if mu == 0.0:
        return 0.0 if se == 0.0 else math.inf
    return se / mu


def pixel_rms_rse(passes: np.ndarray) -> float:
    """Per-pixel noise relative to the image's brightness: √(mean over pixels of stderr²) / |image mean|.

    A stricter measure than :func:`image_mean_rse` (it does not average the
    noise of different pixels away): the RMS per-pixel standard error over
    pixels and channels, divided by the mean radiance of the image.
    """
    passes = np.asarray(passes)
    if passes.shape[0] < 2:
        return math.inf
    p = passes.shape[0]
    var = passes.reshape(p, -1).var(axis=0, ddof=1, dtype=np.float64) / p
    mu = abs(float(passes.mean(dtype=np.float64)))
    rms = float(math.sqrt(var.mean()))
    if mu == 0.0:
        return 0.0 if rms == 0.0 else math.inf
    return rms / mu


def pass_seed(seed: int, index: int) -> int:
    """The Mitsuba seed of pass ``index`` of a run seeded with ``seed`` (a 32-bit integer).

    Derived with NumPy's ``SeedSequence(seed, spawn_key=(index,))``, so that runs
    with nearby seeds share no pass (``seed + index`` would: pass 1 of seed 0 is
    pass 0 of seed 1).
    """
    return int(np.random.SeedSequence(int(seed), spawn_key=(int(index),)).generate_state(1, np.uint32)[0])


class RunningError:
    """The built-in error measures, updated pass by pass in O(pixels) (Welford's running variance).

    Gives the same values as :func:`image_mean_rse` / :func:`pixel_rms_rse` on the
    stacked passes, without rereading every pass after each new one.
    """

    def __init__(self, measure: str | None, shape: tuple[int, int]) -> None:
        self.measure = measure
        self.n = 0
        self.pass_means: list[float] = []
        if measure == "pixel-rms":
            self.mean = np.zeros(shape + (3,), np.float64)
            self.m2 = np.zeros(shape + (3,), np.float64)

    def add(self, image: np.ndarray) -> None:
        self.n += 1
        if self.measure == "image-mean":
            self.pass_means.append(float(image.mean(dtype=np.float64)))
        elif self.measure == "pixel-rms":
            x = image.astype(np.float64)
            delta = x - self.mean
            self.mean += delta / self.n
            self.m2 += delta * (x - self.mean)

    def value(self) -> float:
        if self.n < 2:
            return math.inf
        if self.measure == "image-mean":
            return image_mean_rse(np.asarray(self.pass_means)[:, None])
        var_of_mean = self.m2 / (self.n - 1) / self.n
        rms = float(math.sqrt(var_of_mean.mean()))
        mu = abs(float(self.mean.mean()))
        if mu == 0.0:
            return 0.0 if rms == 0.0 else math.inf
        return rms / mu

