"""Image metrics: errors on linear HDR values and on display values (the public functions, gathered).

Every function takes ``reference`` first and ``test`` second, float arrays of
linear radiance of shape ``(..., 3)`` (Rec. 709 primaries, Mitsuba units,
channels last; float16/32/64 accepted, computed in float64, SSIM in
float32); options are
keyword-only; shapes are checked before anything else, then NaN/±inf and
negative values are refused (:class:`~compare.metrics._checks.ImageValueError`).
Each returns a :class:`~compare.metrics.results.MetricResult` with the value,
the per-pixel map (channels reduced by their mean; shape ``(...)``) and the
parameters used.

Linear metrics
==============

==============  ==========================================  ================================
name            per-element term (x: test, r: reference)     value
==============  ==========================================  ================================
mse             (x − r)²                                    mean, [radiance²]
rmse            —                                           √mse, [radiance]
mae             |x − r|                                     mean, [radiance]
relmse          (x − r)² / (r² + ε)                         mean (Rousselle et al. 2011)
mrse            (x − r)² / (r + ε)²                         mean (pbrt-v4 ``Image::MRSE``)
smape           |x − r| / (x + r + ε)                       mean, in [0, 1)
psnr            —                                           10 log10(peak² / mse) [dB]
energy_ratio    —                                           Σ Y(x) / Σ Y(r), Rec. 709 Y
==============  ==========================================  ================================

Means run over every pixel and channel.

Display metrics
===============

Computed on the picture a :class:`~compare.metrics.display.DisplayModel` shows
(recorded in the result's parameters): SSIM (scikit-image, on encoded sRGB
values, ``data_range=1``), LDR-FLIP (on encoded sRGB values), HDR-FLIP (on
exposed linear values; FLIP sweeps its own exposures with its own tone
mapper), ΔE 2000 (CIE L*a*b* from display-linear sRGB through XYZ) and ΔE ITP
(ICtCp with display white at the model's paper white).  SSIM and FLIP need
images of at least ``(H, W, 3)``; leading axes ``(..., H, W, 3)`` are treated
as a stack of images.

Speed: a :class:`~compare.metrics.pair.Pair` computes the linear metrics' terms
in one blockwise sweep and each display conversion once; the work runs on the
metric threads (:mod:`compare.metrics._parallel`), FLIP on its own OpenMP
threads.

Layout: :mod:`compare.metrics.pair` (the shared pair), :mod:`compare.metrics.linear`
and :mod:`compare.metrics.display_metrics` (kernels and functions); this
module gathers their public names.
"""

from __future__ import annotations

from .display import DisplayModel
from .display_metrics import delta_e_2000, delta_e_itp, flip_hdr, flip_ldr, ssim
from .linear import (
                     NO_REFERENCE_ENERGY,
                     energy_ratio,
                     energy_ratio_value,
                     linear_parameters,
                     mae,
                     mrse,
                     mse,
                     psnr,
                     psnr_from_mse,
                     relmse,
                     rmse,
                     smape,
)
from .pair import DEFAULT_EPSILON, Pair

__all__ = ["DEFAULT_EPSILON", "DisplayModel", "NO_REFERENCE_ENERGY", "Pair", "delta_e_2000", "delta_e_itp",
           "energy_ratio", "energy_ratio_value", "flip_hdr", "flip_ldr", "linear_parameters", "mae", "mrse", "mse",
           "psnr", "psnr_from_mse", "relmse", "rmse", "smape", "ssim"]
