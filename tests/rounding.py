"""Rounding bounds for tolerances derived from the arithmetic (Higham, *Accuracy and Stability of Numerical
Algorithms*, §3.1): n roundings of unit roundoff u move a value by at most γ_n = n·u/(1 − n·u) relative."""

from __future__ import annotations

import numpy as np

#: Unit roundoff of float64 and float32 (half the machine epsilon).
U64 = float(np.finfo(np.float64).eps) / 2
U32 = float(np.finfo(np.float32).eps) / 2


def gamma(n: int, u: float = U64) -> float:
    """γ_n = n·u/(1 − n·u): the relative bound of n roundings (float64 unless ``u`` says otherwise)."""
    return n * u / (1.0 - n * u)


def gamma32(n: int) -> float:
    """γ_n of float32."""
    return gamma(n, U32)
