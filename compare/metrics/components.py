"""The gap's vocabulary: every component of the decomposition, defined once, as coefficients over named images.

:data:`COMPONENTS` maps each component's name to a :class:`ComponentSpec`:
its definition as coefficients over the images of the decomposition
(:data:`IMAGES`: L, Lv, Lx, Ls, D, Ds, G and the bounce images G_k), the EXR layer that
holds it, its formula, title, help text and display colour, whether it is one
of the additive parts that sum to the total, and whether it is a key metric of
the index.  The decomposition (:func:`compare.metrics.decompose`) computes
every component the registry holds: its image, its energy fraction (from the
same coefficients over the images' luminance sums) and its relMSE share (from
the coefficients of its noisy images); the pipeline and the report take their
names, layers, titles and colours from here.  :func:`register_component` adds
one: a component over existing images is one entry.

=======================  ======================  ==============================================
component                formula                 coefficients
=======================  ======================  ==============================================
gap.total                G − L                   global +1, local −1
gap.shadowing            Lv − L                  local_shadowed +1, local −1
gap.ambient              Lx − Lv                 local_exact_sky +1, local_shadowed −1
gap.sky_occlusion        Ds − Ls                 sky_direct +1, local_sky −1
gap.light_shape          (D − Ds) − (Lx − Ls)    direct +1, sky_direct −1, local_exact_sky −1,
                                                 local_sky +1
gap.reflection           W − Lv − We             whitted +1, local_shadowed −1, whitted_emitted −1
gap.probe_reflection     Le − Lv − We            local_probe +1, local_shadowed −1,
                                                 whitted_emitted −1
gap.probe_error          W − Le                  whitted +1, local_probe −1
gap.indirect             G − D − (W − Lv − We)   global +1, direct −1, whitted −1, local_shadowed +1,
                                                 whitted_emitted +1
gap.bounce (k = 2 … K)   G_k − G_{k−1}           global_k +1, global_k-1 −1
gap.bounces_beyond       G − G_K                 global +1, global_K −1
ambient_fit.residual     G − (L + c·ρa)          global +1, local −1, minus the fitted c·ρa
=======================  ======================  ==============================================

Le is Lv with mirrors and glass shaded from reflection probes (docs/design.md §6).  Probe reflection and
probe error are not additive: they split reflection/refraction, which they sum to exactly (:data:`SPLITS`);
where the probe rung was not rendered Le is Lv, so that probe error is all of W − Lv.

Lx is Lv with its ambient term ρ_a·L_a replaced by the unoccluded sky
reflected exactly, L_a·(ρ_d + ρ_s·A(θ_v)); Ls that exact sky alone (and the
sky seen directly); Ds Mitsuba's direct light of the sky alone, occluded.
Without an ambient light (no Lx, Ls, Ds given) Lx is Lv and Ls and Ds are
zero: the ambient term and sky occlusion vanish and light shape is D − Lv
(:attr:`ImageSpec.default`).  The images L, Lv, Lx, Ls may be given as
passes paired with the reference's (the same film samples in pass p of
every image, docs/design.md §2): the differences of images that model the
same light then cancel sample by sample.

The bounce images are named by symbols that each component resolves:
``global_k`` and ``global_k-1`` (G_k and G_{k−1} for the bounce k the
component adds: one component per k whose images exist, k = 2 … K) and
``global_K`` (the largest bounce count given).  A component exists in a
decomposition when every image it needs was given (:func:`components_for`).

:data:`SUMMARIES` names the decomposition's numbers that are not component
images (the ambient fit's constant, the total relMSE); :func:`key_names`,
:func:`titles` and :func:`help_texts` read the metrics' registry and this one
together.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from .gap_images import BOUNCE_SYMBOLS, FIT_IMAGES, IMAGES, ZERO, ImageSpec

if TYPE_CHECKING:
    from .registry import MetricSpec

__all__ = ["ZERO", "BOUNCE_SYMBOLS", "COMPONENTS", "Component", "ComponentSpec", "FIT_IMAGES", "IMAGES", "ImageSpec",
           "SPLITS", "SUMMARIES", "SummarySpec", "TOTAL", "bounce_image", "combine", "components_for", "help_texts",
           "key_names", "register_component", "titles", "unregister_component"]

#: Name of the total gap, the component the shares divide by (its T = G − L weighs every share).
TOTAL = "gap.total"

#: Unit of every component's value (an energy fraction).
ENERGY_FRACTION = "fraction of the reference energy"


def bounce_image(k: int) -> str:
    """Name of G_k, global illumination of at most k bounces, in a :class:`Component`'s terms (``"global_3"``)."""
    return f"global_{int(k)}"


