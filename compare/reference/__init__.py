"""The global-illumination reference: Mitsuba 3 path tracing with the local renderer's BRDF.

* :mod:`compare.reference.bsdf` — the ``lightgap_phong`` BSDF plugin
  (Lambert + energy-normalised Phong / Blinn-Phong, importance-sampled) and its
  idempotent :func:`~compare.reference.bsdf.register`.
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
