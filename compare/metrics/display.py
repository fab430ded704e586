"""From linear radiance to what a display shows: the display model and the colour spaces.

The display metrics (SSIM, FLIP, ΔE) do not see radiance but the picture a
display would show.  :class:`DisplayModel` states that picture exactly and is
recorded in every display metric's parameters:

==========================  ======================================================
step                        formula
==========================  ======================================================
exposure                    x = 2^exposure · L            (L: radiance, Mitsuba units)
tone mapping                d = T(x) ∈ [0, 1]             (display-linear, relative)
encoding                    e = sRGB_OETF⁻¹(d) ∈ [0, 1]   (:func:`srgb_encode`)
absolute luminance          d · paper_white  [cd/m²]      (for ICtCp / ΔE ITP)
==========================  ======================================================

Colour spaces follow colour-science's names: the display-linear values are
linear sRGB (ITU-R BT.709 primaries, D65), converted to CIE XYZ with
``colour.RGB_to_XYZ`` and to CIE L*a*b* (D65 white) with ``colour.XYZ_to_Lab``;
ICtCp (ITU-R BT.2100, PQ) from BT.2020 RGB in cd/m² with ``colour.RGB_to_ICtCp``.
"""

from __future__ import annotations

import functools
import warnings
from collections.abc import Collection
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_choice

#: Tone mappers known to :class:`DisplayModel`.
TONE_MAPPERS = ("clip", "reinhard", "aces")

#: Encodings known to :class:`DisplayModel` (LDR-FLIP decodes its input as sRGB).
ENCODINGS = ("sRGB",)

#: Rec. 709 / sRGB luminance weights (ITU-R BT.709-6, item 3.2): Y = 0.2126 R + 0.7152 G + 0.0722 B.
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
LUMINANCE_WEIGHTS.setflags(write=False)


def _for_rows(matrix: np.ndarray) -> np.ndarray:
    """Mᵀ, C-contiguous and read-only: ``values @ _for_rows(M)`` applies M to every RGB row of (n, 3)
    values (measured 2.7× faster than ``values @ M.T``, whose transposed view NumPy multiplies slowly)."""
    out = np.ascontiguousarray(matrix.T)
    out.setflags(write=False)
    return out


def srgb_encode(d: ArrayLike) -> np.ndarray:
    """The sRGB encoding of display-linear values d ≥ 0 (IEC 61966-2-1): 12.92·d up to 0.0031308, else
    1.055·d^(1/2.4) − 0.055; float64.

    colour-science's ``cctf_encoding(d, function="sRGB")`` in the same operations (its result bit for bit,
    tests/metrics), without its import: the report's pictures are encoded in a process that computes no
    colour difference.
    """
    x = np.asarray(d, dtype=np.float64)
    return np.where(x <= 0.0031308, x * 12.92, 1.055 * np.power(np.abs(x), 1 / 2.4) * np.sign(x) - 0.055)


@dataclass(frozen=True)
class _Colour:
    """colour-science and the matrices taken from it, imported when a display quantity is first computed
    (its import, 1.3 s with SciPy, is not paid by every process that only renders: each batch worker)."""

    colour: Any
    srgb: Any
    #: Linear sRGB → CIE XYZ (IEC 61966-2-1, D65), colour-science's matrix, for rows.
    rows_srgb_to_xyz: np.ndarray
    #: Linear BT.709 RGB → ICtCp's LMS (BT.2100: BT.2020 RGB → LMS after BT.709 → BT.2020), for rows.
    rows_709_to_ictcp_lms: np.ndarray
    #: PQ-encoded L'M'S' → ICtCp (ITU-R BT.2100-2), colour-science's matrix, for rows.
    rows_ictcp_lms_p_to_ictcp: np.ndarray


@functools.cache
def _colour() -> _Colour:
    with warnings.catch_warnings():
        # colour-science warns at import time about optional plotting support.
        warnings.simplefilter("ignore")
        import colour
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    bt2020 = colour.RGB_COLOURSPACES["ITU-R BT.2020"]
    # linear BT.709 RGB → linear BT.2020 RGB (both D65: no chromatic adaptation)
    to_2020 = np.asarray(colour.matrix_RGB_to_RGB(srgb, bt2020, None), dtype=np.float64)
    ictcp = colour.models.rgb.ictcp
    return _Colour(colour, srgb,
                   _for_rows(np.asarray(srgb.matrix_RGB_to_XYZ, dtype=np.float64)),
                   _for_rows(np.asarray(ictcp.MATRIX_ICTCP_RGB_TO_LMS, dtype=np.float64) @ to_2020),
                   _for_rows(np.asarray(ictcp.MATRIX_ICTCP_LMS_P_TO_ICTCP, dtype=np.float64)))


