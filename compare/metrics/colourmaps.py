"""False-colour pictures of per-pixel maps for the report, as uint8 RGB images.

Two maps, each a small table interpolated linearly in sRGB-encoded values:

- ``"magma"`` (perceptually uniform, sequential; the map FLIP uses for its
  error images): 17 samples (indices 0, 16, …, 240, 255) of matplotlib's
  256-entry table by Smith and van der Walt (2015, CC0).
- ``"rdbu"`` (diverging blue–white–red for signed maps): ColorBrewer's
  11-class RdBu (Harrower and Brewer 2003), reversed so that negative values
  are blue, with its central class set to pure white.

The range used is always returned with the picture (:class:`ColourMappedImage`),
so a report can draw the colour bar; diverging ranges are symmetric about 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._checks import check_choice

# (position in [0, 1], sRGB-encoded r, g, b in [0, 1])
_MAGMA = np.array([
    (0 / 255, 0.001462, 0.000466, 0.013866),
    (16 / 255, 0.039608, 0.031090, 0.133515),
    (32 / 255, 0.113094, 0.065492, 0.276784),
    (48 / 255, 0.211718, 0.061992, 0.418647),
    (64 / 255, 0.316654, 0.071690, 0.485380),
    (80 / 255, 0.414709, 0.110431, 0.504662),
    (96 / 255, 0.512831, 0.148179, 0.507648),
    (112 / 255, 0.613617, 0.181811, 0.498536),
    (128 / 255, 0.716387, 0.214982, 0.475290),
    (144 / 255, 0.816914, 0.255895, 0.436461),
    (160 / 255, 0.904281, 0.319610, 0.388137),
    (176 / 255, 0.960949, 0.418323, 0.359630),
    (192 / 255, 0.986700, 0.535582, 0.382210),
    (208 / 255, 0.996096, 0.653659, 0.446213),
    (224 / 255, 0.996898, 0.769591, 0.534892),
    (240 / 255, 0.992440, 0.884330, 0.640099),
    (255 / 255, 0.987053, 0.991438, 0.749504),
])
_MAGMA.setflags(write=False)

_RDBU_HEX = ("053061", "2166ac", "4393c3", "92c5de", "d1e5f0", "ffffff",
             "fddbc7", "f4a582", "d6604d", "b2182b", "67001f")
_RDBU = np.array([(i / 10.0, *(int(h[j:j + 2], 16) / 255.0 for j in (0, 2, 4)))
                  for i, h in enumerate(_RDBU_HEX)])
_RDBU.setflags(write=False)

#: Colour maps by name.
COLOURMAPS = ("magma", "rdbu")


@dataclass(frozen=True)
class ColourMappedImage:
    """A false-colour picture and the range it shows.

    Attributes
    ----------
    image : numpy.ndarray of uint8, shape (..., 3)
        sRGB-encoded picture (read-only).
    vmin, vmax : float
        Values mapped to the first and last colour (in the map's units; for a
        logarithmic map, the values themselves, not their logarithms).
    colourmap : str
        ``"magma"`` or ``"rdbu"``.
    scale : {"linear", "log"}
        How values were spaced between ``vmin`` and ``vmax``.
    """

    image: np.ndarray
    vmin: float
    vmax: float
    colourmap: str
    scale: str = "linear"

    def __post_init__(self) -> None:
        self.image.setflags(write=False)

    def to_dict(self) -> dict:
        """The range and map, for the report's colour bar."""
        return {"vmin": float(self.vmin), "vmax": float(self.vmax), "colourmap": self.colourmap,
                "scale": self.scale}


def _lookup(table: np.ndarray, t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    rgb = np.stack([np.interp(t, table[:, 0], table[:, 1 + c]) for c in range(3)], axis=-1)
    return np.rint(rgb * 255.0).astype(np.uint8)


def _values(values: ArrayLike) -> np.ndarray:
    v = np.asarray(values, dtype=np.float64)
    if not np.isfinite(v).all():
        bad = ~np.isfinite(v)
        first = tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), v.shape))
        raise ValueError(f"values have {int(bad.sum())} NaN or infinite entries (first at index {first})")
    return v


def false_colour(values: ArrayLike, *, vmin: float | None = None, vmax: float | None = None,
                 colourmap: str = "magma", log: bool = False) -> ColourMappedImage:
    """Sequential false-colour picture of a scalar map.

    Parameters
    ----------
    values : array_like, shape (...)
        Scalar per-pixel values (e.g. a metric's map or a luminance), finite.
    vmin, vmax : float, optional
        Range shown; default the data's minimum and maximum (for ``log``, the
        smallest positive value).  Values outside are clamped.
    colourmap : {"magma", "rdbu"}
        Colour table.
    log : bool
        Space colours logarithmically (values ≤ 0 show as ``vmin``).

    Returns
    -------
    ColourMappedImage
        uint8 picture of shape ``values.shape + (3,)`` and the range used.
    """
    check_choice("colourmap", colourmap, COLOURMAPS)
    v = _values(values)
    table = _MAGMA if colourmap == "magma" else _RDBU
    if log:
        positive = v[v > 0]
        lo = float(vmin) if vmin is not None else (float(positive.min()) if positive.size else 1.0)
        hi = float(vmax) if vmax is not None else (float(positive.max()) if positive.size else 1.0)
        if not (lo > 0 and hi > 0):
            raise ValueError(f"a logarithmic map needs a positive range, got [{lo}, {hi}]")
        x, a, b = np.log(np.maximum(v, lo)), np.log(lo), np.log(hi)
    else:
        lo = float(vmin) if vmin is not None else (float(v.min()) if v.size else 0.0)
        hi = float(vmax) if vmax is not None else (float(v.max()) if v.size else 1.0)
        x, a, b = v, lo, hi
    if not hi >= lo:
        raise ValueError(f"vmax must be >= vmin, got [{lo}, {hi}]")
    t = (x - a) / (b - a) if b > a else np.zeros_like(x)
    return ColourMappedImage(_lookup(table, t), lo, hi, colourmap, "log" if log else "linear")


def diverging(values: ArrayLike, *, limit: float | None = None) -> ColourMappedImage:
    """Blue–white–red picture of a signed scalar map, with a symmetric range.

    Parameters
    ----------
    values : array_like, shape (...)
        Signed per-pixel values (e.g. the luminance of a gap component), finite.
    limit : float, optional
        Values −limit and +limit map to the darkest blue and red; default
        max |values| (1 when all are 0).  Values beyond are clamped.

    Returns
    -------
    ColourMappedImage
        uint8 picture; ``vmin = -limit``, ``vmax = +limit``; 0 is white.
    """
    v = _values(values)
    if limit is None:
        limit = float(np.abs(v).max()) if v.size else 0.0
        if limit == 0.0:
            limit = 1.0
    limit = float(limit)
    if not (np.isfinite(limit) and limit > 0):
        raise ValueError(f"limit must be positive and finite, got {limit}")
    return ColourMappedImage(_lookup(_RDBU, 0.5 + 0.5 * v / limit), -limit, limit, "rdbu", "linear")
