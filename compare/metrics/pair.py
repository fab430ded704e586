"""A checked reference/test pair and what its image metrics share: one sweep of linear terms, display conversions.

:func:`compare.metrics.compute_all` hands one :class:`Pair` to every kernel,
so that the difference image, the linear metrics' per-value terms and each
display conversion are computed once.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np
from numpy.typing import ArrayLike

from . import _parallel
from . import display as _display
from ._checks import check_pair
from .display import DisplayImage, DisplayModel

__all__ = ["DEFAULT_EPSILON", "Pair"]

#: Default ε of relMSE, MRSE and SMAPE (radiance units).
DEFAULT_EPSILON = 1e-2


class Pair:
    """A checked reference/test pair with shared intermediate results, computed once.

    Used by :func:`compare.metrics.compute_all` so that the difference image and
    the colour conversions are computed once for all metrics.
    """

    def __init__(self, reference: ArrayLike, test: ArrayLike, *, checked: bool = False) -> None:
        self.reference: np.ndarray
        self.test: np.ndarray
        if checked:
            assert isinstance(reference, np.ndarray) and isinstance(test, np.ndarray)  # checked arrays, as said
            self.reference, self.test = reference, test
        else:
            self.reference, self.test = check_pair(reference, test)
        self._display: dict[DisplayModel, tuple[DisplayImage, DisplayImage]] = {}
        self._terms: dict[tuple, tuple] = {}  # (term, ε or None) → (mean, per-pixel map)

    #: The linear metrics' per-value terms (see :meth:`terms`).
    TERMS = ("sq", "abs", "rel", "mrse", "smape", "energy")

    def terms(self, names: Collection[str] = TERMS, epsilon: float = DEFAULT_EPSILON) -> dict[str, tuple]:
        """Linear metrics' per-value terms: name → (mean over every value, per-pixel mean over channels).

        ``sq`` (x − r)², ``abs`` |x − r|, ``rel`` (x − r)²/(r² + ε), ``mrse``
        (x − r)²/(r + ε)², ``smape`` |x − r|/(x + r + ε); and ``energy`` →
        (Σ Y(r), Σ Y(x)).  The terms ``names`` not computed yet come from one
        blockwise sweep (on the metric threads); :func:`compare.metrics.compute_all`
        asks for all it needs at once.
        """
        def key(term):  # only relMSE's, MRSE's and SMAPE's terms depend on ε
            return (term, epsilon) if term in ("rel", "mrse", "smape") else (term, None)

        missing = [k for k in self.TERMS if k in names and key(k) not in self._terms]
        if missing:
            self._terms.update({key(k): v for k, v in self._sweep_terms(missing, epsilon).items()})
        return {k: self._terms[key(k)] for k in self.TERMS if key(k) in self._terms}

    def _sweep_terms(self, names: list[str], epsilon: float) -> dict:
        shape = self.reference.shape
        r_all, x_all = self.reference.reshape(-1, 3), self.test.reshape(-1, 3)
        n = r_all.shape[0]
        images = [k for k in names if k != "energy"]
        maps = {k: np.empty(n) for k in images}

        def block(b: slice) -> np.ndarray:
            r, x = r_all[b], x_all[b]
            d = x - r
            sums = np.empty(len(images) + 2)
            sq = d * d if {"sq", "rel", "mrse"} & set(images) else None
            ad = np.abs(d) if {"abs", "smape"} & set(images) else None
            for i, k in enumerate(images):
                base = sq if k in ("sq", "rel", "mrse") else ad
                assert base is not None  # computed above for the terms that read it
                if k in ("sq", "abs"):
                    term = base
                elif k == "rel":
                    term = base / (r * r + epsilon)
                elif k == "mrse":
                    shifted = r + epsilon
                    term = base / (shifted * shifted)
                else:
                    term = base / (x + r + epsilon)
                per_pixel = _display.channel_mean(term)
                sums[i] = per_pixel.sum()
                maps[k][b] = per_pixel
            if "energy" in names:
                sums[-2], sums[-1] = (r @ _display.LUMINANCE_WEIGHTS).sum(), (x @ _display.LUMINANCE_WEIGHTS).sum()
            return sums

        total = np.sum(_parallel.for_blocks(block, n), axis=0)
        out: dict = {k: (float(total[i]) / n, maps[k].reshape(shape[:-1])) for i, k in enumerate(images)}
        if "energy" in names:
            out["energy"] = (float(total[-2]), float(total[-1]))
        return out

    @property
    def mse(self) -> float:
        """Mean squared error of the pair (its ``sq`` term)."""
        return self.terms(("sq",))["sq"][0]

    def with_reference(self, reference: np.ndarray) -> Pair:
        """The pair of another (checked) reference with this test image, sharing the test's display conversions."""
        other = Pair(reference, self.test, checked=True)
        other._display = {model: (DisplayImage(reference, model), images[1]) for model, images in self._display.items()}
        return other

    def display(self, model: DisplayModel, layers: Collection[str] = ()) -> tuple[DisplayImage, DisplayImage]:
        """The pair under ``model`` (conversions cached per model); ``layers`` are computed now, in one sweep."""
        if not isinstance(model, DisplayModel):
            raise TypeError(f"display must be a DisplayModel, got {type(model).__name__}")
        if model not in self._display:
            self._display[model] = (DisplayImage(self.reference, model), DisplayImage(self.test, model))
        for image in self._display[model]:
            image.prepare(layers)
        return self._display[model]