def channel_mean(values: np.ndarray) -> np.ndarray:
    """Mean over the last axis of 3 channels, as a product with (⅓, ⅓, ⅓), in the input's precision.

    NumPy's ``mean(axis=-1)`` over an axis of length 3 is ~15× slower than
    this product (measured on 65536 pixels); the two agree to rounding.
    """
    return values @ np.full(3, 1.0 / 3.0, dtype=np.result_type(values.dtype, np.float32))


def luminance(image: ArrayLike) -> np.ndarray:
    """Rec. 709 relative luminance of linear RGB values.

    Parameters
    ----------
    image : array_like, shape (..., 3)
        Linear RGB (Rec. 709 primaries), any units; signed values allowed.

    Returns
    -------
    numpy.ndarray, shape (...)
        Y = 0.2126 R + 0.7152 G + 0.0722 B, float64, in the units of ``image``.
    """
    return np.asarray(image, dtype=np.float64) @ LUMINANCE_WEIGHTS


def _aces_narkowicz(x: np.ndarray) -> np.ndarray:
    # Narkowicz's fit of the ACES RRT+ODT (K. Narkowicz, "ACES Filmic Tone
    # Mapping Curve", 2016-01-06): f(x) = x(2.51x + 0.03) / (x(2.43x + 0.59) + 0.14),
    # saturated to [0, 1].  The fit is made for input pre-exposed by 0.6, as in
    # the blog post's note and in NVIDIA FLIP's ACES tone mapper.
    # In place on x (the caller's own float64 array, 0-d included) and one more array: the blockwise
    # conversions call this on every block.
    x *= 0.6
    numerator = np.multiply(x, 2.51, out=np.empty_like(x))
    numerator += 0.03
    numerator *= x
    x *= 2.43 * x + 0.59
    x += 0.14
    numerator /= x
    return np.clip(numerator, 0.0, 1.0, out=numerator)


@dataclass(frozen=True)
class DisplayModel:
    """How linear radiance is shown: exposure, tone mapper, encoding and paper white.

    Parameters
    ----------
    exposure : float
        Exposure in stops; radiance is multiplied by ``2**exposure`` before tone
        mapping.
    tone_mapper : {"clip", "reinhard", "aces"}
        ``"clip"``: min(max(x, 0), 1).  ``"reinhard"``: x / (1 + x) per channel
        (Reinhard et al. 2002, eq. 3, the global operator without white point).
        ``"aces"``: Narkowicz's 2016 fit of the ACES filmic curve applied to
        0.6·x, clamped to [0, 1] (the curve NVIDIA FLIP calls ACES).
    paper_white : float
        Luminance of display white (d = 1) in cd/m²; used where a metric needs
        absolute luminance (ICtCp for ΔE ITP).  Default 100 cd/m² (an SDR
        display).
    encoding : {"sRGB"}
        Transfer function from display-linear to encoded values
        (:func:`srgb_encode`, IEC 61966-2-1).

    Notes
    -----
    Frozen and hashable: it is recorded verbatim (:meth:`to_dict`) in the
    parameters of every display metric, and the report reads it from there.
    """

    exposure: float = 0.0
    tone_mapper: str = "aces"
    paper_white: float = 100.0
    encoding: str = "sRGB"

    def __post_init__(self) -> None:
        check_choice("tone_mapper", self.tone_mapper, TONE_MAPPERS)
        check_choice("encoding", self.encoding, ENCODINGS)
        if not np.isfinite(self.exposure):
            raise ValueError(f"exposure must be a finite number of stops, got {self.exposure}")
        if not (np.isfinite(self.paper_white) and self.paper_white > 0):
            raise ValueError(f"paper_white must be a positive luminance in cd/m², got {self.paper_white}")
        object.__setattr__(self, "exposure", float(self.exposure))
        object.__setattr__(self, "paper_white", float(self.paper_white))

    @property
    def scale(self) -> float:
        """Linear exposure factor ``2**exposure`` (dimensionless)."""
        return float(2.0 ** self.exposure)

    def tone_map(self, radiance: ArrayLike) -> np.ndarray:
        """Display-linear values in [0, 1] (relative to display white) of ``radiance``.

        Parameters
        ----------
        radiance : array_like, shape (..., 3)
            Linear radiance, non-negative.

        Returns
        -------
        numpy.ndarray
            float64, same shape, in [0, 1].
        """
        x = np.array(radiance, dtype=np.float64)  # a copy, changed in place below
        x *= self.scale
        if self.tone_mapper == "clip":
            return np.clip(x, 0.0, 1.0, out=x)
        np.maximum(x, 0.0, out=x)
        if self.tone_mapper == "reinhard":
            return x / (1.0 + x)
        return _aces_narkowicz(x)

    def encode(self, radiance: ArrayLike) -> np.ndarray:
        """Encoded display values in [0, 1] (sRGB transfer function) of ``radiance``."""
        return srgb_encode(self.tone_map(radiance))

    def to_dict(self) -> dict:
        """The model as plain values, for metric parameters and reports."""
        return asdict(self)


