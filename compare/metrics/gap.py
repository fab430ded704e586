"""The gap: what local illumination misses, split into its causes (DESIGN.md §4).

With L the local image, Lv local with shadow rays, D Mitsuba's direct
illumination, G its global illumination and G_k global illumination with at
most k bounces:

===============  =====================  ===========================================
component        image                  meaning
===============  =====================  ===========================================
gap.total        G − L                  everything the local model misses (signed)
gap.shadowing    Lv − L                 light the local model adds where lights are
                                        occluded (≤ 0)
gap.light_shape  D − Lv                 soft shadows, area-light shape (≈ 0 for
                                        point lights)
gap.indirect     G − D                  interreflection, colour bleeding, indirect
                                        specular
gap.bounce k+1   G_{k+1} − G_k          what bounce k + 1 adds
ambient_fit      G − (L + c·ρ_a)        what the best constant ambient c still misses
===============  =====================  ===========================================

The components are those of the registry :data:`~compare.metrics.components.COMPONENTS`,
each defined there once, as coefficients over the images; this module
computes whatever the registry holds.

total = shadowing + light shape + indirect exactly, as images.

Every component has an *energy fraction*: Σ Y(component) / Σ Y(G) (Rec. 709
luminance Y), per image and per object (each object's sums over its own
pixels), with a confidence interval from the passes; and a *share of the total
error*: the component's part of the relMSE of L against G.  Because relMSE is
quadratic, a component's share is its projection on the total gap,

    share_i = mean(w · c_i · T) / mean(w · T²),   T = G − L,  w = 1 / (G² + ε),

so that the shares of the three additive components sum to 1 (a negative share
means a component that cancels part of the others).  Both means are
noise-corrected: the products that contain Ḡ twice (T², indirect·T) have
E = true + Var(Ḡ), so Var(Ḡ) is subtracted (the bounce passes are taken to be
independent of the global passes; the weights w are taken at Ḡ, a
first-order approximation).  Shares are image-level only; they have
intervals from the same replicates as the energy fractions: with w held at Ḡ,
their sums are bilinear in the pass means, so every replicate's sums follow
exactly from per-pass sums of the one sweep (see :class:`_Shares`).

Passes: pass p of D, of G and of each G_k are independent renders; intervals
come from the delete-one jackknife over the pass index (all inputs' pass p
left out together, valid whether or not pass p of two inputs are correlated)
or from a seeded bootstrap over the pass index.  Energy fractions are ratios of
sums that are linear in the passes, so every replicate costs only a few
multiplications of per-pass sums.  Every input is read once, block by block
of pixels on the metric threads (:mod:`compare.metrics._parallel`), its values
checked and every sum taken while the block is in cache
(:mod:`compare.metrics._gap_sweep`); the shares' algebra is in
:mod:`compare.metrics._gap_shares`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from ..jsonable import plain
from . import colourmaps as _colourmaps
from ._checks import ImageValueError, check_channels, check_epsilon
from ._gap_shares import Shares
from ._gap_sweep import reduce
from ._resampling import Resampling
from .components import COMPONENTS, FIT_IMAGES, TOTAL, Component, ComponentSpec, bounce_image, combine, components_for
from .display import LUMINANCE_WEIGHTS, luminance
from .pair import DEFAULT_EPSILON
from .results import Estimate, freeze

__all__ = ["AmbientFit", "GapComponent", "GapDecomposition", "ObjectInfo", "decompose"]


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
    """

    name: str
    image: np.ndarray
    energy_fraction: Estimate
    relmse_share: float
    per_object: Mapping[str, Estimate] = field(default_factory=dict)
    bounce: int | None = None
    relmse_share_interval: Estimate | None = None

    def __post_init__(self) -> None:
        self.image.setflags(write=False)
        object.__setattr__(self, "per_object", MappingProxyType(dict(self.per_object)))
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

    def __post_init__(self) -> None:
        self.reference.setflags(write=False)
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
    def light_shape(self) -> GapComponent:
        """D − Lv."""
        return self._required("gap.light_shape")

    @property
    def indirect(self) -> GapComponent:
        """G − D."""
        return self._required("gap.indirect")

    @property
    def bounces(self) -> tuple[GapComponent, ...]:
        """G_{k+1} − G_k for k = 1 … K − 1 (empty without bounce passes)."""
        return tuple(c for c in self.parts if c.name == "gap.bounce")

    @property
    def bounces_beyond(self) -> GapComponent | None:
        """G − G_K: light of more than K bounces (None without bounce passes)."""
        return self.component("gap.bounces_beyond")

    def components(self) -> tuple[GapComponent, ...]:
        """Every component (:attr:`parts`): the four main ones, the bounces, beyond-K, the ambient residual, …"""
        return self.parts

    def _by_spec(self) -> list[tuple[ComponentSpec, list[GapComponent]]]:
        return [(spec, [c for c in self.parts if c.name == spec.name]) for spec in self.specs]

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
        component's energy fraction over the object) and ``"parameters"``.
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
        out["parameters"] = plain(dict(self.parameters))
        return out


