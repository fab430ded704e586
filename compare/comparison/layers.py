"""The layer catalogue: every image a comparison writes, with its kind, group, title and help text.

Every layer of a result's EXR file is declared here once (a name, or a family
of names such as ``bounce{k}``), and everything else is derived from the
table: how the report shows a layer (:func:`layer_kind`), in which order and
group (:func:`layer_order`, :func:`layer_group`), which standard-error layer
goes with it (:func:`stderr_layer_of`), and its label and explanation.

Layers hold linear radiance in W·m⁻²·sr⁻¹ per RGB channel unless their kind
says otherwise (docs/design.md §5).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

#: Local renders: layer name → (shading, shadow rays).
LOCAL_MODES: Mapping[str, tuple[str, bool]] = {
    "local": ("phong", False),
    "local_gouraud": ("gouraud", False),
    "local_flat": ("flat", False),
    "local_shadowed": ("phong", True),
    "local_gouraud_shadowed": ("gouraud", True),
    "local_flat_shadowed": ("flat", True),
}

#: The layer that holds a decomposition image's mean (compare.metrics.gap_images.IMAGES) where its name is not
#: the image's: Ds is ``direct_sky`` (measure.assemble_layers), R the gathered radiosity (the rung's Gouraud
#: image is the layer ``radiosity``); every other image is held by the layer of its own name, when written.
IMAGE_LAYERS: Mapping[str, str] = {"sky_direct": "direct_sky", "radiosity": "radiosity_gather"}

#: How a layer is shown, by kind.
KINDS = {
    "radiance": "linear radiance: exposure and a tone mapper apply",
    "signed": "a signed difference of radiances: a symmetric blue–white–red scale",
    "error": "a standard error (radiance): its own range",
    "metric": "a metric's per-pixel map, over the metric's own range",
    "significance": "-1, 0 or +1: where a component differs from 0 beyond the noise",
    "depth": "distance from the eye, scene units",
    "id": "object ids",
    "normal": "a world-space unit normal",
}


@dataclass(frozen=True)
class LayerSpec:
    """One layer, or a family of them (``{k}``, ``{metric}``, ``{layer}`` in the name).

    Attributes
    ----------
    name : str
        The layer's name, or a pattern: ``bounce{k}`` (k a number),
        ``map_{metric}``, ``significance_{layer}``, ``stderr_{layer}``.
    kind : str
        How it is shown (:data:`KINDS`).
    group : str
        The report's group: ``local``, ``reference``, ``gaps``, ``metric maps``,
        ``standard errors`` or ``geometry``.
    title : str
        A short human label.
    help : str
        One line: what it holds.
    stderr : str or None
        The standard-error layer that goes with it (``{layer}``: the same family member).
    """

    name: str
    kind: str
    group: str
    title: str
    help: str
    stderr: str | None = None

    def match(self, name: str) -> dict[str, str] | None:
        """The pattern's fields for ``name`` (``{}`` for an exact name), or None if it is not this layer."""
        if "{" not in self.name:
            return {} if name == self.name else None
        pattern = re.escape(self.name).replace(r"\{k\}", r"(?P<k>\d+)")
        for field in ("metric", "layer"):
            pattern = pattern.replace(re.escape("{" + field + "}"), f"(?P<{field}>.+)")
        m = re.fullmatch(pattern, name)
        return m.groupdict() if m else None


def _local(name: str, title: str, what: str) -> LayerSpec:
    return LayerSpec(name, "radiance", "local", title, what)


