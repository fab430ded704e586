"""The global-illumination reference: Mitsuba 3 path tracing with the local renderer's BRDF.

The scene reaches Mitsuba through the Mitsuba layer below this package
(:mod:`compare.mitsuba`: the variant, the ``lightgap_phong`` BSDF plugin, the
scene dict); this package renders it:

==================  ==========================================================
module              what it is for
==================  ==========================================================
``render``          :class:`ReferenceRenderer` / :func:`render_reference`:
                    global, direct and per-bounce images in independent passes
``options``         the options of a run, checked, and when its passes stop
``statistics``      means and standard errors over passes, the error measures
``results``         :class:`ReferenceResult` (the passes and their statistics),
                    :class:`ConvergenceStep`
``aovs``            :class:`AOVs`: depth, normal, object id of the primary rays
==================  ==========================================================
"""

from .aovs import AOVs
from .render import ReferenceRenderer, render_reference
from .results import ConvergenceStep, ReferenceResult
from .statistics import ERROR_MEASURES, image_mean_rse, mean_and_stderr, pass_seed, pixel_rms_rse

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
