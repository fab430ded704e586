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
checked and every sum taken while the block is in cache.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import numpy as np

from . import _parallel
from . import colourmaps as _colourmaps
from ._checks import ImageValueError, check_channels, check_values
from ._resampling import Resampling
from .display import LUMINANCE_WEIGHTS, luminance
from ..jsonable import plain
from .pair import DEFAULT_EPSILON
from .results import Estimate, freeze

#: Pixels per block of the decomposition's sweep: with 8 float32 passes, 8192 pixels are 768 KiB per stack.
_BLOCK_PIXELS = 8192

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
        object.__setattr__(self, "parameters", freeze(self.parameters))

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
        out["parameters"] = plain(dict(self.parameters))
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


class _BadPasses(Exception):
    """Raised inside a block when an input holds NaN/±inf or negative values (the caller reports it)."""

    def __init__(self, name: str):
        super().__init__(name)
        self.name = name


def _per_channel_dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Σ_n x[p, n, c] · y[n, c, j] as (P, 3, J): einsum("pnc,ncj->pcj") through BLAS (2× faster)."""
    return (x.transpose(2, 0, 1) @ y.transpose(1, 0, 2)).transpose(1, 0, 2)


@dataclass
class _Reduction:
    """What one blockwise sweep over the inputs gives (see :func:`_reduce`).

    Stacks s = 0 (G), 1 (D), 2 … K + 1 (G_1 … G_K); δ_{s,p} = pass p − mean of stack s;
    w = 1 / (Ḡ² + ε) and T = Ḡ − L per pixel and channel; sums run over every pixel and channel.
    Sums "per label" have n_labels + 1 entries: one per object id, the last over the whole image.
    """

    mean_g: np.ndarray           # (N, 3) float64 Ḡ, the mean of the global passes
    standard_error: np.ndarray   # (N, 3) float64 standard error of Ḡ
    luminance: list              # per stack, (P, n_labels + 1): Σ Y of each pass per label
    luminance_local: np.ndarray  # (2, n_labels + 1): Σ Y of L and of Lv per label
    images: dict                 # component name → (N, 3) signed image, in the passes' precision
    point: dict                  # component name → Σ w c T
    linear_g: dict               # component name → (P,) Σ w c δ_{G,p}
    linear_t: np.ndarray         # (S, P) Σ w T δ_{s,p}
    cross: np.ndarray            # (S, P, P) Σ w δ_{s,p} δ_{G,p'}, or its diagonals (S, P)
    rho_passes: np.ndarray | None     # (P, 3) Σ ρ x_p of the global passes per channel
    rho_w_t: np.ndarray | None        # (3,) Σ w ρ T per channel
    rho_w_rho: np.ndarray | None      # (3,) Σ w ρ² per channel
    rho_w_dg: np.ndarray | None       # (P, 3) Σ w ρ δ_{G,p} per channel
    rho_rho: np.ndarray | None        # (3,) Σ ρ² per channel
    rho_l: np.ndarray | None          # (3,) Σ ρ L per channel
    rho_labels: np.ndarray | None     # (n_labels + 1, 3) Σ ρ per label and channel


def _reduce(stacks, originals, L, Lv, rho, labels, n_labels, epsilon, full_cross) -> _Reduction:
    """One sweep over blocks of pixels: checks, means, per-pass sums and the share matrices.

    ``stacks`` are (name, passes (P, N, 3)) with G first, D second, then the
    bounce counts; ``L``, ``Lv``, ``rho`` (ρ_a or None) the deterministic
    (N, 3) images as given; ``originals`` every input as given, by argument
    name (for error messages).  Each block reads its pixels of every input
    once, checks them and takes every sum while they are in cache.  Blocks run
    on the metric threads and write disjoint slices of the full-size outputs.
    ``full_cross``: the (P, P) matrices Σ w δ_{s,p} δ_{G,p'} (for the
    bootstrap); otherwise only their diagonals, all the jackknife needs.
    """
    n_pix = L.shape[0]
    P = stacks[0][1].shape[0]
    # float32 passes (what the renderers give) are reduced in float32 within a block, every sum over
    # a block's pixels then added up in float64: rounding stays ~1e-6 relative, far below the noise.
    dtype = np.float32 if all(p.dtype in (np.float16, np.float32) for _, p in stacks) else np.float64
    uniform = np.full(P, 1.0 / P, dtype=dtype)
    lum_w = LUMINANCE_WEIGHTS.astype(dtype)
    eps = dtype(epsilon)
    S = len(stacks)
    K = S - 2
    names = ["gap.total", "gap.shadowing", "gap.light_shape", "gap.indirect"]
    names += [f"gap.bounce.{k + 2}" for k in range(K - 1)] + (["gap.bounces_beyond"] if K else [])
    deterministic = [("local", L), ("local_shadowed", Lv)] + ([("ambient_reflectance", rho)] if rho is not None else [])
    # Full-size outputs: Ḡ and its standard error in float64, the component images in the passes'
    # precision (differences of means rounded to it anyway).  Nothing else is written full-size: the
    # other stacks' means stay inside their block (every full-size array written costs memory
    # traffic the sweep is bound by).  The 2-D BLAS products go through np.dot: measured here, a
    # (7, n) × (n, 8) product ran 2× faster on two threads through np.dot, not at all through matmul.
    mean_g = np.empty((n_pix, 3))
    standard_error = np.empty((n_pix, 3))
    images_all = np.empty((len(names), n_pix, 3), dtype=dtype)  # written in place by the blocks
    images = dict(zip(names, images_all))

    def block(b: slice) -> dict:
        nb = b.stop - b.start
        for name, image in deterministic:
            part = image[b]
            if not (np.isfinite(part).all() and part.min() >= 0):
                raise _BadPasses(name)
        if labels is not None:
            onehot = np.zeros((nb, n_labels + 1), dtype=dtype)
            onehot[np.arange(nb), labels[b]] = 1.0
            onehot[:, -1] = 1.0

        def per_label(rows: np.ndarray) -> np.ndarray:
            """Sums of rows (M, nb) over each label and the whole block: (M, n_labels + 1), float64."""
            if labels is None:
                return np.repeat(rows.sum(axis=1, keepdims=True, dtype=np.float64), 2, axis=1)
            return np.dot(rows, onehot.astype(rows.dtype, copy=False)).astype(np.float64, copy=False)

        # Every stack's means (S, 3 nb) and deviations δ (S, P, 3 nb) side by side: each sum below is
        # then one numpy call for all stacks (fewer, longer calls: measured faster on two threads).
        means = np.empty((S, 3 * nb), dtype=dtype)
        dev = np.empty((S, P, 3 * nb), dtype=dtype)
        for s, (name, passes) in enumerate(stacks):
            x = np.asarray(passes[:, b], dtype=dtype).reshape(P, -1)
            np.dot(uniform, x, out=means[s])
            if x.min() < 0:
                raise _BadPasses(name)
            np.subtract(x, means[s], out=dev[s])
        if not np.isfinite(means).all():  # NaN/±inf in any pass make its stack's mean non-finite
            raise _BadPasses(stacks[int(np.argmin(np.isfinite(means).all(axis=1)))][0])
        out: dict = {}
        # Per-pass sums as Σ a·m (the same for every pass) + Σ a·δ_p: the part that differs between
        # passes, which the intervals are made of, is summed apart from the large common part.
        y = dev.reshape(S * P, nb, 3) @ lum_w
        y_mean = means.reshape(S, nb, 3) @ lum_w
        out["luminance"] = (per_label(y).reshape(S, P, -1) + per_label(y_mean)[:, None, :])
        g, dev_g = means[0].reshape(nb, 3), dev[0]
        mean_g[b] = g
        standard_error[b] = np.sqrt(np.einsum("pn,pn->n", dev_g, dev_g) / (P * (P - 1))).reshape(nb, 3)
        w = 1 / (g * g + eps)
        wt = (w * (g - L[b].astype(dtype))).ravel()
        w_dg = dev_g * w.ravel()
        flat = dev.reshape(S * P, -1)
        out["linear_t"] = np.dot(flat, wt).reshape(S, P)
        out["cross"] = (np.dot(flat, w_dg.T).reshape(S, P, P) if full_cross
                        else np.einsum("spn,pn->sp", dev, w_dg))  # (np.vecdot holds the GIL)
        m = means.reshape(S, nb, 3)
        l_b, lv_b = L[b].astype(dtype), Lv[b].astype(dtype)
        matrix = images_all[:, b]  # (components, nb, 3): each row one component's block
        comps = dict(zip(names, matrix))
        np.subtract(g, l_b, out=comps["gap.total"])
        np.subtract(lv_b, l_b, out=comps["gap.shadowing"])
        np.subtract(m[1], lv_b, out=comps["gap.light_shape"])
        np.subtract(g, m[1], out=comps["gap.indirect"])
        if K:
            np.subtract(m[3:], m[2:-1], out=matrix[4:3 + K])  # gap.bounce.k+2 = G_{k+2} − G_{k+1}
            np.subtract(g, m[1 + K], out=comps["gap.bounces_beyond"])
        matrix = matrix.reshape(len(names), -1)  # a view: each block of a row is contiguous
        out["point"] = np.dot(matrix, wt)
        out["linear_g"] = np.dot(matrix, w_dg.T)
        # The deterministic images' sums, taken in float64 (they have no mean and deviation to split).
        out["luminance_local"] = per_label(np.stack([L[b] @ LUMINANCE_WEIGHTS, Lv[b] @ LUMINANCE_WEIGHTS]))
        if rho is not None:
            r = rho[b].astype(dtype)
            r64 = rho[b].astype(np.float64, copy=False)
            wr = w * r
            rho_dg = _per_channel_dot(dev_g.reshape(P, nb, 3), np.stack([r, wr], axis=-1))  # (P, 3, 2)
            out["rho_passes"] = (np.asarray(rho_dg[..., 0], dtype=np.float64)
                                 + np.einsum("nc,nc->c", mean_g[b], r64))
            out["rho_w_dg"] = rho_dg[..., 1]
            out["rho_w_t"] = np.einsum("nc,nc->c", wr, comps["gap.total"])
            out["rho_w_rho"] = np.einsum("nc,nc->c", wr, r)
            out["rho_rho"] = np.einsum("nc,nc->c", r64, r64)
            out["rho_l"] = np.einsum("nc,nc->c", r64, L[b])
            out["rho_labels"] = per_label(np.ascontiguousarray(r64.T)).T
        # Sums over the block's pixels are added up over blocks in float64.
        return {k: np.asarray(v, dtype=np.float64) for k, v in out.items()}

    try:
        parts = _parallel.for_blocks(block, n_pix, _BLOCK_PIXELS)
    except _BadPasses:
        # Blocks may fail on different inputs: check them in argument order, reporting the count
        # and the index in the whole input, (pass, pixel…) or (k, pass, pixel…) for the stacks.
        for name in originals:
            check_values(name, originals[name], convert=False)
        raise  # pragma: no cover - check_values raises

    def total(key):
        return sum(part[key] for part in parts)

    def total_or_none(key):
        return total(key) if rho is not None else None

    point, linear_g = total("point"), total("linear_g")
    return _Reduction(
        mean_g, standard_error,
        list(total("luminance")),
        total("luminance_local"),
        images, dict(zip(names, point)), dict(zip(names, linear_g)),
        total("linear_t"), total("cross"),
        *(total_or_none(k) for k in ("rho_passes", "rho_w_t", "rho_w_rho", "rho_w_dg", "rho_rho", "rho_l",
                                     "rho_labels")),
    )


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

    # ---- flatten pixels: (N, 3) images, (P, N, 3) passes; their values are checked in the sweep
    n_pix = int(np.prod(shape[:-1], dtype=np.int64))
    L2, Lv2 = L_in.reshape(n_pix, 3), Lv_in.reshape(n_pix, 3)
    rho2 = rho_in.reshape(n_pix, 3) if rho_in is not None else None
    n_labels = (int(labels.max()) + 1) if labels is not None and labels.size else 1
    stacks = [("global_passes", G_in.reshape(n_passes, n_pix, 3)),
              ("direct_passes", D_in.reshape(n_passes, n_pix, 3))]
    originals = {"local": L_in, "local_shadowed": Lv_in}
    if rho_in is not None:
        originals["ambient_reflectance"] = rho_in
    originals.update({"global_passes": G_in, "direct_passes": D_in})
    K = 0
    if B_in is not None:
        K = B_in.shape[0]
        B3 = B_in.reshape(K, n_passes, n_pix, 3)
        stacks += [("bounce_passes", B3[k]) for k in range(K)]
        originals["bounce_passes"] = B_in

    # ---- one sweep over blocks of pixels: checks, means, per-pass sums, share matrices
    red = _reduce(stacks, originals, L2, Lv2, rho2, labels, n_labels, epsilon, rs.method != "jackknife")
    S_G, S_D = red.luminance[0], red.luminance[1]
    S_L, S_Lv = red.luminance_local
    counts = rs.counts(n_passes).astype(np.float64)  # (R, P)
    weights = counts / counts.sum(axis=1, keepdims=True)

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

    # ---- relMSE shares (noise-corrected) and their replicates, see the module notes
    shares = _Shares(red, weights, counts, n_values=3 * n_pix, passes=n_passes, K=K)

    def component(name, image, num_full, num_reps, key=None, bounce=None) -> GapComponent:
        frac, per_object = estimate(num_full, num_reps)
        share_full, share_reps = shares.share(key or name)
        return GapComponent(name, image.reshape(shape), frac, share_full, per_object, bounce,
                            shares.interval(rs, share_full, share_reps))

    images = red.images
    total = component("gap.total", images["gap.total"], mG - S_L, rG - S_L)
    shadowing = component("gap.shadowing", images["gap.shadowing"], S_Lv - S_L,
                          np.broadcast_to(S_Lv - S_L, rG.shape))
    light_shape = component("gap.light_shape", images["gap.light_shape"], mD - S_Lv, rD - S_Lv)
    indirect = component("gap.indirect", images["gap.indirect"], mG - mD, rG - rD)

    # ---- bounces
    bounces: list[GapComponent] = []
    beyond = None
    if K:
        S_B = [both(red.luminance[2 + k]) for k in range(K)]
        for k in range(K - 1):
            key = f"gap.bounce.{k + 2}"
            bounces.append(component("gap.bounce", images[key], S_B[k + 1][0] - S_B[k][0],
                                     S_B[k + 1][1] - S_B[k][1], key=key, bounce=k + 2))
        beyond = component("gap.bounces_beyond", images["gap.bounces_beyond"], mG - S_B[-1][0], rG - S_B[-1][1])

    # ---- ambient fit: c = Σ ρ (G − L) / Σ ρ², per channel
    ambient = None
    if rho2 is not None:
        rho_rho, rho_L = red.rho_rho, red.rho_l
        safe = np.where(rho_rho > 0, rho_rho, 1.0)
        c_full = np.where(rho_rho > 0, (red.rho_passes.mean(axis=0) - rho_L) / safe, 0.0)
        c_reps = np.where(rho_rho > 0, (weights @ red.rho_passes - rho_L) / safe, 0.0)
        c_low, c_high, _ = rs.bounds(c_full, c_reps)
        rho_sums = red.rho_labels  # (n_labels + 1, 3)
        fitted_full = (rho_sums * c_full) @ LUMINANCE_WEIGHTS  # Y of c·ρ summed per label
        fitted_reps = np.einsum("lc,rc->rl", rho_sums * LUMINANCE_WEIGHTS, c_reps)
        total_img = images["gap.total"]
        residual_img = (total_img - c_full * rho2).astype(total_img.dtype, copy=False)
        shares.add_ambient(c_full, c_reps)
        residual = component("ambient_fit.residual", residual_img, mG - S_L - fitted_full,
                             rG - S_L - fitted_reps)
        before, after = shares.total_error, shares.ambient_after
        ambient = AmbientFit(c_full, np.asarray(c_low, dtype=np.float64), np.asarray(c_high, dtype=np.float64),
                             residual, before, after, after / before if before > 0 else float("nan"))

    pixel_counts = np.bincount(labels, minlength=n_labels) if labels is not None else np.array([n_pix])
    objects = {names[i]: ObjectInfo(i, int(pixel_counts[i]), float(_ratio(mG[i], mG[-1]))) for i in label_ids}
    parameters = {
        **rs.to_dict(), "passes": n_passes, "epsilon": epsilon,
        "bounce_counts": K,
        "luminance_weights": LUMINANCE_WEIGHTS.tolist(),
        "energy_fraction": "sum(Y(component)) / sum(Y(G)), Rec. 709 Y",
        "relmse_share": "mean(w c T) / mean(w T^2), w = 1/(G^2 + epsilon), T = G - L, noise-corrected",
        "object_names": {str(i): names[i] for i in label_ids},
    }
    return GapDecomposition(total, shadowing, light_shape, indirect, tuple(bounces), beyond, ambient,
                            red.mean_g.reshape(shape), red.standard_error.reshape(shape), float(mG[-1]),
                            shares.total_error, objects, parameters)


class _Shares:
    """relMSE shares and their replicates from the sums of one :func:`_reduce` sweep.

    A replicate re-weights the passes (weights ω summing to 1, from pass counts
    n): each stack's mean moves by Δ_s = Σ_p ω_p δ_{s,p}.  With w held at Ḡ, the
    sums Σ w c T are bilinear in the stack means, so a replicate's sums are
    exact from per-pass sums:

        Σ w c' T' = Σ w c T + ω·Σ w c δ_G + Σ_s α_cs ω·Σ w T δ_s + Σ_s α_cs ωᵀ (Σ w δ_s δ_Gᵀ) ω,

    c = Σ_s α_cs X̄_s + (deterministic images).  The noise correction of a
    replicate is Σ w Var' with Var' the variance of its own mean:
    (Σ_p n_p Σ w δ_{G,p}² − k ωᵀ (Σ w δ_G δ_Gᵀ) ω) / ((k − 1) k), k = Σ n.
    """

    @staticmethod
    def _alpha(name: str, K: int) -> dict[int, float]:
        """α_cs of component ``name``: stack index → coefficient (0: G, 1: D, 2 + k: G_{k+1})."""
        if name == "gap.total":
            return {0: 1.0}
        if name == "gap.shadowing":
            return {}
        if name == "gap.light_shape":
            return {1: 1.0}
        if name == "gap.indirect":
            return {0: 1.0, 1: -1.0}
        if name == "gap.bounces_beyond":
            return {0: 1.0, 1 + K: -1.0}
        k = int(name.rsplit(".", 1)[1])  # gap.bounce.k: G_k − G_{k−1}
        return {1 + k: 1.0, k: -1.0}

    def __init__(self, red: _Reduction, weights: np.ndarray, counts: np.ndarray, *, n_values: int,
                 passes: int, K: int):
        self.red, self.weights, self.n, self.K = red, weights, n_values, K
        k = counts.sum(axis=1)
        self.jackknife = red.cross.ndim == 2  # only the diagonals Σ w δ_{s,p} δ_{G,p}
        if self.jackknife and not np.array_equal(counts, 1 - np.eye(passes)):
            raise ValueError("diagonal cross sums need the delete-one jackknife's replicates")
        diagonal = red.cross[0] if self.jackknife else np.diag(red.cross[0])
        quad_g = self._quad(0)
        self.bias = float(diagonal.sum()) / (passes * (passes - 1))  # Σ w Var(Ḡ)
        with np.errstate(divide="ignore", invalid="ignore"):
            self.bias_reps = np.where(k > 1, (counts @ diagonal - k * quad_g) / ((k - 1) * k), np.nan)
        self._quad_t = self._quadratic("gap.total")
        self.total_error = (self._quad_t[0] - self.bias) / self.n
        self._total_reps = (self._quad_t[1] - self.bias_reps) / self.n
        self.ambient_after = float("nan")

    def _quadratic(self, name: str) -> tuple[float, np.ndarray]:
        """(Σ w c T, its replicates (R,)) for component ``name``."""
        red, om = self.red, self.weights
        reps = red.point[name] + om @ red.linear_g[name]
        for s, a in self._alpha(name, self.K).items():
            reps = reps + a * (om @ red.linear_t[s] + self._quad(s))
        return float(red.point[name]), reps

    def _quad(self, s: int) -> np.ndarray:
        """ωᵀ (Σ w δ_s δ_Gᵀ) ω for every replicate (R,).

        Leaving pass q out, ω = (1 − e_q)/(P − 1); the rows and columns of the
        matrix sum to 0 (Σ_p δ_p = 0), so the form is its diagonal term
        M_qq / (P − 1)²: the jackknife needs only the diagonal.
        """
        cross = self.red.cross[s]
        if self.jackknife:
            return cross / (cross.shape[0] - 1) ** 2
        return np.einsum("rp,pq,rq->r", self.weights, cross, self.weights)

    def share(self, name: str) -> tuple[float, np.ndarray]:
        """(share, replicate shares) of a component: its noise-corrected Σ w c T over the total's."""
        if name == "ambient_fit.residual":
            num, reps = self._residual
        else:
            num, reps = self._quadratic(name)
            a_g = self._alpha(name, self.K).get(0, 0.0)
            num, reps = num - a_g * self.bias, reps - a_g * self.bias_reps
        if not self.total_error > 0.0:
            return float("nan"), np.full(reps.shape, np.nan)
        with np.errstate(divide="ignore", invalid="ignore"):
            return num / self.n / self.total_error, reps / self.n / self._total_reps

    def add_ambient(self, c_full: np.ndarray, c_reps: np.ndarray) -> None:
        """The residual T − c·ρ: its Σ w R T, and the relMSE left after the fit (point only)."""
        red, om = self.red, self.weights
        q_full, q_reps = self._quad_t
        w_rho_t_reps = red.rho_w_t + om @ red.rho_w_dg  # (R, 3): Σ w ρ T' per channel
        self._residual = (q_full - float(c_full @ red.rho_w_t) - self.bias,
                          q_reps - np.einsum("rc,rc->r", c_reps, w_rho_t_reps) - self.bias_reps)
        after = q_full - 2.0 * float(c_full @ red.rho_w_t) + float((c_full * c_full) @ red.rho_w_rho)
        self.ambient_after = after / self.n - self.bias / self.n

    @staticmethod
    def interval(rs: Resampling, value: float, reps: np.ndarray) -> Estimate:
        if not np.all(np.isfinite(reps)) or not np.isfinite(value):
            return Estimate(value, float("nan"), float("nan"), float("nan"), rs.confidence, rs.method)
        return rs.interval(value, reps)
