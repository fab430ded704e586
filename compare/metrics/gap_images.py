"""The images the gap decomposition combines: the local renderer's, the reference's, the ladder's rungs'.

Each :class:`ImageSpec` names one radiance image, its symbol in the formulas
(docs/design.md §4), how it is given to :func:`~compare.metrics.decompose`
and what it is when it is not given.  The components
(:mod:`compare.metrics.components`) are coefficients over these names.

The images of the ladder's other rungs (docs/design.md §6: the probe-lit
local image, Whitted ray tracing, radiosity) are entries here like the others,
given to :func:`~compare.metrics.decompose` in its ``rungs`` mapping by name,
as one image or as passes paired with the reference's.  A rung that equals
another where it adds nothing (Whitted is the shadowed local image in a scene
without mirrors or glass) defaults to that image, so that its components
vanish where the rung was not rendered.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

__all__ = ["BOUNCE_SYMBOLS", "FIT_IMAGES", "IMAGES", "RUNG_IMAGES", "ZERO", "ImageSpec"]

#: The default of an image that is zero when it is not given (:attr:`ImageSpec.default`).
ZERO = "0"


@dataclass(frozen=True)
class ImageSpec:
    """An image a component may be a combination of.

    Attributes
    ----------
    name : str
        Its name in component definitions (``"global"``).
    symbol : str
        Its symbol in formulas (``"G"``).
    passes : bool
        Always given as independent passes (the reference's images); False:
        given either as one deterministic image or as passes paired with the
        reference's (rendered at each reference pass's own samples, so that
        pass p of every image shares its film samples, docs/design.md §2).
        Passes enter the intervals and the shares' noise terms.
    argument : str
        The argument of :func:`~compare.metrics.decompose` that gives it.
    description : str
        One line.
    default : str or None
        What the image is when it is not given: another image's name, or
        :data:`ZERO`; None: it must be given.  (Without a sky the exact-sky
        images default so that the sky's components vanish and the others
        keep their meaning.)
    rung : str or None
        The rung of the ladder that renders it (:mod:`compare.rungs`, docs/design.md §6); it is then given
        in :func:`~compare.metrics.decompose`'s ``rungs`` mapping under its ``name`` (its ``argument``).
    """

    name: str
    symbol: str
    passes: bool
    argument: str
    description: str
    default: str | None = None
    rung: str | None = None


#: The radiance images of the decomposition, by name, in the order the sweep reads them.
IMAGES: Mapping[str, ImageSpec] = MappingProxyType({s.name: s for s in (
    ImageSpec("local", "L", False, "local", "local illumination (Phong / Blinn-Phong)"),
    ImageSpec("local_shadowed", "Lv", False, "local_shadowed", "local illumination with shadow rays"),
    ImageSpec("local_exact_sky", "Lx", False, "local_exact_sky",
              "Lv with the ambient term ρ_a·L_a replaced by the unoccluded sky reflected exactly, "
              "L_a·(ρ_d + ρ_s·A(θ_v))", default="local_shadowed"),
    ImageSpec("local_sky", "Ls", False, "local_sky",
              "the unoccluded sky alone, reflected exactly on the surfaces and seen directly elsewhere",
              default=ZERO),
    ImageSpec("direct", "D", True, "direct_passes", "Mitsuba's direct illumination"),
    ImageSpec("sky_direct", "Ds", True, "sky_passes",
              "Mitsuba's direct illumination of the sky alone (the ambient lights), occluded", default=ZERO),
    ImageSpec("global", "G", True, "global_passes", "Mitsuba's global illumination, the reference"),
    # the ladder's other rungs (docs/design.md §6), given in decompose's ``rungs`` by name; their entries
    # are added here by the rung that renders them (compare/rungs.py)
    ImageSpec("local_probe", "Le", False, "local_probe",
              "local illumination with reflection probes (compare.probes): Lv, with mirrors and glass shaded from a "
              "cube map the local renderer rendered from the object's centre; Lv where there is no mirror or glass",
              default="local_shadowed", rung="probes"),
    ImageSpec("whitted", "W", False, "whitted",
              "Whitted ray tracing (compare.whitted): the local model with shadow rays, plus recursive "
              "Fresnel-weighted mirror and glass rays; Lv where there is no mirror or glass", default="local_shadowed",
              rung="whitted"),
    ImageSpec("whitted_emitted", "We", False, "whitted_emitted",
              "the part of W that is emission (an emitter's, or the sky's) met after exactly one mirror or glass "
              "vertex: what Mitsuba's direct illumination D also holds there", default=ZERO, rung="whitted"),
    ImageSpec("radiosity", "R", False, "radiosity",
              "radiosity (compare.radiosity): the solution gathered per sample, one bounce from the patches, plus "
              "the lights' specular term with shadow rays", rung="radiosity"),
)})

#: The images given in :func:`~compare.metrics.decompose`'s ``rungs`` mapping (the others have their own
#: arguments).
RUNG_IMAGES: frozenset[str] = frozenset(s.name for s in IMAGES.values() if s.rung is not None)

#: Symbols of the bounce images G_k (global illumination of at most k bounces, ``bounce_passes[k − 1]``):
#: symbol → (what the index counts from: the component's bounce ``"k"`` or the largest count ``"K"``, offset).
BOUNCE_SYMBOLS: Mapping[str, tuple[str, int]] = MappingProxyType({
    "global_k": ("k", 0), "global_k-1": ("k", -1), "global_K": ("K", 0)})

#: Images a component may fit a constant multiple of (and subtract), with the key of the fit in the JSON.
FIT_IMAGES: Mapping[str, str] = MappingProxyType({"ambient_reflectance": "ambient_fit"})
