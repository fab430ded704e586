"""Input checks shared by every metric: shapes first, then values.

Every public function of :mod:`compare.metrics` passes its images through
these checks before computing anything, so that a bad input is refused with a
message that names the argument, what was wrong, how many pixels are affected
and where the first one is.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike


class ImageValueError(ValueError):
    """An image given to a metric has the wrong shape or holds invalid values.

    Subclass of :class:`ValueError`; the message names the argument, the
    problem, the number of affected pixels and the index of the first one.
    """


_LAYOUTS = ("(..., 3)", "(P, ..., 3)", "(K, P, ..., 3)")


def _dtype_check(name: str, array: np.ndarray) -> None:
    if not np.issubdtype(array.dtype, np.floating):
        raise TypeError(
            f"{name} must be a floating-point array (float16, float32 or float64), "
            f"got dtype {array.dtype}"
        )


def check_channels(name: str, value: ArrayLike, *, leading: int = 0) -> np.ndarray:
    """Return ``value`` as an array whose last axis holds 3 RGB channels.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        Candidate image, shape ``(..., 3)``.
    leading : int
        Number of leading axes that are not pixel axes (1 for passes
        ``(P, ..., 3)``, 2 for bounce passes ``(K, P, ..., 3)``).

    Returns
    -------
    numpy.ndarray
        The input as an array (not yet converted or copied).
    """
    array = np.asarray(value)
    _dtype_check(name, array)
    if array.ndim < leading + 1 or array.shape[-1] != 3:
        raise ImageValueError(
            f"{name} must have shape {_LAYOUTS[leading]} with 3 RGB channels in its "
            f"last axis, got shape {array.shape}"
        )
    if array.size == 0:
        raise ImageValueError(f"{name} has no pixels (shape {array.shape})")
    return array


def _first_bad(name: str, bad: np.ndarray, what: str, array: np.ndarray) -> None:
    """Raise an :class:`ImageValueError` describing the pixels where ``bad`` holds."""
    count = int(np.count_nonzero(bad))
    first = tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape))
    values = array[first]
    raise ImageValueError(
        f"{name} has {count} pixel{'s' if count != 1 else ''} with {what} "
        f"(first at index {first}: {np.array2string(np.asarray(values, dtype=np.float64), precision=6)})"
    )


def check_values(name: str, array: np.ndarray, *, allow_negative: bool = False,
                 convert: bool = True) -> np.ndarray:
    """Refuse NaN, ±inf and (optionally) negative values; convert to float64.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    array : numpy.ndarray
        Floating-point array of shape ``(..., 3)``.
    allow_negative : bool
        Accept negative values (signed images such as gap components).
    convert : bool
        Return a float64 array (no copy when it already is); with False the
        array is returned as given (large pass stacks are reduced in float64
        without a float64 copy).

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    ImageValueError
        With the count of offending pixels (a pixel is offending when any of
        its channels is) and the index of the first one.
    """
    # Fast path: a float64 sum is finite iff every value is (barring overflow of
    # float64 itself, which the exact check below then clears).
    if not np.isfinite(np.sum(array, dtype=np.float64)):
        finite = np.isfinite(array)
        if not finite.all():
            _first_bad(name, ~finite.all(axis=-1), "NaN or infinite values", array)
    if not allow_negative and array.size and array.min() < 0:
        negative: np.ndarray = (array < 0).any(axis=-1)  # type: ignore[assignment]  # stubs: any(axis) may be bool
        _first_bad(name, negative, "negative radiance", array)
    return np.asarray(array, dtype=np.float64) if convert else array


def check_radiance(name: str, value: ArrayLike) -> np.ndarray:
    """Shape, dtype and value checks for one radiance image ``(..., 3)``; returns float64."""
    return check_values(name, check_channels(name, value))


def check_pair(reference: ArrayLike, test: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Check a reference/test pair: shapes first, then values; returns float64 arrays."""
    ref = check_channels("reference", reference)
    tst = check_channels("test", test)
    if ref.shape != tst.shape:
        raise ImageValueError(
            f"reference and test must have the same shape, got {ref.shape} and {tst.shape}"
        )
    return check_values("reference", ref), check_values("test", tst)


def check_passes(name: str, value: ArrayLike, *, image_shape: tuple[int, ...] | None = None,
                 leading: int = 1, convert: bool = True) -> np.ndarray:
    """Check independent passes ``(P, ..., 3)`` (or ``(K, P, ..., 3)`` with ``leading=2``).

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        Passes, each an unbiased radiance estimate.
    image_shape : tuple of int, optional
        Required shape of one pass, ``(..., 3)``.
    leading : int
        Number of leading (non-pixel) axes: 1 for ``(P, ...)``, 2 for ``(K, P, ...)``.

    convert : bool
        Convert to float64 (see :func:`check_values`).

    Returns
    -------
    numpy.ndarray
        The passes (float64 when ``convert``).
    """
    array = check_channels(name, value, leading=leading)
    passes = array.shape[leading - 1]
    if array.ndim < leading + 2:
        raise ImageValueError(
            f"{name} must hold passes of images, shape {_LAYOUTS[leading]} with at least "
            f"one pixel axis, got shape {array.shape}"
        )
    if passes < 2:
        raise ImageValueError(f"{name} must hold at least 2 independent passes, got {passes}")
    if image_shape is not None and array.shape[leading:] != tuple(image_shape):
        raise ImageValueError(
            f"each pass of {name} must have shape {tuple(image_shape)}, got {array.shape[leading:]}"
        )
    return check_values(name, array, convert=convert)


def check_choice(name: str, value: str, valid: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``valid``; otherwise raise naming the valid ones."""
    if value not in valid:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(repr(v) for v in valid)}")
    return value


def check_confidence(confidence: float) -> float:
    """Confidence level of an interval, strictly between 0 and 1."""
    confidence = float(confidence)
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie strictly between 0 and 1, got {confidence}")
    return confidence


def check_epsilon(epsilon: float) -> float:
    """ε of relMSE, MRSE, SMAPE and the gap's shares: a positive finite radiance, as float."""
    epsilon = float(epsilon)
    if not (np.isfinite(epsilon) and epsilon > 0.0):
        raise ValueError(f"epsilon must be a positive finite radiance, got {epsilon}")
    return epsilon


def check_peak(peak: float) -> float:
    """Peak radiance of PSNR: positive and finite, as float."""
    peak = float(peak)
    if not (np.isfinite(peak) and peak > 0.0):
        raise ValueError(f"peak must be a positive finite radiance, got {peak}")
    return peak