def combine(terms: Iterable[tuple[str, float]], values: Mapping[str, np.ndarray],
            out: np.ndarray | None = None) -> np.ndarray:
    """Σ_i c_i·x_i over ``terms`` (image, c_i), from left to right, in the images' precision.

    Coefficients ±1 add or subtract the image itself (G − L is one
    subtraction); others multiply it first.  The first term's image is taken
    as it is when its coefficient is 1.  No terms: zeros (of ``out``, else
    shaped like the first of ``values``).

    Parameters
    ----------
    terms : iterable of (str, float)
        Image names and coefficients, in order.
    values : Mapping of str to numpy.ndarray
        Each image's values (arrays that broadcast together).
    out : numpy.ndarray, optional
        Where to write the result (every term then goes through a ufunc with
        ``out``); otherwise a new array.

    Returns
    -------
    numpy.ndarray
    """
    terms = list(terms)
    if not terms:  # a component that vanishes for these inputs (every image it names defaults to zero)
        if out is not None:
            out.fill(0)
            return out
        return np.zeros_like(next(iter(values.values())))
    first, c0 = terms[0]
    acc = values[first]
    if c0 == -1.0:
        acc = np.negative(acc, out=out) if out is not None else -acc
    elif c0 != 1.0:
        acc = np.multiply(acc, c0, out=out) if out is not None else acc * c0
    for name, c in terms[1:]:
        x = values[name]
        if c == 1.0:
            acc = np.add(acc, x, out=out) if out is not None else acc + x
        elif c == -1.0:
            acc = np.subtract(acc, x, out=out) if out is not None else acc - x
        else:
            acc = np.add(acc, c * x, out=out) if out is not None else acc + c * x
    if out is not None and acc is not out:
        np.copyto(out, acc)
        return out
    return acc


@dataclass(frozen=True)
class ComponentSpec:
    """A component of the gap: its definition and how it is shown.

    Attributes
    ----------
    name : str
        Registry name, dotted lower case (``"gap.indirect"``); the key of its
        value in the JSON, and of its column in the report.
    terms : tuple of (str, float)
        Its image as coefficients over named images (:data:`IMAGES`, or the
        bounce symbols of :data:`BOUNCE_SYMBOLS`), in order:
        ``(("global", 1.0), ("direct", -1.0))`` for G − D.  A mapping is
        accepted and kept in its order.
    title : str
        Short name for tables and legends (``"indirect"``).
    formula : str
        The definition as a readable symbol (``"G − D"``).
    help : str
        One line for tooltips: what it measures, its unit, which direction is
        worse.
    colour : str
        Display colour, ``"#rgb"`` or ``"#rrggbb"``.
    layer : str or None
        Name of its EXR layer (``"gap_indirect"``); None: not stored as a layer.
    additive : bool
        One of the parts that sum to the total exactly (their coefficients
        add up to the total's; their relMSE shares sum to 1).
    key_rank : int or None
        Position among the key metrics of the index table (one order across
        :data:`COMPONENTS`, :data:`SUMMARIES` and
        :data:`~compare.metrics.registry.METRICS`); None: not a key metric.
    fit : str or None
        An image of :data:`FIT_IMAGES` whose best constant multiple c is
        subtracted (the ambient fit: ``terms`` must then be the total's).
    list_name : str or None
        For a component with one instance per bounce: the key of their list
        in the JSON (``"gap.bounces"``).
    unit : str
        Unit of its value.
    """

    name: str
    terms: tuple[tuple[str, float], ...]
    title: str
    formula: str
    help: str
    colour: str
    layer: str | None = None
    additive: bool = False
    key_rank: int | None = None
    fit: str | None = None
    list_name: str | None = None
    unit: str = ENERGY_FRACTION

    def __post_init__(self) -> None:
        terms = self.terms.items() if isinstance(self.terms, Mapping) else self.terms
        object.__setattr__(self, "terms", tuple((str(image), float(c)) for image, c in terms))

    @property
    def coefficients(self) -> dict[str, float]:
        """``terms`` as a dict, image (or bounce symbol) → coefficient."""
        return dict(self.terms)

    @property
    def key(self) -> bool:
        """Whether it is a key metric of the index table."""
        return self.key_rank is not None

    @property
    def per_bounce(self) -> bool:
        """One instance per bounce k (its terms use ``global_k`` or ``global_k-1``)."""
        return any(BOUNCE_SYMBOLS.get(image, ("",))[0] == "k" for image, _ in self.terms)

    def instances(self, available: Iterable[str], bounces: int) -> tuple[Component, ...]:
        """Its components in a decomposition of the ``available`` images with ``bounces`` bounce counts K.

        One per bounce k = 1 … K whose images all exist for a per-bounce
        component; otherwise one, when every image (and the fitted one) exists;
        none otherwise.
        """
        available = set(available)
        if self.fit is not None and self.fit not in available:
            return ()
        out = []
        for k in (range(1, bounces + 1) if self.per_bounce else (None,)):
            terms = _with_defaults(tuple((_resolve(image, k, bounces), c) for image, c in self.terms), available)
            if terms is not None:
                out.append(Component(self, k, terms))
        return tuple(out)


