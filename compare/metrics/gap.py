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
:mod:`compare.metrics._gap_shares`, the results in :mod:`compare.metrics.gap_results`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from ._checks import ImageValueError, check_channels, check_epsilon
from ._gap_shares import Shares
from ._gap_sweep import Reduction, reduce
from ._resampling import Resampling
from .components import COMPONENTS, TOTAL, Component, bounce_image, combine, components_for
from .display import LUMINANCE_WEIGHTS
from .gap_results import AmbientFit, GapComponent, GapDecomposition, GroupInfo, ObjectInfo
from .pair import DEFAULT_EPSILON
from .results import Estimate

__all__ = ["AmbientFit", "GapComponent", "GapDecomposition", "GroupInfo", "ObjectInfo", "decompose"]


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


def _object_groups(groups: Mapping[str, Iterable[int]] | None, labels: np.ndarray | None,
                   names: Mapping[int, str]) -> dict[str, np.ndarray]:
    """Group name → the ids of its objects that are present (sorted), for :func:`decompose`'s ``object_groups``."""
    if groups is None:
        return {}
    if labels is None:
        raise ValueError("object_groups given without object_id")
    out = {}
    for name, ids in groups.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"object group names must be non-empty strings, got {name!r}")
        members = sorted({int(i) for i in ids})
        if any(i < 1 for i in members):
            raise ValueError(f"object group {name!r}: ids must be ≥ 1 (0 is the background), got {members}")
        out[name] = np.asarray([i for i in members if i in names], dtype=np.int64)
    return out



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


def _fit_ambient(red: Reduction, weights: np.ndarray, rs: Resampling, rho: np.ndarray) -> _AmbientSums:
    """c = Σ ρ (G − L) / Σ ρ², per channel (0 where ρ is 0 everywhere), from the sweep's sums."""
    rho_rho, rho_L = red.rho_rho, red.rho_l
    # the sweep had ρ_a (the fit is made only then): its ambient sums are there
    assert rho_rho is not None and rho_L is not None and red.rho_passes is not None and red.rho_labels is not None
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

    def __init__(self, red: Reduction, rs: Resampling, counts: np.ndarray, stacks: dict[str, int], total: Component,
                 names: dict[int, str], shape: tuple[int, ...], n_pix: int, n_passes: int,
                 groups: Mapping[str, np.ndarray] | None = None) -> None:
        self.red, self.rs, self.names, self.label_ids, self.shape = red, rs, names, sorted(names), shape
        self.groups = dict(groups or {})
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
        assert isinstance(est, np.ndarray)  # one fraction per label and the image's: an array of Estimates
        return est[-1], {self.names[i]: est[i] for i in self.label_ids}

    def _group_fractions(self, num_full: np.ndarray, num_reps: np.ndarray) -> dict[str, Estimate]:
        """Energy fractions over each object group: its objects' numerator sums over their G sums."""
        out = {}
        num_reps = np.broadcast_to(num_reps, self.rG.shape)  # a component of deterministic images only: 1-D
        for name, idx in self.groups.items():
            full = _ratio(np.asarray(num_full[idx].sum()), np.asarray(self.mG[idx].sum()))
            reps = _ratio(num_reps[:, idx].sum(axis=1), self.rG[:, idx].sum(axis=1))
            out[name] = self.rs.interval(float(full), reps)
        return out

    def component(self, c: Component, fit: _AmbientSums | None) -> GapComponent:
        """The :class:`GapComponent` of ``c`` (a fitted one needs ``fit``)."""
        image = self.red.images[c.terms]
        num_full, num_reps = combine(c.terms, self.full), combine(c.terms, self.reps)
        if c.fit is not None:
            assert fit is not None  # a fitted component exists only with ρ_a, and then the fit does
            image = (image - fit.c_full * fit.rho).astype(image.dtype, copy=False)
            num_full, num_reps = num_full - fit.fitted_full, num_reps - fit.fitted_reps
        frac, per_object = self._fraction(num_full, num_reps)
        share_full, share_reps = self.shares.share(c)
        return GapComponent(c.name, image.reshape(self.shape), frac, share_full, per_object, c.bounce,
                            self.shares.interval(self.rs, share_full, share_reps),
                            self._group_fractions(num_full, num_reps))


# --------------------------------------------------------------------------- decompose


def decompose(*, local: ArrayLike, local_shadowed: ArrayLike, direct_passes: ArrayLike, global_passes: ArrayLike,
              bounce_passes: ArrayLike | None = None, object_id: ArrayLike | None = None,
              object_names: Sequence[str] | Mapping[int, str] | None = None,
              ambient_reflectance: ArrayLike | None = None,
              object_groups: Mapping[str, Iterable[int]] | None = None, confidence: float = 0.95, rng_seed: int = 0,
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
    object_groups : mapping of str to iterable of int, optional
        Named unions of object ids (needs ``object_id``): each component's
        energy fraction over the group's pixels, Σ over its objects of the
        numerator sums / Σ of their G sums, with its interval from the same
        replicates (:attr:`GapComponent.per_group`, ``"per_group"`` in
        :meth:`GapDecomposition.to_dict`).  Ids not present are ignored; none
        given: nothing of groups is computed or reported.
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
    groups = _object_groups(object_groups, labels, names)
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
        stacks += list(zip((bounce_image(k + 1) for k in range(K)), given.bounces.reshape(K, n_passes, n_pix, 3),
                           strict=True))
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
                     {name: s for s, (name, _) in enumerate(stacks)}, total, names, shape, n_pix, n_passes, groups)
    fit = None
    if rho2 is not None:
        fit = _fit_ambient(red, est.weights, rs, rho2)
        est.shares.add_ambient(fit.c_full, fit.c_reps)
    done = [est.component(c, fit) for c in parts]

    ambient = None
    if fit is not None:
        residual = next(g for g, c in zip(done, parts, strict=True) if c.fit is not None)
        before, after = est.shares.total_error, est.shares.ambient_after
        ambient = AmbientFit(fit.c_full, np.asarray(fit.c_low, dtype=np.float64),
                             np.asarray(fit.c_high, dtype=np.float64), residual, before, after,
                             after / before if before > 0 else float("nan"))
    pixel_counts = np.bincount(labels, minlength=n_labels) if labels is not None else np.array([n_pix])
    mG, label_ids = est.mG, sorted(names)
    objects = {names[i]: ObjectInfo(i, int(pixel_counts[i]), float(_ratio(mG[i], mG[-1]))) for i in label_ids}
    group_info = {g: GroupInfo(tuple(int(i) for i in idx), int(pixel_counts[idx].sum()),
                               float(_ratio(np.asarray(mG[idx].sum()), mG[-1]))) for g, idx in groups.items()}
    parameters = {
        **rs.to_dict(), "passes": n_passes, "epsilon": epsilon,
        "bounce_counts": K,
        "luminance_weights": LUMINANCE_WEIGHTS.tolist(),
        "energy_fraction": "sum(Y(component)) / sum(Y(G)), Rec. 709 Y",
        "relmse_share": "mean(w c T) / mean(w T^2), w = 1/(G^2 + epsilon), T = G - L, noise-corrected",
        "object_names": {str(i): names[i] for i in label_ids},
    }
    return GapDecomposition(tuple(done), ambient, red.mean_g.reshape(shape), red.standard_error.reshape(shape),
                            float(mG[-1]), est.shares.total_error, objects, parameters, specs, group_info)
