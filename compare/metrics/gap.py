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
first-order approximation).  Shares are image-level only.

Passes: pass p of D, of G and of each G_k are independent renders; intervals
come from the delete-one jackknife over the pass index (all inputs' pass p
left out together, valid whether or not pass p of two inputs are correlated)
or from a seeded bootstrap over the pass index.  Energy fractions are ratios of
sums that are linear in the passes, so every replicate costs only a few
multiplications of per-pass sums.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np

from . import colourmaps as _colourmaps
from ._checks import ImageValueError, check_channels, check_values
from ._resampling import Resampling
from .display import LUMINANCE_WEIGHTS, luminance
from .images import DEFAULT_EPSILON
from .results import Estimate, _freeze, _plain

#: Names of the additive components, in report order.
COMPONENTS = ("gap.total", "gap.shadowing", "gap.light_shape", "gap.indirect")


@dataclass(frozen=True)
class GapComponent:
    """One component of the gap.

    Attributes
    ----------
    name : str
        ``"gap.total"``, ``"gap.shadowing"``, ``"gap.light_shape"``,
        ``"gap.indirect"``, ``"gap.bounce"`` (with ``bounce``),
        ``"gap.bounces_beyond"`` or ``"ambient_fit.residual"``.
    image : numpy.ndarray, shape (..., 3)
        Signed linear radiance of the component (read-only).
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
    """

    name: str
    image: np.ndarray
    energy_fraction: Estimate
    relmse_share: float
    per_object: Mapping[str, Estimate] = field(default_factory=dict)
    bounce: int | None = None

    def __post_init__(self) -> None:
        self.image.setflags(write=False)
        object.__setattr__(self, "per_object", MappingProxyType(dict(self.per_object)))
        object.__setattr__(self, "relmse_share", float(self.relmse_share))

    def diverging_map(self, *, limit: float | None = None) -> _colourmaps.ColourMappedImage:
        """Blue–white–red picture of the component's luminance (symmetric range, recorded)."""
        return _colourmaps.diverging(luminance(self.image), limit=limit)

    def to_dict(self) -> dict:
        """``{"value", "ci_low", "ci_high", "standard_error", "explained_by_noise", "relmse_share"}``."""
        out = self.energy_fraction.to_dict()
        out["relmse_share"] = self.relmse_share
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
    total, shadowing, light_shape, indirect : GapComponent
        total = shadowing + light_shape + indirect, as images.
    bounces : tuple of GapComponent
        G_{k+1} − G_k for k = 1 … K − 1 (empty without bounce passes).
    bounces_beyond : GapComponent or None
        G − G_K: light of more than K bounces.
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
    """

    total: GapComponent
    shadowing: GapComponent
    light_shape: GapComponent
    indirect: GapComponent
    bounces: tuple[GapComponent, ...]
    bounces_beyond: GapComponent | None
    ambient_fit: AmbientFit | None
    reference: np.ndarray
    reference_standard_error: np.ndarray
    reference_energy: float
    relmse: float
    objects: Mapping[str, ObjectInfo]
    parameters: Mapping[str, Any]

    def __post_init__(self) -> None:
        self.reference.setflags(write=False)
        self.reference_standard_error.setflags(write=False)
        object.__setattr__(self, "objects", MappingProxyType(dict(self.objects)))
        object.__setattr__(self, "parameters", _freeze(self.parameters))

    def components(self) -> tuple[GapComponent, ...]:
        """Every component: the four main ones, the bounces, beyond-K, the ambient residual."""
        out = [self.total, self.shadowing, self.light_shape, self.indirect, *self.bounces]
        if self.bounces_beyond is not None:
            out.append(self.bounces_beyond)
        if self.ambient_fit is not None:
            out.append(self.ambient_fit.residual)
        return tuple(out)

    def to_dict(self) -> dict:
        """Plain floats, lists and dicts for the JSON report.

        Keys: ``"gap.total"``, ``"gap.shadowing"``, ``"gap.light_shape"``,
        ``"gap.indirect"`` (each ``{"value", "ci_low", "ci_high",
        "standard_error", "explained_by_noise", "relmse_share"}``, the value an
        energy fraction), ``"gap.bounces"`` (a list of those with ``"bounce"``),
        ``"gap.bounces_beyond"`` (or None), ``"ambient_fit"`` (or None),
        ``"per_object"`` (by name: ``"id"``, ``"pixels"``, ``"energy_share"`` and
        each component's energy fraction over the object), ``"reference_energy"``,
        ``"relmse"`` and ``"parameters"``.
        """
        out: dict[str, Any] = {
            "reference_energy": float(self.reference_energy),
            "relmse": float(self.relmse),
        }
        for c in (self.total, self.shadowing, self.light_shape, self.indirect):
            out[c.name] = c.to_dict()
        out["gap.bounces"] = [b.to_dict() for b in self.bounces]
        out["gap.bounces_beyond"] = self.bounces_beyond.to_dict() if self.bounces_beyond else None
        out["ambient_fit"] = self.ambient_fit.to_dict() if self.ambient_fit else None
        per_object: dict[str, dict] = {}
        for name, info in self.objects.items():
            entry: dict[str, Any] = {"id": info.id, "pixels": info.pixels, "energy_share": float(info.energy_share)}
            for c in (self.total, self.shadowing, self.light_shape, self.indirect):
                entry[c.name] = c.per_object[name].to_dict()
            if self.bounces:
                entry["gap.bounces"] = [{"bounce": b.bounce, **b.per_object[name].to_dict()} for b in self.bounces]
            if self.bounces_beyond is not None:
                entry["gap.bounces_beyond"] = self.bounces_beyond.per_object[name].to_dict()
            if self.ambient_fit is not None:
                entry["ambient_fit.residual"] = self.ambient_fit.residual.per_object[name].to_dict()
            per_object[name] = entry
        out["per_object"] = per_object
        out["parameters"] = _plain(dict(self.parameters))
        return out


# --------------------------------------------------------------------------- helpers


def _object_labels(object_id, object_names, pixel_shape) -> tuple[np.ndarray | None, dict[int, str]]:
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
    present = [int(i) for i in np.unique(ids) if i > 0]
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


class _Sums:
    """Per-pass sums of RGB over each label (object id) and over the whole image."""

    def __init__(self, labels: np.ndarray | None, n_labels: int, n_pixels: int):
        self.labels = labels
        self.n_labels = n_labels
        self._matrix = None
        if labels is not None:
            from scipy import sparse

            self._matrix = sparse.csr_matrix(
                (np.ones(n_pixels), (labels, np.arange(n_pixels))), shape=(n_labels, n_pixels))

    def rgb(self, image: np.ndarray) -> np.ndarray:
        """(n_labels + 1, 3) float64 sums of one (N, 3) image; the last row is the whole image."""
        if self._matrix is None:
            total = np.sum(image, axis=0, dtype=np.float64)
            return np.stack([total, total])
        per_label = np.asarray(self._matrix @ image, dtype=np.float64)
        return np.concatenate([per_label, per_label.sum(axis=0, keepdims=True)])

    def luminance(self, image: np.ndarray) -> np.ndarray:
        """(n_labels + 1,) sums of the luminance of one (N, 3) image."""
        return self.rgb(image) @ LUMINANCE_WEIGHTS


@dataclass
class _PassSums:
    """What one sweep over a stack of passes gives: mean, variance of the mean, per-pass sums."""

    mean: np.ndarray                  # (N, 3) float64
    variance: np.ndarray | None       # (N, 3) variance of the mean, when asked for
    luminance: np.ndarray             # (P, n_labels + 1) Σ Y per label and over the image
    weighted: np.ndarray | None       # (P, 3) Σ ρ·x per channel, when ρ is given


def _sweep(name: str, passes: np.ndarray, original: np.ndarray, sums: _Sums, *, variance: bool = False,
           rho: np.ndarray | None = None) -> _PassSums:
    """Check and reduce passes (P, N, 3) one pass at a time (each pass stays in cache).

    Every pass is checked for NaN/±inf and negative values (on failure the
    whole stack ``original``, in its given shape, is checked again so that the
    error names the count and the index ``(pass, pixel…)`` of the first bad
    pixel, as :func:`check_values` does), accumulated in
    float64 for the mean (and the variance, shifted by the first pass to avoid
    cancellation), and summed per label.
    """
    n = passes.shape[0]
    acc = np.zeros(passes.shape[1:], dtype=np.float64)
    acc2 = np.zeros_like(acc) if variance else None
    shift = np.asarray(passes[0], dtype=np.float64) if variance else None
    lum = np.empty((n, sums.n_labels + 1))
    weighted = np.empty((n, 3)) if rho is not None else None
    for p in range(n):
        x = passes[p]
        try:
            check_values(name, x, convert=False)
        except ImageValueError:
            # Report the index in the whole stack: (pass, pixel...).
            check_values(name, original, convert=False)
            raise
        x = np.asarray(x, dtype=np.float64)
        lum[p] = sums.luminance(x)
        if weighted is not None:
            weighted[p] = np.einsum("nc,nc->c", rho, x)
        if variance:
            d = x - shift
            acc += d
            acc2 += d * d
        else:
            acc += x
    if variance:
        mean = shift + acc / n
        var = np.maximum(acc2 - acc * acc / n, 0.0) / (n * (n - 1))
        return _PassSums(mean, var, lum, weighted)
    return _PassSums(acc / n, None, lum, weighted)


def _ratio(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        out = numerator / denominator
    return np.where(denominator != 0.0, out, np.nan)


# --------------------------------------------------------------------------- decompose


def decompose(*, local, local_shadowed, direct_passes, global_passes, bounce_passes=None,
              object_id=None, object_names: Sequence[str] | Mapping[int, str] | None = None,
              ambient_reflectance=None, confidence: float = 0.95, rng_seed: int = 0,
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
    epsilon = float(epsilon)
    if not (np.isfinite(epsilon) and epsilon > 0):
        raise ValueError(f"epsilon must be a positive finite radiance, got {epsilon}")

    # ---- shapes first, then values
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
    labels, names = _object_labels(object_id, object_names, shape[:-1])

    L = check_values("local", L_in)
    Lv = check_values("local_shadowed", Lv_in)
    rho = check_values("ambient_reflectance", rho_in) if rho_in is not None else None

    # ---- flatten pixels: (N, 3) images, (P, N, 3) passes
    n_pix = int(np.prod(shape[:-1], dtype=np.int64))
    L2, Lv2 = L.reshape(n_pix, 3), Lv.reshape(n_pix, 3)
    rho2 = rho.reshape(n_pix, 3) if rho is not None else None
    n_labels = (int(labels.max()) + 1) if labels is not None and labels.size else 1
    sums = _Sums(labels, n_labels, n_pix)

    # ---- one sweep per stack: checks, means, the reference's variance of the mean, per-pass sums
    D_sweep = _sweep("direct_passes", D_in.reshape(n_passes, n_pix, 3), D_in, sums)
    G_sweep = _sweep("global_passes", G_in.reshape(n_passes, n_pix, 3), G_in, sums, variance=True, rho=rho2)
    B_sweeps = []
    if B_in is not None:
        B3 = B_in.reshape(B_in.shape[0], n_passes, n_pix, 3)
        B_sweeps = [_sweep("bounce_passes", B3[k], B_in, sums) for k in range(B3.shape[0])]
    D_mean, G_mean, G_var = D_sweep.mean, G_sweep.mean, G_sweep.variance
    S_D, S_G = D_sweep.luminance, G_sweep.luminance
    S_L, S_Lv = sums.luminance(L2), sums.luminance(Lv2)
    weights = rs.mean_weights(n_passes)  # (R, P)

    def both(per_pass: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Full-sample mean and replicate means of per-pass values (P, ...)."""
        return per_pass.mean(axis=0), np.tensordot(weights, per_pass, axes=1)

    mD, rD = both(S_D)
    mG, rG = both(S_G)

    label_ids = sorted(names)

    def estimate(num_full, num_reps) -> tuple[Estimate, dict[str, Estimate]]:
        """Energy-fraction estimates (image, per object) from numerators over the G sums."""
        full = _ratio(num_full, mG)
        reps = _ratio(num_reps, rG)
        est = rs.interval(full, reps)
        return est[-1], {names[i]: est[i] for i in label_ids}

    # ---- relMSE shares (noise-corrected), see the module notes
    T = G_mean - L2
    w = 1.0 / (G_mean * G_mean + epsilon)
    wT = (w * T).ravel()
    n_values = wT.size
    bias = float(np.vdot(w.ravel(), G_var.ravel())) / n_values  # mean(w · Var(Ḡ))
    total_err = float(np.vdot(wT, T.ravel())) / n_values - bias

    def share(image: np.ndarray, contains_reference: bool) -> float:
        if not total_err > 0.0:
            return float("nan")
        num = float(np.vdot(np.ascontiguousarray(image).ravel(), wT)) / n_values
        if contains_reference:
            num -= bias
        return num / total_err

    def component(name, image, num_full, num_reps, contains_reference, bounce=None) -> GapComponent:
        frac, per_object = estimate(num_full, num_reps)
        return GapComponent(name, image.reshape(shape), frac, share(image, contains_reference),
                            per_object, bounce)

    shadowing_img = Lv2 - L2
    light_shape_img = D_mean - Lv2
    indirect_img = G_mean - D_mean
    total = component("gap.total", T, mG - S_L, rG - S_L, True)
    shadowing = component("gap.shadowing", shadowing_img, S_Lv - S_L, np.broadcast_to(S_Lv - S_L, rG.shape), False)
    light_shape = component("gap.light_shape", light_shape_img, mD - S_Lv, rD - S_Lv, False)
    indirect = component("gap.indirect", indirect_img, mG - mD, rG - rD, True)

    # ---- bounces
    bounces: list[GapComponent] = []
    beyond = None
    if B_sweeps:
        K = len(B_sweeps)
        B_mean = [b.mean for b in B_sweeps]
        S_B = [both(b.luminance) for b in B_sweeps]
        for k in range(K - 1):
            img = B_mean[k + 1] - B_mean[k]
            bounces.append(component("gap.bounce", img, S_B[k + 1][0] - S_B[k][0], S_B[k + 1][1] - S_B[k][1],
                                     False, bounce=k + 2))
        beyond = component("gap.bounces_beyond", G_mean - B_mean[-1], mG - S_B[-1][0], rG - S_B[-1][1], True)

    # ---- ambient fit: c = Σ ρ (G − L) / Σ ρ², per channel
    ambient = None
    if rho2 is not None:
        rho_rho = np.einsum("nc,nc->c", rho2, rho2)
        rho_L = np.einsum("nc,nc->c", rho2, L2)
        rho_G = G_sweep.weighted
        safe = np.where(rho_rho > 0, rho_rho, 1.0)
        c_full = np.where(rho_rho > 0, (rho_G.mean(axis=0) - rho_L) / safe, 0.0)
        c_reps = np.where(rho_rho > 0, (weights @ rho_G - rho_L) / safe, 0.0)
        c_low, c_high, _ = rs.bounds(c_full, c_reps)
        rho_sums = sums.rgb(rho2)  # (n_labels + 1, 3)
        fitted_full = (rho_sums * c_full) @ LUMINANCE_WEIGHTS  # Y of c·ρ summed per label
        fitted_reps = np.einsum("lc,rc->rl", rho_sums * LUMINANCE_WEIGHTS, c_reps)
        residual_img = T - c_full * rho2
        residual = component("ambient_fit.residual", residual_img, mG - S_L - fitted_full,
                             rG - S_L - fitted_reps, True)
        after = float(np.vdot((w * residual_img).ravel(), residual_img.ravel())) / n_values - bias
        ambient = AmbientFit(c_full, np.asarray(c_low, dtype=np.float64), np.asarray(c_high, dtype=np.float64),
                             residual, total_err, after, after / total_err if total_err > 0 else float("nan"))

    counts = np.bincount(labels, minlength=n_labels) if labels is not None else np.array([n_pix])
    objects = {names[i]: ObjectInfo(i, int(counts[i]), float(_ratio(mG[i], mG[-1]))) for i in label_ids}
    parameters = {
        **rs.to_dict(), "passes": n_passes, "epsilon": epsilon,
        "bounce_counts": len(B_sweeps),
        "luminance_weights": LUMINANCE_WEIGHTS.tolist(),
        "energy_fraction": "sum(Y(component)) / sum(Y(G)), Rec. 709 Y",
        "relmse_share": "mean(w c T) / mean(w T^2), w = 1/(G^2 + epsilon), T = G - L, noise-corrected",
        "object_names": {str(i): names[i] for i in label_ids},
    }
    return GapDecomposition(total, shadowing, light_shape, indirect, tuple(bounces), beyond, ambient,
                            G_mean.reshape(shape), np.sqrt(G_var).reshape(shape), float(mG[-1]), total_err,
                            objects, parameters)