def _with_defaults(terms: tuple[tuple[str, float], ...], available: set[str]) -> tuple[tuple[str, float], ...] | None:
    """``terms`` over the ``available`` images: each missing image replaced by its default (another image,
    or nothing for :data:`ZERO`), equal images merged, zero coefficients dropped; None if an image without
    a default is missing.  The terms keep their order (an image merged into an earlier one stays there)."""
    merged: dict[str, float] = {}
    for image, c in terms:
        seen = set()
        while image not in available:
            spec = IMAGES.get(image)
            if spec is None or spec.default is None or image in seen:
                return None
            seen.add(image)
            image = spec.default
            if image == ZERO:
                break
        if image != ZERO:
            merged[image] = merged.get(image, 0.0) + c
    return tuple((image, c) for image, c in merged.items() if c != 0.0)


def _resolve(image: str, k: int | None, bounces: int) -> str:
    """The concrete image of a term: a bounce symbol's G_n for bounce ``k`` of ``bounces``, else the name."""
    if image not in BOUNCE_SYMBOLS:
        return image
    counter, offset = BOUNCE_SYMBOLS[image]
    if counter == "k":
        assert k is not None  # a term with a k symbol makes its component per bounce: each instance has its k
        return bounce_image(k + offset)
    return bounce_image(bounces + offset)


@dataclass(frozen=True)
class Component:
    """One component of one decomposition: a :class:`ComponentSpec` with its bounce symbols resolved.

    Attributes
    ----------
    spec : ComponentSpec
    bounce : int or None
        The bounce k this instance adds (per-bounce components), else None.
    terms : tuple of (str, float)
        Coefficients over concrete images (``"global_3"`` for G_3).
    """

    spec: ComponentSpec
    bounce: int | None
    terms: tuple[tuple[str, float], ...]

    @property
    def name(self) -> str:
        """The spec's name (shared by every bounce of a per-bounce component)."""
        return self.spec.name

    @property
    def title(self) -> str:
        """The spec's title, with the bounce for a per-bounce component (``"bounce 3"``)."""
        return self.spec.title if self.bounce is None else f"{self.spec.title} {self.bounce}"

    @property
    def coefficients(self) -> dict[str, float]:
        """``terms`` as a dict, image → coefficient."""
        return dict(self.terms)

    @property
    def fit(self) -> str | None:
        """The image whose fitted multiple is subtracted, or None."""
        return self.spec.fit

    def evaluate(self, images: Mapping[str, np.ndarray], out: np.ndarray | None = None) -> np.ndarray:
        """Σ c_i·image_i (:func:`combine`); for a fitted component, before the fitted multiple is subtracted."""
        return combine(self.terms, images, out)


#: A component's name: dotted lower case (``gap.total``, ``ambient_fit.residual``).
_NAME = re.compile(r"[a-z][a-z0-9_]*(\.[a-z][a-z0-9_]*)+")
_LAYER = re.compile(r"[a-z][a-z0-9_]*")
_COLOUR = re.compile(r"#([0-9a-fA-F]{3}|[0-9a-fA-F]{6})")

_COMPONENTS: dict[str, ComponentSpec] = {}
_BUILTIN: frozenset[str] = frozenset()

