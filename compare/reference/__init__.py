"""The global-illumination reference: Mitsuba 3 path tracing with the local renderer's BRDF.

The scene reaches Mitsuba through the Mitsuba layer below this package
(:mod:`compare.mitsuba`: the variant, the ``lightgap_phong`` BSDF plugin, the
scene dict); this package renders it:

* :mod:`compare.reference.render` — :class:`ReferenceRenderer` /
  :func:`render_reference`: global, direct and per-bounce images as means over
  independent passes with per-pixel standard errors, AOVs, convergence control.
"""

from .render import (
    AOVs,
    ConvergenceStep,
    ERROR_MEASURES,
    ReferenceRenderer,
    ReferenceResult,
    image_mean_rse,
    mean_and_stderr,
    pass_seed,
    pixel_rms_rse,
    render_reference,
)

__all__ = [
    "AOVs",
    "ConvergenceStep",
    "ERROR_MEASURES",
    "ReferenceRenderer",
    "ReferenceResult",
    "image_mean_rse",
    "mean_and_stderr",
    "pass_seed",
    "pixel_rms_rse",
    "render_reference",
]