class DisplayImage:
    """One radiance image under one display model, its conversions computed once, on demand.

    Layers (each ``(..., 3)`` float64, computed when first read, or together by
    :meth:`prepare`)
    --------------------------------------------------------------------------
    display_linear : in [0, 1]
    encoded : in [0, 1] (the display's transfer function)
    xyz : CIE XYZ, Y = 1 at display white
    lab : CIE L*a*b*, D65 white, L* in [0, 100]
    ictcp : ITU-R BT.2100 ICtCp (PQ), display white at ``paper_white`` cd/m²

    The conversions run block by block of pixels on the metric threads
    (:mod:`compare.metrics._parallel`): every layer asked for in one
    :meth:`prepare` comes from one sweep over the radiance, each block's
    intermediate values staying in cache.
    """

    #: Every layer, in dependency order.
    LAYERS = ("display_linear", "encoded", "xyz", "lab", "ictcp")

    def __init__(self, radiance: np.ndarray, model: DisplayModel) -> None:
        self.radiance = radiance
        self.model = model
        self._layers: dict[str, np.ndarray] = {}

    def prepare(self, names: Collection[str]) -> None:
        """Compute the layers ``names`` not computed yet, in one blockwise sweep."""
        from . import _parallel

        missing = [n for n in self.LAYERS if n in set(names) and n not in self._layers]
        unknown = set(names) - set(self.LAYERS)
        if unknown:
            raise ValueError(f"unknown display layer {sorted(unknown)[0]!r}; valid: {', '.join(self.LAYERS)}")
        if not missing:
            return
        radiance = np.asarray(self.radiance, dtype=np.float64)
        flat = radiance.reshape(-1, 3)
        out = {n: np.empty(flat.shape, dtype=np.float64) for n in missing}

        known = self._layers.get("display_linear")
        known = known.reshape(-1, 3) if known is not None else None

        lib = _colour()
        colour = lib.colour

        def convert(block: slice) -> None:
            d = known[block] if known is not None else self.model.tone_map(flat[block])
            if "display_linear" in out:
                out["display_linear"][block] = d
            if "encoded" in out:
                out["encoded"][block] = srgb_encode(d)
            if "xyz" in out or "lab" in out:
                # colour.RGB_to_XYZ(d, sRGB) without chromatic adaptation is this product
                # with colour-science's sRGB matrix; written out, it is 4× faster.
                xyz = d @ lib.rows_srgb_to_xyz
                if "xyz" in out:
                    out["xyz"][block] = xyz
                if "lab" in out:
                    out["lab"][block] = colour.XYZ_to_Lab(xyz, lib.srgb.whitepoint)
            if "ictcp" in out:
                # colour.RGB_to_ICtCp(BT.2020 RGB in cd/m², method="ITU-R BT.2100-2 PQ") is
                # matrix → PQ (colour's ST 2084 inverse EOTF, 10000 cd/m² peak) → matrix; its matrix
                # products run through einsum, here through BLAS (2× faster; equal to rounding).
                lms = d @ (lib.rows_709_to_ictcp_lms * self.model.paper_white)
                lms_p = colour.models.eotf_inverse_ST2084(lms, 10000)
                out["ictcp"][block] = lms_p @ lib.rows_ictcp_lms_p_to_ictcp

        # colour-science's scale is process-wide: set once here, read by every worker thread.
        with colour.domain_range_scale("reference"):
            _parallel.for_blocks(convert, flat.shape[0])
        for name, layer in out.items():
            self._layers[name] = layer.reshape(radiance.shape)

    def _layer(self, name: str) -> np.ndarray:
        if name not in self._layers:
            self.prepare((name,))
        return self._layers[name]

    @property
    def display_linear(self) -> np.ndarray:
        return self._layer("display_linear")

    @property
    def encoded(self) -> np.ndarray:
        return self._layer("encoded")

    @property
    def xyz(self) -> np.ndarray:
        return self._layer("xyz")

    @property
    def lab(self) -> np.ndarray:
        return self._layer("lab")

    @property
    def ictcp(self) -> np.ndarray:
        return self._layer("ictcp")