#: Every component of the gap, by name, in report order.  Read-only: add one with :func:`register_component`.
COMPONENTS: Mapping[str, ComponentSpec] = MappingProxyType(_COMPONENTS)


def _one_line(what: str, text: object) -> None:
    if not isinstance(text, str) or not text.strip() or "\n" in text or "\r" in text:
        raise ValueError(f"{what} must be one line of text, got {text!r}")


def _summed(specs: Iterable[ComponentSpec]) -> dict[str, float]:
    total: dict[str, float] = {}
    for spec in specs:
        for image, c in spec.terms:
            total[image] = total.get(image, 0.0) + c
    return {image: c for image, c in total.items() if c != 0.0}


def _check_component(spec: ComponentSpec) -> None:
    """Refuse an entry the decomposition, the pipeline or the report could not use, saying why."""
    if not isinstance(spec, ComponentSpec):
        raise TypeError(f"register_component needs a ComponentSpec, got {type(spec).__name__}")
    name = spec.name
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise ValueError(f"component name must be dotted lower case (gap.<name>), got {name!r}")
    from .registry import METRICS  # the metrics' names share the report's namespace

    if name in _COMPONENTS or name in SUMMARIES or name in METRICS:
        raise ValueError(f"{name!r} is already registered")
    if not spec.terms:
        raise ValueError(f"component {name!r} has no terms")
    for image, c in spec.terms:
        if image not in IMAGES and image not in BOUNCE_SYMBOLS:
            raise ValueError(f"component {name!r}: unknown image {image!r}; valid: "
                             f"{', '.join(list(IMAGES) + list(BOUNCE_SYMBOLS))}")
        if not (math.isfinite(c) and c != 0.0):
            raise ValueError(f"component {name!r}: the coefficient of {image!r} must be finite and non-zero, got {c}")
    if len({image for image, _ in spec.terms}) != len(spec.terms):
        raise ValueError(f"component {name!r} names an image twice")
    for what in ("title", "formula", "help", "unit"):
        _one_line(f"component {name!r}: {what}", getattr(spec, what))
    if not isinstance(spec.colour, str) or not _COLOUR.fullmatch(spec.colour):
        raise ValueError(f"component {name!r}: colour must be #rgb or #rrggbb, got {spec.colour!r}")
    if spec.layer is not None:
        if not isinstance(spec.layer, str) or not _LAYER.fullmatch(spec.layer):
            raise ValueError(f"component {name!r}: layer must be [a-z][a-z0-9_]*, got {spec.layer!r}")
        if spec.layer in {s.layer for s in _COMPONENTS.values()}:
            raise ValueError(f"component {name!r}: layer {spec.layer!r} is another component's")
    if not isinstance(spec.additive, bool):
        raise TypeError(f"component {name!r}: additive must be a bool, got {spec.additive!r}")
    if spec.key_rank is not None and (not isinstance(spec.key_rank, int) or isinstance(spec.key_rank, bool)):
        raise TypeError(f"component {name!r}: key_rank must be an int or None, got {spec.key_rank!r}")
    if spec.per_bounce != (spec.list_name is not None):
        raise ValueError(f"component {name!r}: a per-bounce component (terms over global_k, global_k-1) needs a "
                         "list_name, and only it has one")
    if spec.list_name is not None and (not _NAME.fullmatch(spec.list_name) or spec.list_name in _COMPONENTS
                                       or spec.list_name in {s.list_name for s in _COMPONENTS.values()}):
        raise ValueError(f"component {name!r}: list_name must be a new dotted name, got {spec.list_name!r}")
    if spec.fit is not None:
        if spec.fit not in FIT_IMAGES:
            raise ValueError(f"component {name!r}: fit must be one of {', '.join(FIT_IMAGES)}, got {spec.fit!r}")
        if TOTAL not in _COMPONENTS or spec.terms != _COMPONENTS[TOTAL].terms or spec.per_bounce:
            raise ValueError(f"component {name!r}: a fitted component fits the total gap: its terms must be "
                             f"{TOTAL}'s")
        if any(s.fit == spec.fit for s in _COMPONENTS.values()):
            raise ValueError(f"component {name!r}: {spec.fit!r} is fitted by another component already")
    if spec.additive:
        if spec.per_bounce or spec.fit is not None or TOTAL not in _COMPONENTS:
            raise ValueError(f"component {name!r}: an additive part is one image over the total's images")
        parts = [s for s in _COMPONENTS.values() if s.additive] + [spec]
        if _BUILTIN and _summed(parts) != _summed([_COMPONENTS[TOTAL]]):
            raise ValueError(f"component {name!r}: the additive parts would no longer sum to {TOTAL} "
                             f"({' + '.join(s.formula for s in parts)} ≠ {_COMPONENTS[TOTAL].formula})")


