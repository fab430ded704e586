"""Gap metrics: quantify what local illumination misses, with error bars.

Images are float arrays ``(..., 3)`` of linear radiance (Rec. 709 primaries,
Mitsuba units, channels last); ``reference`` comes before ``test`` in every
signature; options are keyword-only; results are float64.

- Image metrics (:mod:`compare.metrics.images`, gathering
  :mod:`~compare.metrics.linear` and :mod:`~compare.metrics.display_metrics`):
  MSE, RMSE, MAE, relMSE, MRSE, SMAPE, PSNR, energy ratio on linear values;
  SSIM, HDR-/LDR-FLIP, ΔE 2000, ΔE ITP on display values under a recorded
  :class:`DisplayModel`.  One registry (:data:`METRICS`, :func:`register_metric`)
  and one dispatcher (:func:`compute`, :func:`compute_all`).
- Noise-aware metrics (:mod:`compare.metrics.noise`): noise-corrected errors
  against a reference given as independent passes, confidence intervals; a
  per-pixel significance map (:mod:`compare.metrics.significance`).
- The gap decomposition (:mod:`compare.metrics.gap`): :func:`decompose`, over
  the components of one registry (:mod:`compare.metrics.components`:
  :data:`COMPONENTS`, :func:`register_component`).
- False-colour pictures (:mod:`compare.metrics.colourmaps`).

What the report shows for a name (a component, a summary, a metric) comes from
the registries: :func:`titles`, :func:`help_texts`, :func:`key_names`,
:func:`map_ranges`, :func:`pipeline_metrics`.
"""

from ._checks import ImageValueError
from ._resampling import RESAMPLING_METHODS
from .colourmaps import COLOURMAPS, ColourMappedImage, diverging, false_colour
from .components import (
                         COMPONENTS,
                         IMAGES,
                         SUMMARIES,
                         Component,
                         ComponentSpec,
                         SummarySpec,
                         components_for,
                         help_texts,
                         key_names,
                         register_component,
                         titles,
                         unregister_component,
)
from .display import ENCODINGS, LUMINANCE_WEIGHTS, TONE_MAPPERS, DisplayModel, luminance
from .gap import AmbientFit, GapComponent, GapDecomposition, ObjectInfo, decompose
from .images import (
                         DEFAULT_EPSILON,
                         delta_e_2000,
                         delta_e_itp,
                         energy_ratio,
                         flip_hdr,
                         flip_ldr,
                         mae,
                         mrse,
                         mse,
                         psnr,
                         relmse,
                         rmse,
                         smape,
                         ssim,
)
from .noise import (
                         NOISE_CORRECTABLE,
                         compute_all_with_noise,
                         compute_with_noise,
                         mean_and_standard_error,
                         noise_corrected_mse,
)
from .registry import (
                         METRICS,
                         MetricSpec,
                         compute,
                         compute_all,
                         map_ranges,
                         metric_spec,
                         pipeline_metrics,
                         register_metric,
                         unregister_metric,
)
from .results import Estimate, MetricResult
from .significance import (
                         CORRECTIONS,
                         NULL_DISTRIBUTIONS,
                         SignificanceMap,
                         significance_from_standard_error,
                         significance_map,
)

__all__ = [
    "AmbientFit", "COLOURMAPS", "COMPONENTS", "CORRECTIONS", "ColourMappedImage", "Component", "ComponentSpec",
    "DEFAULT_EPSILON", "DisplayModel", "ENCODINGS", "Estimate", "GapComponent", "GapDecomposition", "IMAGES",
    "ImageValueError", "LUMINANCE_WEIGHTS", "METRICS", "MetricResult", "MetricSpec", "NOISE_CORRECTABLE",
    "NULL_DISTRIBUTIONS", "ObjectInfo", "RESAMPLING_METHODS", "SUMMARIES", "SignificanceMap", "SummarySpec",
    "TONE_MAPPERS", "components_for", "compute", "compute_all", "compute_all_with_noise", "compute_with_noise",
    "decompose", "delta_e_2000", "delta_e_itp", "diverging", "energy_ratio", "false_colour", "flip_hdr", "flip_ldr",
    "help_texts", "key_names", "luminance", "mae", "map_ranges", "mean_and_standard_error", "metric_spec", "mrse",
    "mse", "noise_corrected_mse", "pipeline_metrics", "psnr", "register_component", "register_metric", "relmse",
    "rmse", "significance_from_standard_error", "significance_map", "smape", "ssim", "titles",
    "unregister_component", "unregister_metric",
]