#: Every layer, in report order (a family's members in the order of their number or name).
LAYERS: tuple[LayerSpec, ...] = (
    _local("local", "local (Phong shading)", "L: local illumination (Phong / Blinn-Phong reflection), the normal "
           "interpolated per pixel, no shadows, no indirect light; linear radiance [W·m⁻²·sr⁻¹]"),
    _local("local_gouraud", "local, Gouraud", "local illumination shaded once per vertex, the colours "
           "interpolated; linear radiance [W·m⁻²·sr⁻¹]"),
    _local("local_flat", "local, flat", "local illumination, one colour per triangle (its face normal); "
           "linear radiance [W·m⁻²·sr⁻¹]"),
    _local("local_shadowed", "local + shadow rays", "Lv: local illumination with hard shadow rays to the "
           "lights; linear radiance [W·m⁻²·sr⁻¹]"),
    _local("local_gouraud_shadowed", "local, Gouraud + shadow rays", "Gouraud shading with hard shadow rays; "
           "linear radiance [W·m⁻²·sr⁻¹]"),
    _local("local_flat_shadowed", "local, flat + shadow rays", "flat shading with hard shadow rays; linear "
           "radiance [W·m⁻²·sr⁻¹]"),
    LayerSpec("direct", "radiance", "reference", "Mitsuba direct", "D: Mitsuba, direct illumination "
              "only (mean of the passes); linear radiance [W·m⁻²·sr⁻¹]", stderr="stderr_direct"),
    LayerSpec("global", "radiance", "reference", "Mitsuba global", "G: Mitsuba, global illumination "
              "(path tracing; mean of the passes), the reference; linear radiance [W·m⁻²·sr⁻¹]",
              stderr="stderr_global"),
    LayerSpec("bounce{k}", "radiance", "reference", "bounce {k}", "what bounce k adds, G_k − G_(k−1) "
              "(G_k: at most k bounces; bounce 1 is the direct light); linear radiance [W·m⁻²·sr⁻¹]",
              stderr="stderr_bounce{k}"),
    LayerSpec("direct_sky", "radiance", "reference", "Mitsuba direct, sky only", "Ds: Mitsuba, the direct "
              "light of the sky (the ambient lights) alone, with its occlusion (mean of the passes); linear "
              "radiance [W·m⁻²·sr⁻¹]", stderr="stderr_direct_sky"),
    _local("local_sky", "local, exact sky", "Ls: the unoccluded uniform sky reflected exactly, L_a·(ρ_d + "
           "ρ_s·A(θ_v)), and seen directly where no surface is; linear radiance [W·m⁻²·sr⁻¹]"),
    LayerSpec("gap_total", "signed", "gaps", "total gap", "G − L: everything local illumination misses; "
              "signed radiance [W·m⁻²·sr⁻¹], > 0: local too dark", stderr="stderr_gap_total"),
    LayerSpec("gap_shadowing", "signed", "gaps", "shadowing", "Lv − L: light the local model adds where "
              "lights are occluded; signed radiance [W·m⁻²·sr⁻¹], ≤ 0", stderr="stderr_gap_shadowing"),
    LayerSpec("gap_ambient", "signed", "gaps", "ambient term", "Lx − Lv: the unoccluded sky reflected exactly, "
              "L_a·(ρ_d + ρ_s·A(θ_v)), against the ambient term ρ_a·L_a; signed radiance [W·m⁻²·sr⁻¹]",
              stderr="stderr_gap_ambient"),
    LayerSpec("gap_sky_occlusion", "signed", "gaps", "sky occlusion", "Ds − Ls: what occluders take from the "
              "sky (ambient occlusion); signed radiance [W·m⁻²·sr⁻¹], ≤ 0", stderr="stderr_gap_sky_occlusion"),
    LayerSpec("gap_light_shape", "signed", "gaps", "light shape", "(D − Ds) − (Lx − Ls): soft shadows and "
              "area-light shape (D − Lv without a sky); signed radiance [W·m⁻²·sr⁻¹], 0 for point, spot and "
              "directional lights", stderr="stderr_gap_light_shape"),
    LayerSpec("gap_reflection", "signed", "gaps", "reflection/refraction", "W − Lv − We: what Whitted ray "
              "tracing's recursive mirror and glass rays add to local illumination with shadow rays (We: the "
              "emitters seen after one mirror or glass vertex, already in D); signed radiance [W·m⁻²·sr⁻¹], 0 "
              "without mirrors or glass", stderr="stderr_gap_reflection"),
    LayerSpec("gap_probe_reflection", "signed", "gaps", "probe reflection", "Le − Lv − We: the part of "
              "reflection/refraction that reflection probes capture (We, already in D, aside); signed radiance "
              "[W·m⁻²·sr⁻¹], 0 without mirrors or glass", stderr="stderr_gap_probe_reflection"),
    LayerSpec("gap_probe_error", "signed", "gaps", "probe error", "W − Le: what reflection probes miss against "
              "Whitted ray tracing (parallax, self-reflection, contact, internal reflections in glass); with probe "
              "reflection it sums to W − Lv − We; signed radiance [W·m⁻²·sr⁻¹], 0 without mirrors or glass",
              stderr="stderr_gap_probe_error"),
    LayerSpec("gap_indirect", "signed", "gaps", "indirect", "G − D − (W − Lv − We): interreflection, colour bleeding, "
              "indirect specular, caustics, beyond Whitted's mirror and glass rays (G − D without mirrors or glass); "
              "signed radiance [W·m⁻²·sr⁻¹], ≥ 0", stderr="stderr_gap_indirect"),
    LayerSpec("significance_gap_total", "significance", "gaps", "where G − L is significant",
              "+1 where local is significantly too dark, −1 too bright, 0 elsewhere (Benjamini–Hochberg, "
              "false discovery rate 5 %)"),
    LayerSpec("significance_gap_shadowing", "significance", "gaps", "where Lv − L is significant",
              "+1 / −1 where the shadowing component differs from 0 beyond the noise"),
    LayerSpec("significance_gap_ambient", "significance", "gaps", "where Lx − Lv is significant",
              "+1 / −1 where the ambient term's own error differs from 0 beyond the noise"),
    LayerSpec("significance_gap_sky_occlusion", "significance", "gaps", "where Ds − Ls is significant",
              "+1 / −1 where sky occlusion differs from 0 beyond the noise"),
    LayerSpec("significance_gap_light_shape", "significance", "gaps", "where the light shape is significant",
              "+1 / −1 where the light-shape component differs from 0 beyond the noise"),
    LayerSpec("significance_gap_reflection", "significance", "gaps", "where W − Lv − We is significant",
              "+1 / −1 where the reflection/refraction component differs from 0 beyond the noise"),
    LayerSpec("significance_gap_probe_reflection", "significance", "gaps", "where Le − Lv − We is significant",
              "+1 / −1 where the probe-reflection component differs from 0 beyond the noise"),
    LayerSpec("significance_gap_probe_error", "significance", "gaps", "where W − Le is significant",
              "+1 / −1 where the probe error differs from 0 beyond the noise"),
    LayerSpec("significance_gap_indirect", "significance", "gaps", "where G − D − (W − Lv − We) is significant",
              "+1 / −1 where the indirect component differs from 0 beyond the noise"),
    LayerSpec("local_probe", "radiance", "rungs", "local + reflection probes", "Le: local illumination with "
              "shadow rays, mirrors and glass shaded from a cube map (6 × 256² texels) the local renderer rendered "
              "from each such object's centre with the object hidden, at the reference passes' samples (scenes with "
              "a mirror or glass only); linear radiance [W·m⁻²·sr⁻¹]"),
    LayerSpec("local_probe_flat", "radiance", "rungs", "local, flat + reflection probes", "flat Le: the flat "
              "local frame with shadow rays, mirrors and glass looking up the same probes once per triangle (at "
              "its centroid, about its face normal: faceted); scenes with a mirror or glass only; linear radiance "
              "[W·m⁻²·sr⁻¹]"),
    LayerSpec("local_probe_gouraud", "radiance", "rungs", "local, Gouraud + reflection probes", "Gouraud Le: the "
              "Gouraud local frame with shadow rays, mirrors and glass looking up the same probes at their "
              "vertices, the colours interpolated; scenes with a mirror or glass only; linear radiance "
              "[W·m⁻²·sr⁻¹]"),
    LayerSpec("whitted", "radiance", "rungs", "Whitted ray tracing", "W: the local model with shadow rays at every "
              "non-specular hit, plus recursive Fresnel-weighted mirror and glass rays (to 8 specular vertices), at "
              "the reference passes' samples (scenes with a mirror or glass only); linear radiance [W·m⁻²·sr⁻¹]"),
    LayerSpec("whitted_flat", "radiance", "rungs", "Whitted ray tracing, flat", "flat W: Whitted ray tracing of "
              "the faceted mesh, every triangle its face normal (mirrors and glass reflect and refract about it), one "
              "colour per triangle at non-specular hits (its centroid, the ray's origin as viewer), at the reference "
              "passes' samples (scenes with a mirror or glass only); linear radiance [W·m⁻²·sr⁻¹]"),
    LayerSpec("radiosity", "radiance", "rungs", "radiosity (Gouraud)", "radiosity on the scene's patches, the "
              "per-vertex radiosity interpolated across each patch (the classic look, with its artefacts), plus "
              "the lights' specular term with shadow rays; linear radiance [W·m⁻²·sr⁻¹]"),
    LayerSpec("radiosity_gather", "radiance", "rungs", "radiosity (gathered)", "R: radiosity with one bounce "
              "gathered per sample from the solution (direct light exact, discretisation only in later bounces), "
              "plus the lights' specular term; linear radiance [W·m⁻²·sr⁻¹]", stderr="stderr_radiosity_gather"),
    LayerSpec("gap_radiosity_recovers", "signed", "gaps", "what radiosity recovers", "R − Lv: the diffuse "
              "interreflection radiosity adds to local illumination with shadow rays; signed radiance "
              "[W·m⁻²·sr⁻¹]", stderr="stderr_gap_radiosity_recovers"),
    LayerSpec("gap_radiosity_misses", "signed", "gaps", "what radiosity misses", "G − R: glossy and specular "
              "transport and discretisation, what radiosity misses against path tracing; signed radiance "
              "[W·m⁻²·sr⁻¹]", stderr="stderr_gap_radiosity_misses"),
    LayerSpec("significance_gap_radiosity_recovers", "significance", "gaps", "where R − Lv is significant",
              "+1 / −1 where what radiosity recovers differs from 0 beyond the noise"),
    LayerSpec("significance_gap_radiosity_misses", "significance", "gaps", "where G − R is significant",
              "+1 / −1 where what radiosity misses differs from 0 beyond the noise"),
    LayerSpec("gap_{layer}", "signed", "gaps", "gap {layer}", "a component of the gap: a signed difference "
              "of radiances [W·m⁻²·sr⁻¹]"),
    LayerSpec("significance_{layer}", "significance", "gaps", "where {layer} is significant",
              "+1 / −1 where a component differs from 0 beyond the noise"),
    LayerSpec("map_{metric}", "metric", "metric maps", "{metric} map", "the per-pixel map of a display metric "
              "of local against global"),
    LayerSpec("stderr_{layer}", "error", "standard errors", "std. error of {layer}", "per-pixel standard error "
              "of the mean of the passes [W·m⁻²·sr⁻¹] (of a gap component: of its per-pass images, the local "
              "ones paired with the reference's); smaller is more certain"),
    LayerSpec("depth", "depth", "geometry", "depth", "distance from the eye along the ray, scene units "
              "(0: background)"),
    LayerSpec("object_id", "id", "geometry", "object id", "which object each pixel sees (most of its samples): "
              "0 background, i + 1 the scene's object i"),
    LayerSpec("normal", "normal", "geometry", "normal", "shading normal in world space (Mitsuba's AOV), shown as "
              "(n + 1)/2 in RGB"),
)