def register_component(spec: ComponentSpec) -> ComponentSpec:
    """Add a component to :data:`COMPONENTS` (at the end of the report order), after checking its entry.

    :func:`~compare.metrics.decompose` then computes it (image, energy
    fraction with its interval, relMSE share with its interval, per object)
    and :meth:`GapDecomposition.to_dict <compare.metrics.gap.GapDecomposition.to_dict>`
    reports it under its name.

    Parameters
    ----------
    spec : ComponentSpec
        The new entry; its name must not be registered yet.

    Returns
    -------
    ComponentSpec
        ``spec``.

    Raises
    ------
    ValueError, TypeError
        An entry that is incomplete or inconsistent (the message says which field).
    """
    _check_component(spec)
    _COMPONENTS[spec.name] = spec
    return spec


def unregister_component(name: str) -> None:
    """Remove a component added by :func:`register_component` (the built-in ones cannot be removed)."""
    if name in _BUILTIN:
        raise ValueError(f"component {name!r} is built in and cannot be removed")
    if name not in _COMPONENTS:
        raise ValueError(f"component {name!r} is not registered")
    del _COMPONENTS[name]


def components_for(bounces: int = 0, *, ambient_fit: bool = False,
                   images: Iterable[str] | None = None) -> tuple[Component, ...]:
    """The components of a decomposition with ``bounces`` bounce counts (K), in report order.

    Parameters
    ----------
    bounces : int
        K, the number of bounce counts G_1 … G_K given (0 without
        ``bounce_passes``).
    ambient_fit : bool
        Whether an ambient reflectance is given (the ambient fit's residual).
    images : iterable of str, optional
        The images of :data:`IMAGES` given (default: all); one not given is
        its :attr:`ImageSpec.default` in every component's terms (a
        component whose terms then cancel has none: its image is zero).

    Returns
    -------
    tuple of Component
        Every instance of every registered component whose images exist:
        ``gap.total``, ``gap.shadowing``, ``gap.light_shape``,
        ``gap.indirect``, ``gap.bounce`` for k = 2 … K, ``gap.bounces_beyond``
        (K ≥ 1), ``ambient_fit.residual`` (with ``ambient_fit``), then those
        registered later.
    """
    available = set(IMAGES if images is None else images) | {bounce_image(k) for k in range(1, bounces + 1)}
    if ambient_fit:
        available.add("ambient_reflectance")
    return tuple(c for spec in COMPONENTS.values() for c in spec.instances(available, bounces))


@dataclass(frozen=True)
class SummarySpec:
    """A number the decomposition reports that is not a component image.

    Attributes
    ----------
    name : str
        Its key in the pipeline's metrics (``"ambient_fit"``).
    title : str
        Short name.
    help : str
        One line: what it measures, its unit, which direction is worse.
    unit : str
        Unit of its value.
    key_rank : int or None
        Position among the key metrics of the index (see
        :attr:`ComponentSpec.key_rank`); None: not a key metric.
    """

    name: str
    title: str
    help: str
    unit: str
    key_rank: int | None = None

    @property
    def key(self) -> bool:
        """Whether it is a key metric of the index table."""
        return self.key_rank is not None


#: The decomposition's numbers that are not component images, by name.
SUMMARIES: Mapping[str, SummarySpec] = MappingProxyType({s.name: s for s in (
    SummarySpec("ambient_fit", "ambient fit",
                "luminance of the best constant ambient radiance c, argmin ‖L + c·ρa − G‖ [W·m⁻²·sr⁻¹]; the light "
                "a constant ambient term would have to add (negative: local is too bright)",
                "W·m⁻²·sr⁻¹ (Rec. 709 luminance of c)", key_rank=50),
    SummarySpec("gap.relmse", "relMSE of the gap",
                "noise-corrected relMSE of L against G, the total error the relMSE shares divide [1]; lower is "
                "better, 0 when local illumination is exact", "1"),
)})