# --------------------------------------------------------------------------- inputs


@dataclass
class _Inputs:
    """The checked inputs of :func:`decompose`, as given (their values are checked in the sweep)."""

    local: np.ndarray
    local_shadowed: np.ndarray
    direct: np.ndarray
    global_: np.ndarray
    bounces: np.ndarray | None
    rho: np.ndarray | None

    @property
    def shape(self) -> tuple[int, ...]:
        return self.local.shape

    @property
    def passes(self) -> int:
        return self.global_.shape[0]

    @property
    def bounce_counts(self) -> int:
        return 0 if self.bounces is None else self.bounces.shape[0]


def _check_shapes(local: ArrayLike, local_shadowed: ArrayLike, direct_passes: ArrayLike, global_passes: ArrayLike,
                  bounce_passes: ArrayLike | None, ambient_reflectance: ArrayLike | None) -> _Inputs:
    """Every input's shape, dtype and pass count (values come later, in the sweep)."""
    L_in = check_channels("local", local)
    shape = L_in.shape
    Lv_in = check_channels("local_shadowed", local_shadowed)
    if Lv_in.shape != shape:
        raise ImageValueError(f"local_shadowed must have the shape of local {shape}, got {Lv_in.shape}")
    D_in = check_channels("direct_passes", direct_passes, leading=1)
    G_in = check_channels("global_passes", global_passes, leading=1)
    for name, arr in (("direct_passes", D_in), ("global_passes", G_in)):
        if arr.shape[1:] != shape:
            raise ImageValueError(f"each pass of {name} must have the shape of local {shape}, got {arr.shape[1:]}")
    n_passes = G_in.shape[0]
    if n_passes < 2:
        raise ImageValueError(f"global_passes must hold at least 2 independent passes, got {n_passes}")
    if D_in.shape[0] != n_passes:
        raise ImageValueError(f"direct_passes and global_passes must hold the same number of passes "
                              f"(the interval leaves pass p of every input out together), got "
                              f"{D_in.shape[0]} and {n_passes}")
    B_in = None
    if bounce_passes is not None:
        B_in = check_channels("bounce_passes", bounce_passes, leading=2)
        if B_in.ndim != len(shape) + 2 or B_in.shape[2:] != shape or B_in.shape[1] != n_passes:
            raise ImageValueError(f"bounce_passes must have shape (K, {n_passes}, {', '.join(map(str, shape))}), "
                                  f"got {B_in.shape}")
        if B_in.shape[0] < 1:
            raise ImageValueError("bounce_passes must hold at least one bounce count (K ≥ 1)")
    rho_in = None
    if ambient_reflectance is not None:
        rho_in = check_channels("ambient_reflectance", ambient_reflectance)
        if rho_in.shape != shape:
            raise ImageValueError(f"ambient_reflectance must have the shape of local {shape}, got {rho_in.shape}")
    return _Inputs(L_in, Lv_in, D_in, G_in, B_in, rho_in)


