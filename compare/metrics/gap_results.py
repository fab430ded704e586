"""What the gap decomposition returns: each component with its intervals, the ambient fit, the objects.

:func:`compare.metrics.decompose` (:mod:`compare.metrics.gap`) makes a
:class:`GapDecomposition`; :meth:`GapDecomposition.to_dict` is the JSON the
pipeline stores, laid out by the component registry
(:data:`~compare.metrics.components.COMPONENTS`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from ..jsonable import plain
from . import colourmaps as _colourmaps
from .components import COMPONENTS, FIT_IMAGES, TOTAL, ComponentSpec
from .display import luminance
from .results import Estimate, freeze

__all__ = ["AmbientFit", "GapComponent", "GapDecomposition", "GroupInfo", "ObjectInfo"]


@dataclass(frozen=True)
class GapComponent:
    """One component of the gap.

    Attributes
    ----------
    name : str
        Its name in :data:`~compare.metrics.components.COMPONENTS`:
        ``"gap.total"``, ``"gap.shadowing"``, ``"gap.light_shape"``,
        ``"gap.indirect"``, ``"gap.bounce"`` (with ``bounce``),
        ``"gap.bounces_beyond"``, ``"ambient_fit.residual"`` or one
        registered later.
    image : numpy.ndarray, shape (..., 3)
        Signed linear radiance of the component (read-only), in the passes'
        precision: float32 for float16/float32 passes (what the renderers
        give), float64 otherwise.
    energy_fraction : Estimate
        Σ Y(component) / Σ Y(G) over the image, with its confidence interval.
    relmse_share : float
        Share of the total (noise-corrected) relMSE of L against G; nan when
        that total is ≤ 0 (no measurable gap).
    per_object : Mapping of str to Estimate
        Energy fraction over each object's pixels, relative to the object's
        own reference energy.
    bounce : int or None
        For ``"gap.bounce"``: the bounce this component adds (k + 1).
    relmse_share_interval : Estimate or None
        ``relmse_share`` with its confidence interval over the passes (nan
        bounds where the replicates cannot give one: no measurable gap, or a
        jackknife with 2 passes, whose replicates have no variance to correct by).
    per_group : Mapping of str to Estimate
        Energy fraction over each object group of :func:`~compare.metrics.decompose`'s
        ``object_groups`` (empty when none was given).
    """

    name: str
    image: np.ndarray
    energy_fraction: Estimate
    relmse_share: float
    per_object: Mapping[str, Estimate] = field(default_factory=dict)
    bounce: int | None = None
    relmse_share_interval: Estimate | None = None
    per_group: Mapping[str, Estimate] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.image.setflags(write=False)
        object.__setattr__(self, "per_object", MappingProxyType(dict(self.per_object)))
        object.__setattr__(self, "per_group", MappingProxyType(dict(self.per_group)))
        object.__setattr__(self, "relmse_share", float(self.relmse_share))

    @property
    def spec(self) -> ComponentSpec:
        """Its entry in :data:`~compare.metrics.components.COMPONENTS` (title, formula, colour, …)."""
        return COMPONENTS[self.name]

    def diverging_map(self, *, limit: float | None = None) -> _colourmaps.ColourMappedImage:
        """Blue–white–red picture of the component's luminance (symmetric range, recorded)."""
        return _colourmaps.diverging(luminance(self.image), limit=limit)

    def to_dict(self) -> dict:
        """``{"value", "ci_low", "ci_high", "standard_error", "explained_by_noise", "relmse_share",
        "relmse_share_ci_low", "relmse_share_ci_high", "relmse_share_standard_error"}``."""
        out = self.energy_fraction.to_dict()
        out["relmse_share"] = self.relmse_share
        if self.relmse_share_interval is not None:
            out["relmse_share_ci_low"] = self.relmse_share_interval.ci_low
            out["relmse_share_ci_high"] = self.relmse_share_interval.ci_high
            out["relmse_share_standard_error"] = self.relmse_share_interval.standard_error
        if self.bounce is not None:
            out = {"bounce": self.bounce, **out}
        return out