def _builtin() -> list[ComponentSpec]:
    further = "further from 0 is worse"
    return [
        ComponentSpec(TOTAL, (("global", 1.0), ("local", -1.0)), "total gap", "G − L",
                      "Σ Y(G − L) / Σ Y(G): share of the reference's energy that local illumination misses "
                      f"[fraction of the reference energy]; {further}, > 0: local is too dark",
                      "#000", layer="gap_total", key_rank=10),
        ComponentSpec("gap.shadowing", (("local_shadowed", 1.0), ("local", -1.0)), "shadowing", "Lv − L",
                      "Σ Y(Lv − L) / Σ Y(G): light the local model adds where lights are occluded "
                      f"[fraction of the reference energy, ≤ 0]; {further}",
                      "#4477aa", layer="gap_shadowing", additive=True, key_rank=20),
        ComponentSpec("gap.ambient", (("local_exact_sky", 1.0), ("local_shadowed", -1.0)), "ambient term",
                      "Lx − Lv",
                      "Σ Y(Lx − Lv) / Σ Y(G): the unoccluded sky reflected exactly, L_a·(ρ_d + ρ_s·A(θ_v)), "
                      "against the ambient term ρ_a·L_a: the ambient term's own error, no occlusion in it "
                      f"[fraction of the reference energy, 0 without an ambient light]; {further}",
                      "#997700", layer="gap_ambient", additive=True, key_rank=23),
        ComponentSpec("gap.sky_occlusion", (("sky_direct", 1.0), ("local_sky", -1.0)), "sky occlusion", "Ds − Ls",
                      "Σ Y(Ds − Ls) / Σ Y(G): the sky's direct light with its occlusion against the unoccluded "
                      "sky (ambient occlusion) [fraction of the reference energy, ≤ 0, 0 without an ambient "
                      f"light]; {further}",
                      "#332288", layer="gap_sky_occlusion", additive=True, key_rank=26),
        ComponentSpec("gap.light_shape", (("direct", 1.0), ("sky_direct", -1.0), ("local_exact_sky", -1.0),
                                          ("local_sky", 1.0)), "light shape", "(D − Ds) − (Lx − Ls)",
                      "Σ Y((D − Ds) − (Lx − Ls)) / Σ Y(G): soft shadows and area-light shape, the lights other "
                      "than the sky against their local model with shadow rays [fraction of the reference "
                      f"energy, 0 for point, spot and directional lights]; {further}",
                      "#ccbb44", layer="gap_light_shape", additive=True, key_rank=30),
        ComponentSpec("gap.reflection", (("whitted", 1.0), ("local_shadowed", -1.0), ("whitted_emitted", -1.0)),
                      "reflection/refraction", "W − Lv − We",
                      "Σ Y(W − Lv − We) / Σ Y(G): what Whitted ray tracing's recursive mirror and glass rays "
                      "(Fresnel, to a depth) add to local illumination with shadow rays, but for the emitters seen "
                      "after one mirror or glass vertex, which D already holds [fraction of the reference energy, "
                      "≥ 0, 0 without mirrors or glass]; larger is worse",
                      "#009988", layer="gap_reflection", additive=True, key_rank=35),
        ComponentSpec("gap.probe_reflection",
                      (("local_probe", 1.0), ("local_shadowed", -1.0), ("whitted_emitted", -1.0)), "probe reflection",
                      "Le − Lv − We",
                      "Σ Y(Le − Lv − We) / Σ Y(G): the part of reflection/refraction that reflection probes (cube maps "
                      "from the object's centre) capture, but for the emitters seen after one mirror or glass vertex, "
                      "which D already holds; with probe error it sums to reflection/refraction [fraction of the "
                      "reference energy, 0 without mirrors or glass]; larger is more captured",
                      "#117733", layer="gap_probe_reflection"),
        ComponentSpec("gap.probe_error", (("whitted", 1.0), ("local_probe", -1.0)), "probe error", "W − Le",
                      "Σ Y(W − Le) / Σ Y(G): what reflection probes miss against Whitted ray tracing: parallax (the "
                      "ray's true origin), self-reflection, contact, internal reflections in glass [fraction of the "
                      f"reference energy, 0 without mirrors or glass]; {further}",
                      "#bb5566", layer="gap_probe_error"),
        ComponentSpec("gap.indirect", (("global", 1.0), ("direct", -1.0), ("whitted", -1.0), ("local_shadowed", 1.0),
                                       ("whitted_emitted", 1.0)),
                      "indirect", "G − D − (W − Lv − We)",
                      "Σ Y(G − D − (W − Lv − We)) / Σ Y(G): interreflection, colour bleeding, indirect specular, "
                      "caustics: the indirect light beyond what Whitted ray tracing's mirror and glass rays bring "
                      "(G − D without mirrors or glass) [fraction of the reference energy, ≥ 0]; larger is worse",
                      "#ee6677", layer="gap_indirect", additive=True, key_rank=40),
        ComponentSpec("gap.bounce", (("global_k", 1.0), ("global_k-1", -1.0)), "bounce", "G_k − G_{k−1}",
                      "Σ Y(G_k − G_{k−1}) / Σ Y(G): the light bounce k adds "
                      "[fraction of the reference energy, ≥ 0]; larger is worse",
                      "#66ccee", list_name="gap.bounces"),
        ComponentSpec("gap.bounces_beyond", (("global", 1.0), ("global_K", -1.0)), "beyond K bounces", "G − G_K",
                      "Σ Y(G − G_K) / Σ Y(G): light of more bounces than were rendered one by one "
                      "[fraction of the reference energy, ≥ 0]; larger is worse",
                      "#aa3377"),
        ComponentSpec("ambient_fit.residual", (("global", 1.0), ("local", -1.0)), "ambient-fit residual",
                      "G − (L + c·ρa)",
                      "Σ Y(G − L − c·ρa) / Σ Y(G): what the best constant ambient term still misses "
                      f"[fraction of the reference energy]; {further}",
                      "#228833", fit="ambient_reflectance"),
        ComponentSpec("gap.radiosity_recovers", (("radiosity", 1.0), ("local_shadowed", -1.0)),
                      "what radiosity recovers", "R − Lv",
                      "Σ Y(R − Lv) / Σ Y(G): the diffuse interreflection (and area-light and sky shape) that radiosity "
                      "on the scene's patches adds to local illumination with shadow rays [fraction of the "
                      "reference energy, only where the radiosity rung was rendered]; larger is more recovered",
                      "#44aa99", layer="gap_radiosity_recovers"),
        ComponentSpec("gap.radiosity_misses", (("global", 1.0), ("radiosity", -1.0)),
                      "what radiosity misses", "G − R",
                      "Σ Y(G − R) / Σ Y(G): what radiosity still misses against path tracing: glossy and specular "
                      "transport, and the patches' discretisation [fraction of the reference energy, only where "
                      f"the radiosity rung was rendered]; {further}",
                      "#882255", layer="gap_radiosity_misses"),
    ]


