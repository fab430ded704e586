"""The significance map: where a test image differs from a noisy reference beyond the reference's noise.

Per pixel and channel, z = |x − r̄| / s; two-sided p-values from Student's t
with P − 1 degrees of freedom (s is itself estimated from P passes; pass
``null_distribution="normal"`` for the plain z-test), corrected for the
3·N tests by Benjamini–Hochberg (default: controls the expected share of
false discoveries among flagged pixels, and the chance of any false flag
when nothing differs) or Šidák (controls the chance of any false flag,
as in Mitsuba's own image tests).  A pixel is flagged when any of its
channels is.  The standard error is floored at the float32 resolution of
the values (:data:`ROUNDING_RESOLUTION`), so that noise-free pixels do not
flag rounding differences between two renderers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_channels, check_choice, check_pair, check_values
from ._noise_sweep import check_noise_inputs, difference_standard_error
from .results import freeze

__all__ = ["CORRECTIONS", "NULL_DISTRIBUTIONS", "ROUNDING_RESOLUTION", "SignificanceMap",
           "significance_from_standard_error", "significance_map"]

#: Multiple-comparison corrections of :func:`significance_map`.
CORRECTIONS = ("fdr_bh", "sidak", "none")

#: Relative resolution below which two images are taken to agree (8 float32 ulp): the significance map's
#: standard error is at least this times |r̄| + |x|.
ROUNDING_RESOLUTION = 8.0 * float(np.finfo(np.float32).eps)

#: Null distributions of the per-pixel statistic.
NULL_DISTRIBUTIONS = ("t", "normal")


@dataclass(frozen=True)
class SignificanceMap:
    """Where the test image differs from a noisy reference beyond its noise.

    Attributes
    ----------
    significant : numpy.ndarray of bool, shape (...)
        Pixels where at least one channel's difference is significant after the
        multiple-comparison correction.
    z : numpy.ndarray, shape (...)
        Largest |x − r̄| / s over the channels, s never below the rounding
        floor :data:`ROUNDING_RESOLUTION` · (|r̄| + |x|).
    threshold : float
        Uncorrected two-sided p-value at or below which a test was flagged
        (−1 when none can be).
    count : int
        Number of flagged pixels.
    fraction : float
        ``count`` / number of pixels.
    parameters : Mapping
        alpha, correction, null distribution, degrees of freedom, number of tests.
    """

    significant: np.ndarray
    z: np.ndarray
    threshold: float
    count: int
    fraction: float
    parameters: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "parameters", freeze(self.parameters))
        for key in ("significant", "z"):
            getattr(self, key).setflags(write=False)

    @property
    def p_value(self) -> np.ndarray:
        """Smallest uncorrected two-sided p-value over the channels, per pixel (computed on access)."""
        return _two_sided_p(self.z, self.parameters["degrees_of_freedom"])

    @property
    def explained_by_noise(self) -> bool:
        """True when no pixel differs significantly."""
        return self.count == 0


def _two_sided_p(z: np.ndarray, degrees_of_freedom: int | None) -> np.ndarray:
    from scipy import special

    if degrees_of_freedom is None:
        return 2.0 * special.ndtr(-z)
    return 2.0 * special.stdtr(degrees_of_freedom, -z)


def _critical_z(alpha: float, degrees_of_freedom: int | None) -> float:
    """|z| at which the two-sided p-value equals ``alpha``."""
    from scipy import special

    if degrees_of_freedom is None:
        return float(-special.ndtri(alpha / 2.0))
    return float(-special.stdtrit(degrees_of_freedom, alpha / 2.0))


def _bh_critical_z(z: np.ndarray, alpha: float, m: int, dof: int | None) -> float | None:
    """Benjamini–Hochberg over the m tests of statistics ``z``, without a p-value per test.

    BH flags the k* smallest p-values, k* the largest k with p_(k) ≤ k·α/m.
    Let C_0 = #{p ≤ α} and C_{j+1} = #{p ≤ C_j·α/m}: the C_j decrease, and
    k* ≤ C_j for every j (p_(k*) ≤ k*·α/m ≤ C_j·α/m puts the k* smallest below
    C_j·α/m), while at the fixed point C = #{p ≤ C·α/m} the C-th smallest p is
    ≤ C·α/m, so k* = C.  Each step is one critical value and one count.
    Returns the smallest flagged |z| (None when nothing is flagged).
    """
    count = int(np.count_nonzero(z >= _critical_z(alpha, dof)))
    while count > 0:
        critical = _critical_z(count * alpha / m, dof)
        flagged = z >= critical
        new = int(np.count_nonzero(flagged))
        if new == count:
            return float(z[flagged].min())
        count = new
    return None


def significance_map(reference_passes: ArrayLike, test: ArrayLike | None = None, *,
                     test_passes: ArrayLike | None = None, alpha: float = 0.05,
                     correction: str = "fdr_bh", null_distribution: str = "t") -> SignificanceMap:
    """Per-pixel test of |test − reference| against its standard error.

    Parameters
    ----------
    reference_passes : array_like, shape (P, ..., 3)
        P ≥ 2 independent passes of the reference, linear radiance.
    test : array_like, shape (..., 3)
        Deterministic test image, linear radiance.
    test_passes : array_like, shape (P, ..., 3), optional
        Instead of ``test``: P passes of a noisy test image.  The statistic is
        then the paired one: the standard error of x̄ − r̄ from the P paired
        differences x_p − r_p (valid whether the two are correlated or not).
    alpha : float
        Level of the family of tests (false discovery rate for ``"fdr_bh"``,
        family-wise error rate for ``"sidak"``, per test for ``"none"``), in (0, 1).
    correction : {"fdr_bh", "sidak", "none"}
        Multiple-comparison correction over the 3·N pixel-channel tests;
        default Benjamini–Hochberg.
    null_distribution : {"t", "normal"}
        Distribution of z under "no difference": Student's t with P − 1
        degrees of freedom (default, since s is estimated from the passes) or
        the standard normal (the classic z-test, right for many passes).

    Returns
    -------
    SignificanceMap
    """
    check_choice("null distribution", null_distribution, NULL_DISTRIBUTIONS)
    passes, tst, noisy_test = check_noise_inputs(reference_passes, test, test_passes)
    n = passes.shape[0]
    mean, test_mean, se = difference_standard_error(passes, tst, noisy_test)
    assert test_mean is not None  # a test was given
    return _significance(mean, se, test_mean, n - 1 if null_distribution == "t" else None, n, alpha, correction)


def significance_from_standard_error(reference: ArrayLike, test: ArrayLike, *, standard_error: ArrayLike,
                                     passes: int | None = None,
                                     alpha: float = 0.05, correction: str = "fdr_bh") -> SignificanceMap:
    """:func:`significance_map` from a reference mean and its standard error (e.g. read back from an EXR).

    Parameters
    ----------
    reference : array_like, shape (..., 3)
        Mean of the reference passes, linear radiance.
    test : array_like, shape (..., 3)
        Deterministic test image, linear radiance.
    standard_error : array_like, shape (..., 3)
        Standard error of ``reference`` per pixel and channel (std / √P), same units, ≥ 0.
    passes : int, optional
        Number of passes P behind ``standard_error``: the null distribution is
        Student's t with P − 1 degrees of freedom; without it, the standard
        normal (a z-test, right when P is large).
    alpha, correction
        As for :func:`significance_map`.

    Returns
    -------
    SignificanceMap
    """
    ref, tst = check_pair(reference, test)
    se = check_channels("standard_error", standard_error)
    if se.shape != ref.shape:
        raise ValueError(f"standard_error must have the shape of reference {ref.shape}, got {se.shape}")
    se = check_values("standard_error", se)
    if passes is not None and (int(passes) != passes or passes < 2):
        raise ValueError(f"passes must be an integer >= 2, got {passes}")
    passes = int(passes) if passes is not None else None
    return _significance(ref, se, tst, passes - 1 if passes is not None else None, passes, alpha, correction)


def _significance(mean: np.ndarray, se: np.ndarray, tst: np.ndarray, dof: int | None, passes: int | None,
                  alpha: float, correction: str) -> SignificanceMap:
    """The test itself: dof None for the normal null, else Student's t with ``dof`` degrees of freedom."""
    check_choice("correction", correction, CORRECTIONS)
    alpha = float(alpha)
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must lie strictly between 0 and 1, got {alpha}")
    diff = np.abs(tst - mean)
    # The standard error is never taken below the float32 resolution of the values compared: two
    # renderers agree to rounding, not bit for bit, and a pixel without noise (a delta light on a flat
    # floor: every pass the same) would otherwise flag any rounding difference as infinitely significant.
    floor = ROUNDING_RESOLUTION * (np.abs(mean) + np.abs(tst))
    se = np.maximum(se, floor)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(se > 0.0, diff / se, 0.0)  # se = 0 only where both values are 0
    m = z.size
    # Every correction flags the tests whose p-value is at or below a threshold, i.e. whose z is at or
    # above a critical value: no p-value per test is needed.
    if correction == "fdr_bh":
        critical = _bh_critical_z(z, alpha, m, dof)
        threshold = -1.0 if critical is None else float(_two_sided_p(np.asarray(critical), dof))
    else:
        threshold = float(-np.expm1(np.log1p(-alpha) / m)) if correction == "sidak" else alpha
        critical = _critical_z(threshold, dof)
    flagged = z >= critical if critical is not None else np.zeros(z.shape, dtype=bool)
    significant: np.ndarray = flagged.any(axis=-1)  # type: ignore[assignment]  # stubs: any(axis) may be bool
    count = int(np.count_nonzero(significant))
    pixels = max(significant.size, 1)
    return SignificanceMap(significant, z.max(axis=-1), threshold, count, count / pixels,
                           {"alpha": alpha, "correction": correction,
                            "null_distribution": "t" if dof is not None else "normal",
                            "degrees_of_freedom": dof, "tests": m, "passes": passes})