def layer_spec(name: str) -> LayerSpec | None:
    """The catalogue entry of a layer name, or None for a layer the catalogue does not know."""
    for spec in LAYERS:
        if spec.match(name) is not None:
            return spec
    return None


def layer_kind(name: str) -> str:
    """How a layer is shown: a key of :data:`KINDS` (``radiance`` for a layer the catalogue does not know)."""
    spec = layer_spec(name)
    return spec.kind if spec is not None else "radiance"


def layer_group(name: str) -> str:
    """The report's group of a layer (``other`` for one the catalogue does not know)."""
    spec = layer_spec(name)
    return spec.group if spec is not None else "other"


def stderr_layer_of(layer: str, layers: Iterable[str]) -> str | None:
    """The name of the standard-error layer that goes with ``layer``, if there is one in ``layers``."""
    spec = layer_spec(layer)
    if spec is None or spec.stderr is None:
        return None
    name = spec.stderr.format(**(spec.match(layer) or {}))
    return name if name in layers else None


def layer_order(names: Iterable[str], *, metric_order: Iterable[str] | None = None) -> list[str]:
    """Layers in report order: the catalogue's, a family's members by number (``map_*`` in ``metric_order``,
    default the metric registry's order; ``stderr_*`` by name), layers the catalogue does not know last."""
    if metric_order is None:
        from ..metrics.registry import METRICS

        metric_order = list(METRICS)
    names = list(names)
    metric_rank = {m: i for i, m in enumerate(metric_order)}

    def rank(name: str) -> tuple:
        for i, spec in enumerate(LAYERS):
            fields = spec.match(name)
            if fields is None:
                continue
            if "k" in fields:
                return (i, int(fields["k"]), "")
            if "metric" in fields:
                return (i, metric_rank.get(fields["metric"], len(metric_rank)), fields["metric"])
            return (i, 0, fields.get("layer", ""))
        return (len(LAYERS), 0, name)

    return sorted(names, key=rank)