for _spec in _builtin():
    register_component(_spec)
_BUILTIN = frozenset(_COMPONENTS)
del _spec
if _summed(s for s in _COMPONENTS.values() if s.additive) != _summed([_COMPONENTS[TOTAL]]):
    raise RuntimeError(f"the additive components do not sum to {TOTAL}")  # pragma: no cover - a wrong table
#: Components split into parts that sum to them exactly (their coefficients), the ladder's finer steps.
SPLITS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "gap.reflection": ("gap.probe_reflection", "gap.probe_error")})
for _whole, _parts in SPLITS.items():
    if _summed(_COMPONENTS[p] for p in _parts) != _summed([_COMPONENTS[_whole]]):
        raise RuntimeError(f"{' + '.join(_parts)} do not sum to {_whole}")  # pragma: no cover - a wrong table


# --------------------------------------------------------------------------- the registries read together


def _named() -> dict[str, ComponentSpec | SummarySpec | MetricSpec]:
    """Every reported name (components, summaries, metrics) → its spec, in that order."""
    from .registry import METRICS

    return {**COMPONENTS, **SUMMARIES, **METRICS}


def key_names() -> tuple[str, ...]:
    """The key metrics of the index table, in order: every key component, summary and metric by ``key_rank``."""
    ranked = [(spec.key_rank, i, name) for i, (name, spec) in enumerate(_named().items())
              if getattr(spec, "key_rank", None) is not None]
    return tuple(name for _, _, name in sorted(ranked))


def titles() -> dict[str, str]:
    """Short name of every component, summary and metric (the bounce component without its k)."""
    return {name: spec.title for name, spec in _named().items()}


def help_texts() -> dict[str, str]:
    """One-line help of every component, summary and metric."""
    return {name: spec.help for name, spec in _named().items()}
