"""From linear radiance to what a display shows: the display model and the colour spaces.

The display metrics (SSIM, FLIP, ΔE) do not see radiance but the picture a
display would show.  :class:`DisplayModel` states that picture exactly and is
recorded in every display metric's parameters:

==========================  ======================================================
step                        formula
==========================  ======================================================
exposure                    x = 2^exposure · L            (L: radiance, Mitsuba units)
tone mapping                d = T(x) ∈ [0, 1]             (display-linear, relative)
encoding                    e = sRGB_OETF⁻¹(d) ∈ [0, 1]   (``colour.cctf_encoding``)
absolute luminance          d · paper_white  [cd/m²]      (for ICtCp / ΔE ITP)
==========================  ======================================================

Colour spaces follow colour-science's names: the display-linear values are
linear sRGB (ITU-R BT.709 primaries, D65), converted to CIE XYZ with
``colour.RGB_to_XYZ`` and to CIE L*a*b* (D65 white) with ``colour.XYZ_to_Lab``;
ICtCp (ITU-R BT.2100, PQ) from BT.2020 RGB in cd/m² with ``colour.RGB_to_ICtCp``.
"""

from __future__ import annotations

import warnings
from dataclasses import asdict, dataclass
from functools import cached_property

import numpy as np

with warnings.catch_warnings():
    # colour-science warns at import time about optional plotting support.
    warnings.simplefilter("ignore")
    import colour

from ._checks import check_choice

#: Tone mappers known to :class:`DisplayModel`.
TONE_MAPPERS = ("clip", "reinhard", "aces")

#: Encodings known to :class:`DisplayModel` (LDR-FLIP decodes its input as sRGB).
ENCODINGS = ("sRGB",)

#: Rec. 709 / sRGB luminance weights (ITU-R BT.709-6, item 3.2): Y = 0.2126 R + 0.7152 G + 0.0722 B.
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])
LUMINANCE_WEIGHTS.setflags(write=False)

_SRGB = colour.RGB_COLOURSPACES["sRGB"]
_BT2020 = colour.RGB_COLOURSPACES["ITU-R BT.2020"]
#: Linear BT.709 RGB → linear BT.2020 RGB (both D65: no chromatic adaptation).
_MATRIX_709_TO_2020 = np.asarray(colour.matrix_RGB_to_RGB(_SRGB, _BT2020, None), dtype=np.float64)
_MATRIX_709_TO_2020.setflags(write=False)
#: Linear sRGB → CIE XYZ (IEC 61966-2-1, D65), colour-science's matrix.
_MATRIX_SRGB_TO_XYZ = np.asarray(_SRGB.matrix_RGB_to_XYZ, dtype=np.float64)
_MATRIX_SRGB_TO_XYZ.setflags(write=False)


def luminance(image) -> np.ndarray:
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
    x = 0.6 * x
    return np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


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
        (``colour.cctf_encoding``, IEC 61966-2-1).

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

    def tone_map(self, radiance) -> np.ndarray:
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
        x = np.asarray(radiance, dtype=np.float64) * self.scale
        if self.tone_mapper == "clip":
            return np.clip(x, 0.0, 1.0)
        if self.tone_mapper == "reinhard":
            x = np.maximum(x, 0.0)
            return x / (1.0 + x)
        return _aces_narkowicz(np.maximum(x, 0.0))

    def encode(self, radiance) -> np.ndarray:
        """Encoded display values in [0, 1] (sRGB transfer function) of ``radiance``."""
        return np.asarray(colour.cctf_encoding(self.tone_map(radiance), function=self.encoding),
                          dtype=np.float64)

    def to_dict(self) -> dict:
        """The model as plain values, for metric parameters and reports."""
        return asdict(self)


class DisplayImage:
    """One radiance image under one display model, its conversions computed once, on demand.

    Attributes (lazy)
    -----------------
    display_linear : (..., 3) float64 in [0, 1]
    encoded : (..., 3) float64 in [0, 1]
    xyz : (..., 3) CIE XYZ, Y = 1 at display white
    lab : (..., 3) CIE L*a*b*, D65 white, L* in [0, 100]
    ictcp : (..., 3) ITU-R BT.2100 ICtCp (PQ), display white at ``paper_white`` cd/m²
    """

    def __init__(self, radiance: np.ndarray, model: DisplayModel):
        self.radiance = radiance
        self.model = model

    @cached_property
    def display_linear(self) -> np.ndarray:
        return self.model.tone_map(self.radiance)

    @cached_property
    def encoded(self) -> np.ndarray:
        with colour.domain_range_scale("reference"):
            return np.asarray(colour.cctf_encoding(self.display_linear, function=self.model.encoding),
                              dtype=np.float64)

    @cached_property
    def xyz(self) -> np.ndarray:
        # colour.RGB_to_XYZ(display_linear, sRGB) without chromatic adaptation is this
        # product with colour-science's sRGB matrix; written out, it is 4× faster.
        return self.display_linear @ _MATRIX_SRGB_TO_XYZ.T

    @cached_property
    def lab(self) -> np.ndarray:
        with colour.domain_range_scale("reference"):
            return np.asarray(colour.XYZ_to_Lab(self.xyz, _SRGB.whitepoint), dtype=np.float64)

    @cached_property
    def ictcp(self) -> np.ndarray:
        rgb_2020 = (self.display_linear @ _MATRIX_709_TO_2020.T) * self.model.paper_white
        with colour.domain_range_scale("reference"):
            return np.asarray(colour.RGB_to_ICtCp(rgb_2020, method="ITU-R BT.2100-2 PQ"),
                              dtype=np.float64)