@dataclass(frozen=True)
class AmbientFit:
    """The best constant ambient term and what it leaves.

    The constant RGB ambient radiance c minimising ‖(L + c·ρ_a) − G‖² over all
    pixels, per channel in closed form: c = Σ ρ_a (G − L) / Σ ρ_a² (0 for a
    channel where ρ_a is 0 everywhere).

    Attributes
    ----------
    radiance : numpy.ndarray, shape (3,)
        c, RGB radiance [W·m⁻²·sr⁻¹] (may be negative when L is too bright).
    radiance_ci_low, radiance_ci_high : numpy.ndarray, shape (3,)
        Its confidence interval per channel.
    residual : GapComponent
        G − (L + c·ρ_a), its energy fraction (CI) and its relMSE share.
    relmse_before, relmse_after : float
        Noise-corrected relMSE of L, and of L + c·ρ_a, against G.
    error_remaining : float
        ``relmse_after / relmse_before``: the part of the error a constant
        ambient cannot remove (nan when ``relmse_before`` ≤ 0).
    """

    radiance: np.ndarray
    radiance_ci_low: np.ndarray
    radiance_ci_high: np.ndarray
    residual: GapComponent
    relmse_before: float
    relmse_after: float
    error_remaining: float

    def __post_init__(self) -> None:
        for key in ("radiance", "radiance_ci_low", "radiance_ci_high"):
            getattr(self, key).setflags(write=False)

    def to_dict(self) -> dict:
        """``{"radiance", "radiance_ci_low", "radiance_ci_high", "residual", "relmse_before", "relmse_after",
        "error_remaining"}`` as plain lists and floats."""
        return {
            "radiance": self.radiance.tolist(),
            "radiance_ci_low": self.radiance_ci_low.tolist(),
            "radiance_ci_high": self.radiance_ci_high.tolist(),
            "residual": self.residual.to_dict(),
            "relmse_before": float(self.relmse_before),
            "relmse_after": float(self.relmse_after),
            "error_remaining": float(self.error_remaining),
        }


@dataclass(frozen=True)
class ObjectInfo:
    """An object of the id map: its id, pixel count and share of the reference's energy."""

    id: int
    pixels: int
    energy_share: float


@dataclass(frozen=True)
class GroupInfo:
    """A named group of objects: the ids of its objects present, its pixel count and share of the reference energy."""

    objects: tuple[int, ...]
    pixels: int
    energy_share: float