def _object_labels(object_id: ArrayLike | None, object_names: Sequence[str] | Mapping[int, str] | None,
                   pixel_shape: tuple[int, ...]) -> tuple[np.ndarray | None, dict[int, str]]:
    """(object id per pixel, flattened int64, or None; id → name of every object present)."""
    if object_id is None:
        if object_names is not None:
            raise ValueError("object_names given without object_id")
        return None, {}
    ids = np.asarray(object_id)
    if ids.shape != tuple(pixel_shape):
        raise ImageValueError(f"object_id must have the images' pixel shape {tuple(pixel_shape)}, got {ids.shape}")
    if not np.issubdtype(ids.dtype, np.integer):
        raise TypeError(f"object_id must be an integer array, got dtype {ids.dtype}")
    if ids.size and ids.min() < 0:
        bad = ids < 0
        first = tuple(int(i) for i in np.unravel_index(int(np.argmax(bad)), ids.shape))
        raise ImageValueError(f"object_id has {int(bad.sum())} negative ids (first at index {first}); "
                              "0 is the background, 1..N the objects")
    present = [int(i) for i in np.flatnonzero(np.bincount(ids.ravel())) if i > 0]
    names: dict[int, str] = {}
    for i in present:
        if object_names is None:
            names[i] = f"object_{i}"
            continue
        try:
            names[i] = str(object_names[i])
        except (IndexError, KeyError):
            raise ValueError(f"object_names has no name for object id {i}; it must map every id present "
                             "(a sequence is indexed by id, entry 0 naming the background)") from None
    if len(set(names.values())) != len(names):
        raise ValueError(f"object names must be distinct, got {sorted(names.values())}")
    return ids.reshape(-1).astype(np.int64, copy=False), names




