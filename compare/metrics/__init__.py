"""Gap metrics: quantify what local illumination misses, with error bars.

Images are float arrays ``(..., 3)`` of linear radiance (Rec. 709 primaries,
Mitsuba units, channels last); ``reference`` comes before ``test`` in every
signature; options are keyword-only; results are float64.

- Image metrics (:mod:`compare.metrics.images`): MSE, RMSE, MAE, relMSE, MRSE,
  SMAPE, PSNR, energy ratio on linear values; SSIM, HDR-/LDR-FLIP, ΔE 2000,
  ΔE ITP on display values under a recorded :class:`DisplayModel`.  One
  registry (:data:`METRICS`) and one dispatcher (:func:`compute`,
  :func:`compute_all`).
- Noise-aware metrics (:mod:`compare.metrics.noise`): noise-corrected errors
  against a reference given as independent passes, confidence intervals, a
  per-pixel significance map.
- The gap decomposition (:mod:`compare.metrics.gap`): :func:`decompose`.
- False-colour pictures (:mod:`compare.metrics.colourmaps`).
"""

from ._checks import ImageValueError
from ._resampling import RESAMPLING_METHODS
from .colourmaps import COLOURMAPS, ColourMappedImage, diverging, false_colour
from .display import ENCODINGS, LUMINANCE_WEIGHTS, TONE_MAPPERS, DisplayModel, luminance
from .gap import COMPONENTS, AmbientFit, GapComponent, GapDecomposition, ObjectInfo, decompose
from .images import (DEFAULT_EPSILON, delta_e_2000, delta_e_itp, energy_ratio, flip_hdr, flip_ldr, mae, mrse,
                     mse, psnr, relmse, rmse, smape, ssim)
from .noise import NOISE_CORRECTABLE, compute_all_with_noise, compute_with_noise, mean_and_standard_error, noise_corrected_mse
from .significance import (CORRECTIONS, NULL_DISTRIBUTIONS, SignificanceMap, significance_from_standard_error,
                           significance_map)
from .registry import METRICS, MetricSpec, compute, compute_all, metric_spec
from .results import Estimate, MetricResult

__all__ = [
    "AmbientFit", "COLOURMAPS", "COMPONENTS", "CORRECTIONS", "ColourMappedImage", "DEFAULT_EPSILON",
    "DisplayModel", "ENCODINGS", "Estimate", "GapComponent", "GapDecomposition", "ImageValueError",
    "LUMINANCE_WEIGHTS", "METRICS", "MetricResult", "MetricSpec", "NOISE_CORRECTABLE", "NULL_DISTRIBUTIONS",
    "ObjectInfo", "RESAMPLING_METHODS", "SignificanceMap", "TONE_MAPPERS", "compute", "compute_all",
    "compute_all_with_noise", "compute_with_noise", "decompose", "delta_e_2000", "delta_e_itp", "diverging",
    "energy_ratio", "false_colour", "flip_hdr", "flip_ldr", "luminance", "mae", "mean_and_standard_error",
    "metric_spec", "mrse", "mse", "noise_corrected_mse", "psnr", "relmse", "rmse",
    "significance_from_standard_error", "significance_map",
    "smape", "ssim",
]