@dataclass(frozen=True)
class GapDecomposition:
    """The gap between local illumination and the reference, component by component.

    Attributes
    ----------
    parts : tuple of GapComponent
        Every component, in the registry's order
        (:func:`~compare.metrics.components.components_for`): the total, the
        additive parts, the bounces, beyond-K, the ambient residual, then
        components registered later.  The main ones are also attributes
        (:attr:`total`, :attr:`shadowing`, …).
    ambient_fit : AmbientFit or None
        Without ``ambient_reflectance``: None.
    reference : numpy.ndarray, shape (..., 3)
        Ḡ, the mean of the global passes.
    reference_standard_error : numpy.ndarray, shape (..., 3)
        Standard error of Ḡ per pixel and channel.
    reference_energy : float
        Σ Y(Ḡ) over all pixels [radiance × pixels].
    relmse : float
        Noise-corrected relMSE of L against G (the total error the shares divide).
    objects : Mapping of str to ObjectInfo
        Objects with at least one pixel, by name.
    parameters : Mapping
        Confidence, resampling, ε, pass counts, object names.
    specs : tuple of ComponentSpec
        The registry's entries when the decomposition was made (those without
        an instance here too: the JSON reports them as empty).
    groups : Mapping of str to GroupInfo
        The object groups asked for (``object_groups``), by name; empty otherwise.
    """

    parts: tuple[GapComponent, ...]
    ambient_fit: AmbientFit | None
    reference: np.ndarray
    reference_standard_error: np.ndarray
    reference_energy: float
    relmse: float
    objects: Mapping[str, ObjectInfo]
    parameters: Mapping[str, Any]
    specs: tuple[ComponentSpec, ...] = ()
    groups: Mapping[str, GroupInfo] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.reference.setflags(write=False)
        object.__setattr__(self, "groups", MappingProxyType(dict(self.groups)))
        self.reference_standard_error.setflags(write=False)
        object.__setattr__(self, "parts", tuple(self.parts))
        object.__setattr__(self, "objects", MappingProxyType(dict(self.objects)))
        object.__setattr__(self, "parameters", freeze(self.parameters))

    def component(self, name: str, bounce: int | None = None) -> GapComponent | None:
        """The component ``name`` (of bounce ``bounce`` for a per-bounce one), or None when it has none here."""
        for c in self.parts:
            if c.name == name and c.bounce == bounce:
                return c
        return None

    def _required(self, name: str) -> GapComponent:
        c = self.component(name)
        if c is None:  # pragma: no cover - the main components exist in every decomposition
            raise KeyError(name)
        return c

    @property
    def total(self) -> GapComponent:
        """G − L."""
        return self._required(TOTAL)

    @property
    def shadowing(self) -> GapComponent:
        """Lv − L."""
        return self._required("gap.shadowing")

    @property
    def ambient(self) -> GapComponent:
        """Lx − Lv: the unoccluded sky reflected exactly against the ambient term (0 without a sky)."""
        return self._required("gap.ambient")

    @property
    def sky_occlusion(self) -> GapComponent:
        """Ds − Ls: the sky's occlusion (0 without a sky)."""
        return self._required("gap.sky_occlusion")

    @property
    def light_shape(self) -> GapComponent:
        """(D − Ds) − (Lx − Ls): D − Lv without a sky."""
        return self._required("gap.light_shape")

    @property
    def indirect(self) -> GapComponent:
        """G − D."""
        return self._required("gap.indirect")

    @property
    def bounces(self) -> tuple[GapComponent, ...]:
        """G_k − G_{k−1} for k = 2 … K (empty without bounce passes)."""
        return tuple(c for c in self.parts if c.name == "gap.bounce")

    @property
    def bounces_beyond(self) -> GapComponent | None:
        """G − G_K: light of more than K bounces (None without bounce passes)."""
        return self.component("gap.bounces_beyond")

    def components(self) -> tuple[GapComponent, ...]:
        """Every component (:attr:`parts`): the four main ones, the bounces, beyond-K, the ambient residual, …"""
        return self.parts

    def _by_spec(self) -> list[tuple[ComponentSpec, list[GapComponent]]]:
        """Each spec (those recorded, else the registry's) with its instances here."""
        specs = self.specs or tuple(COMPONENTS.values())
        return [(spec, [c for c in self.parts if c.name == spec.name]) for spec in specs]

    def to_dict(self) -> dict:
        """Plain floats, lists and dicts for the JSON report.

        Keys: ``"reference_energy"``, ``"relmse"``, then every component of
        the registry in its order: ``"gap.total"``, ``"gap.shadowing"``,
        ``"gap.light_shape"``, ``"gap.indirect"`` (each ``{"value", "ci_low",
        "ci_high", "standard_error", "explained_by_noise", "relmse_share"}``,
        the value an energy fraction), ``"gap.bounces"`` (a per-bounce
        component's list, under its ``list_name``, each with ``"bounce"``),
        ``"gap.bounces_beyond"`` (None without bounces), ``"ambient_fit"``
        (the fit, with its residual; None without it); then ``"per_object"``
        (by name: ``"id"``, ``"pixels"``, ``"energy_share"`` and each
        component's energy fraction over the object), ``"per_group"`` (only
        with ``object_groups``: by group, ``"objects"``, ``"pixels"``,
        ``"energy_share"`` and each component's energy fraction over the
        group) and ``"parameters"``.
        """
        out: dict[str, Any] = {
            "reference_energy": float(self.reference_energy),
            "relmse": float(self.relmse),
        }
        for spec, found in self._by_spec():
            if spec.list_name is not None:
                out[spec.list_name] = [c.to_dict() for c in found]
            elif spec.fit is not None:
                out[FIT_IMAGES[spec.fit]] = self.ambient_fit.to_dict() if self.ambient_fit else None
            else:
                out[spec.name] = found[0].to_dict() if found else None
        per_object: dict[str, dict] = {}
        for name, info in self.objects.items():
            entry: dict[str, Any] = {"id": info.id, "pixels": info.pixels, "energy_share": float(info.energy_share)}
            for spec, found in self._by_spec():
                if spec.list_name is not None and found:
                    entry[spec.list_name] = [{"bounce": c.bounce, **c.per_object[name].to_dict()} for c in found]
                elif spec.list_name is None and found:
                    entry[spec.name] = found[0].per_object[name].to_dict()
            per_object[name] = entry
        out["per_object"] = per_object
        if self.groups:  # only when asked for: the layout is otherwise as before
            out["per_group"] = {name: self._group_dict(name, info) for name, info in self.groups.items()}
        out["parameters"] = plain(dict(self.parameters))
        return out

    def _group_dict(self, name: str, info: GroupInfo) -> dict:
        entry: dict[str, Any] = {"objects": list(info.objects), "pixels": info.pixels,
                                 "energy_share": float(info.energy_share)}
        for spec, found in self._by_spec():
            if spec.list_name is not None and found:
                entry[spec.list_name] = [{"bounce": c.bounce, **c.per_group[name].to_dict()} for c in found]
            elif spec.list_name is None and found:
                entry[spec.name] = found[0].per_group[name].to_dict()
        return entry