def _ratio(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        out = numerator / denominator
    return np.where(denominator != 0.0, out, np.nan)


# --------------------------------------------------------------------------- estimates


@dataclass
class _AmbientSums:
    """The ambient fit c = Σ ρ (G − L) / Σ ρ² per channel, its replicates and what it adds per label."""

    rho: np.ndarray            # (N, 3) ρ_a as given
    c_full: np.ndarray         # (3,)
    c_reps: np.ndarray         # (R, 3)
    c_low: np.ndarray          # (3,)
    c_high: np.ndarray         # (3,)
    fitted_full: np.ndarray    # (n_labels + 1,) Σ Y(c·ρ) per label
    fitted_reps: np.ndarray    # (R, n_labels + 1)


def _fit_ambient(red: Any, weights: np.ndarray, rs: Resampling, rho: np.ndarray) -> _AmbientSums:
    """c = Σ ρ (G − L) / Σ ρ², per channel (0 where ρ is 0 everywhere), from the sweep's sums."""
    rho_rho, rho_L = red.rho_rho, red.rho_l
    safe = np.where(rho_rho > 0, rho_rho, 1.0)
    c_full = np.where(rho_rho > 0, (red.rho_passes.mean(axis=0) - rho_L) / safe, 0.0)
    c_reps = np.where(rho_rho > 0, (weights @ red.rho_passes - rho_L) / safe, 0.0)
    c_low, c_high, _ = rs.bounds(c_full, c_reps)
    rho_sums = red.rho_labels  # (n_labels + 1, 3)
    fitted_full = (rho_sums * c_full) @ LUMINANCE_WEIGHTS  # Y of c·ρ summed per label
    fitted_reps = np.einsum("lc,rc->rl", rho_sums * LUMINANCE_WEIGHTS, c_reps)
    return _AmbientSums(rho, c_full, c_reps, c_low, c_high, fitted_full, fitted_reps)


class _Estimates:
    """Each component's energy fraction and relMSE share, with their intervals, from the sweep's sums.

    Energy fractions: the component's coefficients over the images' luminance
    sums per label (the passes' means, and every replicate's), over those of G.
    """

    def __init__(self, red: Any, rs: Resampling, counts: np.ndarray, stacks: dict[str, int], total: Component,
                 names: dict[int, str], shape: tuple[int, ...], n_pix: int, n_passes: int) -> None:
        self.red, self.rs, self.names, self.label_ids, self.shape = red, rs, names, sorted(names), shape
        self.weights = counts / counts.sum(axis=1, keepdims=True)
        means = {name: self._both(red.luminance[s]) for name, s in stacks.items()}
        self.full = {**{name: m[0] for name, m in means.items()}, **red.luminance_fixed}
        self.reps = {**{name: m[1] for name, m in means.items()}, **red.luminance_fixed}
        self.mG, self.rG = self.full["global"], self.reps["global"]
        self.shares = Shares(red, self.weights, counts, stacks, total, n_values=3 * n_pix, passes=n_passes)

    def _both(self, per_pass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full-sample mean and replicate means of per-pass values (P, ...)."""
        return per_pass.mean(axis=0), np.tensordot(self.weights, per_pass, axes=1)

    def _fraction(self, num_full: np.ndarray, num_reps: np.ndarray) -> tuple[Estimate, dict[str, Estimate]]:
        """Energy-fraction estimates (image, per object) from numerators over the G sums."""
        full = _ratio(num_full, self.mG)
        reps = _ratio(num_reps, self.rG)
        est = self.rs.interval(full, reps)
        return est[-1], {self.names[i]: est[i] for i in self.label_ids}

    def component(self, c: Component, fit: _AmbientSums | None) -> GapComponent:
        """The :class:`GapComponent` of ``c`` (a fitted one needs ``fit``)."""
        image = self.red.images[c.terms]
        num_full, num_reps = combine(c.terms, self.full), combine(c.terms, self.reps)
        if c.fit is not None:
            image = (image - fit.c_full * fit.rho).astype(image.dtype, copy=False)
            num_full, num_reps = num_full - fit.fitted_full, num_reps - fit.fitted_reps
        frac, per_object = self._fraction(num_full, num_reps)
        share_full, share_reps = self.shares.share(c)
        return GapComponent(c.name, image.reshape(self.shape), frac, share_full, per_object, c.bounce,
                            self.shares.interval(self.rs, share_full, share_reps))


# --------------------------------------------------------------------------- decompose


def decompose(*, local: ArrayLike, local_shadowed: ArrayLike, direct_passes: ArrayLike, global_passes: ArrayLike,
              bounce_passes: ArrayLike | None = None, object_id: ArrayLike | None = None,
              object_names: Sequence[str] | Mapping[int, str] | None = None,
              ambient_reflectance: ArrayLike | None = None, confidence: float = 0.95, rng_seed: int = 0,
              resampling: str = "jackknife", resamples: int = 1000,
              epsilon: float = DEFAULT_EPSILON) -> GapDecomposition:
    """Split the gap between local illumination and path tracing into its causes.

    Parameters
    ----------
    local : array_like, shape (..., 3)
        L, the local (physical Phong / Blinn-Phong) image, linear radiance
        [W·m⁻²·sr⁻¹], deterministic.
    local_shadowed : array_like, shape (..., 3)
        Lv, local illumination with shadow rays, deterministic.
    direct_passes : array_like, shape (P, ..., 3)
        Independent passes of D, Mitsuba's direct illumination.
    global_passes : array_like, shape (P, ..., 3)
        Independent passes of G, Mitsuba's global illumination (the reference);
        same P as ``direct_passes``, from different seeds.
    bounce_passes : array_like, shape (K, P, ..., 3), optional
        G_k for k = 1 … K: at most k bounces (cumulative; G_1 ≈ D), P passes each.
    object_id : array_like of int, shape (...), optional
        Per-pixel object id: 0 background (no per-object entry), 1 … N objects.
    object_names : sequence or mapping, optional
        Name of each id: a sequence indexed by id (entry 0 names the
        background) or a mapping id → name.  Default ``"object_<id>"``.
    ambient_reflectance : array_like, shape (..., 3), optional
        ρ_a per pixel (dimensionless, ≥ 0), for the ambient fit.
    confidence : float
        Confidence level of every interval.
    rng_seed : int
        Seed of the bootstrap (unused by the jackknife).
    resampling : {"jackknife", "bootstrap"}
        Interval method over the pass index (default: delete-one jackknife).
    resamples : int
        Bootstrap draws.
    epsilon : float
        ε of relMSE, (x − r)² / (r² + ε), for the error shares.

    Returns
    -------
    GapDecomposition

    Raises
    ------
    ImageValueError
        Shapes that disagree, NaN/inf or negative radiance, fewer than 2 passes,
        pass counts that differ between inputs.
    """
    rs = Resampling(resampling, confidence, resamples, rng_seed)
    epsilon = check_epsilon(epsilon)
    given = _check_shapes(local, local_shadowed, direct_passes, global_passes, bounce_passes, ambient_reflectance)
    shape, n_passes, K = given.shape, given.passes, given.bounce_counts
    labels, names = _object_labels(object_id, object_names, shape[:-1])
    specs = tuple(COMPONENTS.values())
    parts = components_for(K, ambient_fit=given.rho is not None)  # what the registry holds, for these inputs
    total = next(c for c in parts if c.name == TOTAL)

    # ---- flatten pixels: (N, 3) images, (P, N, 3) passes; their values are checked in the sweep
    n_pix = int(np.prod(shape[:-1], dtype=np.int64))
    rho2 = given.rho.reshape(n_pix, 3) if given.rho is not None else None
    n_labels = (int(labels.max()) + 1) if labels is not None and labels.size else 1
    stacks = [("global", given.global_.reshape(n_passes, n_pix, 3)),
              ("direct", given.direct.reshape(n_passes, n_pix, 3))]
    if given.bounces is not None:
        stacks += list(zip((bounce_image(k + 1) for k in range(K)), given.bounces.reshape(K, n_passes, n_pix, 3)))
    fixed = [("local", given.local.reshape(n_pix, 3)), ("local_shadowed", given.local_shadowed.reshape(n_pix, 3))]
    originals = {"local": given.local, "local_shadowed": given.local_shadowed}
    if given.rho is not None:
        originals["ambient_reflectance"] = given.rho
    originals.update({"global_passes": given.global_, "direct_passes": given.direct})
    if given.bounces is not None:
        originals["bounce_passes"] = given.bounces

    # ---- one sweep over blocks of pixels: checks, means, per-pass sums, component images, share sums
    rows = list(dict.fromkeys(c.terms for c in parts))  # a fitted component shares its base's image
    red = reduce(stacks, fixed, rho2, rows, total.terms, labels, n_labels, epsilon, rs.method != "jackknife",
                 originals)
    est = _Estimates(red, rs, rs.counts(n_passes).astype(np.float64),
                     {name: s for s, (name, _) in enumerate(stacks)}, total, names, shape, n_pix, n_passes)
    fit = None
    if rho2 is not None:
        fit = _fit_ambient(red, est.weights, rs, rho2)
        est.shares.add_ambient(fit.c_full, fit.c_reps)
    done = [est.component(c, fit) for c in parts]

    ambient = None
    if fit is not None:
        residual = next(g for g, c in zip(done, parts) if c.fit is not None)
        before, after = est.shares.total_error, est.shares.ambient_after
        ambient = AmbientFit(fit.c_full, np.asarray(fit.c_low, dtype=np.float64),
                             np.asarray(fit.c_high, dtype=np.float64), residual, before, after,
                             after / before if before > 0 else float("nan"))
    pixel_counts = np.bincount(labels, minlength=n_labels) if labels is not None else np.array([n_pix])
    mG, label_ids = est.mG, sorted(names)
    objects = {names[i]: ObjectInfo(i, int(pixel_counts[i]), float(_ratio(mG[i], mG[-1]))) for i in label_ids}
    parameters = {
        **rs.to_dict(), "passes": n_passes, "epsilon": epsilon,
        "bounce_counts": K,
        "luminance_weights": LUMINANCE_WEIGHTS.tolist(),
        "energy_fraction": "sum(Y(component)) / sum(Y(G)), Rec. 709 Y",
        "relmse_share": "mean(w c T) / mean(w T^2), w = 1/(G^2 + epsilon), T = G - L, noise-corrected",
        "object_names": {str(i): names[i] for i in label_ids},
    }
    return GapDecomposition(tuple(done), ambient, red.mean_g.reshape(shape), red.standard_error.reshape(shape),
                            float(mG[-1]), est.shares.total_error, objects, parameters, specs)
