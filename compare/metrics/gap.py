"""The gap: what local illumination misses, split into its causes (docs/design.md §4).

With L the local image, Lv local with shadow rays, D Mitsuba's direct
illumination, G its global illumination, G_k global illumination with at
most k bounces, and for the ambient light (a uniform sky): Lx = Lv with its
ambient term replaced by the unoccluded sky reflected exactly, Ls that exact
sky alone, Ds Mitsuba's direct light of the sky alone (occluded):

=================  =====================  =========================================
component          image                  meaning
=================  =====================  =========================================
gap.total          G − L                  everything the local model misses (signed)
gap.shadowing      Lv − L                 light the local model adds where lights
                                          are occluded (≤ 0)
gap.ambient        Lx − Lv                the ambient term's own error against the
                                          exact unoccluded sky
gap.sky_occlusion  Ds − Ls                what occluders take from the sky
gap.light_shape    (D − Ds) − (Lx − Ls)   soft shadows, area-light shape (0 for
                                          point, spot, directional lights)
gap.indirect       G − D                  interreflection, colour bleeding,
                                          indirect specular
gap.bounce k       G_k − G_{k−1}          what bounce k adds
ambient_fit        G − (L + c·ρ_a)        what the best constant ambient c still misses
=================  =====================  =========================================

The components are those of the registry :data:`~compare.metrics.components.COMPONENTS`,
each defined there once, as coefficients over the images (an image not given
is its default there: without the sky's images Lx is Lv, Ls and Ds are 0);
this module computes whatever the registry holds.

total = shadowing + ambient term + sky occlusion + light shape + indirect
exactly, as images.

Every component has an *energy fraction*: Σ Y(component) / Σ Y(G) (Rec. 709
luminance Y), per image and per object (each object's sums over its own
pixels), with a confidence interval from the passes; and a *share of the total
error*: the component's part of the relMSE of L against G.  Because relMSE is
quadratic, a component's share is its projection on the total gap,

    share_i = mean(w · c_i · T) / mean(w · T²),   T = G − L,  w = 1 / (G² + ε),

so that the shares of the additive components sum to 1 (a negative share
means a component that cancels part of the others).  Both means are
noise-corrected: E[c̄·T̄] = c·T + Cov(c̄, T̄), and the covariance is estimated
from the paired passes and subtracted (the weights w are taken at Ḡ, a
first-order approximation).  Shares are image-level only; they have
intervals from the same replicates as the energy fractions: with w held at Ḡ,
their sums are bilinear in the pass means, so every replicate's sums follow
exactly from per-pass sums of the one sweep (see :class:`_Shares`).

Passes: pass p of D, of G, of Ds and of each G_k share the pass's seed, and
the local images may be given as passes too, rendered at the film samples of
the reference's pass p (docs/design.md §2): pass p of every input is one
draw of the pipeline, passes are independent of each other.  Intervals come
from the delete-one jackknife over the pass index (all inputs' pass p left
out together, valid whatever the correlation of the images within a pass)
or from a seeded bootstrap over the pass index.  Energy fractions are ratios
of sums that are linear in the passes, so every replicate costs only a few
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
from .components import COMPONENTS, IMAGES, TOTAL, Component, bounce_image, combine, components_for
from .display import LUMINANCE_WEIGHTS
from .gap_images import RUNG_IMAGES
from .gap_results import AmbientFit, GapComponent, GapDecomposition, GroupInfo, ObjectInfo
from .pair import DEFAULT_EPSILON
from .results import Estimate

__all__ = ["AmbientFit", "GapComponent", "GapDecomposition", "GroupInfo", "ObjectInfo", "decompose"]


# --------------------------------------------------------------------------- inputs


@dataclass
class _Inputs:
    """The checked inputs of :func:`decompose`, as given (their values are checked in the sweep).

    ``images``: every image of :data:`~compare.metrics.components.IMAGES` given, by name, as its
    passes (P, ..., 3) for the names in ``noisy``, else one image (..., 3); ``shape`` is a pass's.
    """

    images: dict[str, np.ndarray]
    noisy: frozenset[str]
    shape: tuple[int, ...]
    bounces: np.ndarray | None
    rho: np.ndarray | None

    @property
    def passes(self) -> int:
        return self.images["global"].shape[0]

    @property
    def bounce_counts(self) -> int:
        return 0 if self.bounces is None else self.bounces.shape[0]


def _check_shapes(given: Mapping[str, ArrayLike | None], bounce_passes: ArrayLike | None,
                  ambient_reflectance: ArrayLike | None) -> _Inputs:
    """Every input's shape, dtype and pass count (values come later, in the sweep).

    ``given``: each image's argument (:attr:`ImageSpec.argument`) → its value or None.
    """
    global_passes = given["global_passes"]
    if global_passes is None:
        raise ImageValueError("global_passes must be given")
    G_in = check_channels("global_passes", global_passes, leading=1)
    shape, n_passes = G_in.shape[1:], G_in.shape[0]
    if n_passes < 2:
        raise ImageValueError(f"global_passes must hold at least 2 independent passes, got {n_passes}")
    images, noisy = {}, set()
    for spec in IMAGES.values():
        value = G_in if spec.name == "global" else given.get(spec.argument)
        if value is None:
            if spec.default is None and spec.rung is None:  # a rung's image without a default: its components
                raise ImageValueError(f"{spec.argument} must be given")  # exist only where it was rendered
            continue
        arr = np.asarray(value)
        as_passes = spec.passes or arr.ndim == len(shape) + 1
        arr = check_channels(spec.argument, arr, leading=1 if as_passes else 0)
        if as_passes:
            if arr.shape[1:] != shape:
                raise ImageValueError(f"each pass of {spec.argument} must have the shape of a global pass {shape}, "
                                      f"got {arr.shape[1:]}")
            if arr.shape[0] != n_passes:
                raise ImageValueError(f"{spec.argument} and global_passes must hold the same number of passes "
                                      f"(the interval leaves pass p of every input out together), got "
                                      f"{arr.shape[0]} and {n_passes}")
            noisy.add(spec.name)
        elif arr.shape != shape:
            raise ImageValueError(f"{spec.argument} must have the shape of a global pass {shape} (one image), or "
                                  f"({n_passes}, {', '.join(map(str, shape))}) (its passes, paired with the "
                                  f"reference's), got {arr.shape}")
        images[spec.name] = arr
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
            raise ImageValueError(f"ambient_reflectance must have the shape of a global pass {shape}, "
                                  f"got {rho_in.shape}")
    return _Inputs(images, frozenset(noisy), shape, B_in, rho_in)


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
    """c = Σ ρ (G − L) / Σ ρ², per channel (0 where ρ is 0 everywhere), from the sweep's sums.

    Σ ρ T_p of every pass (T_p = G_p − L_p, L's own pass when it is given as
    passes) gives the fit of every replicate; ρ itself is the image given.
    """
    rho_rho, rho_t = red.rho_rho, red.rho_t_passes
    # the sweep had ρ_a (the fit is made only then): its ambient sums are there
    assert rho_rho is not None and rho_t is not None and red.rho_labels is not None
    safe = np.where(rho_rho > 0, rho_rho, 1.0)
    c_full = np.where(rho_rho > 0, rho_t.mean(axis=0) / safe, 0.0)
    c_reps = np.where(rho_rho > 0, (weights @ rho_t) / safe, 0.0)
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
              bounce_passes: ArrayLike | None = None, local_exact_sky: ArrayLike | None = None,
              local_sky: ArrayLike | None = None, sky_passes: ArrayLike | None = None,
              object_id: ArrayLike | None = None,
              object_names: Sequence[str] | Mapping[int, str] | None = None,
              ambient_reflectance: ArrayLike | None = None,
              object_groups: Mapping[str, Iterable[int]] | None = None, confidence: float = 0.95, rng_seed: int = 0,
              resampling: str = "jackknife", resamples: int = 1000,
              epsilon: float = DEFAULT_EPSILON, rungs: Mapping[str, ArrayLike] | None = None) -> GapDecomposition:
    """Split the gap between local illumination and path tracing into its causes.

    Parameters
    ----------
    local : array_like, shape (..., 3) or (P, ..., 3)
        L, the local (physical Phong / Blinn-Phong) image, linear radiance
        [W·m⁻²·sr⁻¹]: one deterministic image, or its passes paired with the
        reference's (pass p rendered at the film samples of the reference's
        pass p, docs/design.md §2), which then enter every interval.
    local_shadowed : array_like, shape (..., 3) or (P, ..., 3)
        Lv, local illumination with shadow rays (one image or paired passes).
    direct_passes : array_like, shape (P, ..., 3)
        Independent passes of D, Mitsuba's direct illumination.
    global_passes : array_like, shape (P, ..., 3)
        Independent passes of G, Mitsuba's global illumination (the reference);
        same P as ``direct_passes``.  Pass p of every input may share its
        samples with pass p of the others (the intervals and the noise
        corrections use the paired passes' own covariances).
    bounce_passes : array_like, shape (K, P, ..., 3), optional
        G_k for k = 1 … K: at most k bounces (cumulative; G_1 ≈ D), P passes each.
    local_exact_sky : array_like, shape (..., 3) or (P, ..., 3), optional
        Lx, Lv with its ambient term ρ_a·L_a replaced by the unoccluded sky
        reflected exactly, L_a·(ρ_d + ρ_s·A(θ_v)); default Lv (no sky).
    local_sky : array_like, shape (..., 3) or (P, ..., 3), optional
        Ls, that exact unoccluded sky alone (and the sky seen directly where
        no surface is); default 0.
    sky_passes : array_like, shape (P, ..., 3), optional
        Ds, Mitsuba's direct light of the sky alone (the ambient lights),
        occluded; default 0.  With Lx and Ls it splits the gap's sky into the
        ambient term's own error (Lx − Lv) and sky occlusion (Ds − Ls).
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
    rungs : mapping of str to array_like, optional
        The images of the ladder's other rungs (docs/design.md §6) by their
        name in :data:`~compare.metrics.gap_images.RUNG_IMAGES`, each one image
        (..., 3) or its passes paired with the reference's (P, ..., 3); one
        not given is its default (:attr:`ImageSpec.default`).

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
    arguments = {"local": local, "local_shadowed": local_shadowed, "local_exact_sky": local_exact_sky,
                 "local_sky": local_sky, "direct_passes": direct_passes, "sky_passes": sky_passes,
                 "global_passes": global_passes}
    for name, image in (rungs or {}).items():
        if name not in RUNG_IMAGES:
            known = ", ".join(sorted(RUNG_IMAGES)) or "none registered"
            raise ImageValueError(f"rungs: unknown image {name!r}; expected one of: {known}")
        arguments[IMAGES[name].argument] = image
    given = _check_shapes(arguments, bounce_passes, ambient_reflectance)
    shape, n_passes, K = given.shape, given.passes, given.bounce_counts
    labels, names = _object_labels(object_id, object_names, shape[:-1])
    groups = _object_groups(object_groups, labels, names)
    specs = tuple(COMPONENTS.values())
    # what the registry holds, for these inputs (an image not given is its default)
    parts = components_for(K, ambient_fit=given.rho is not None, images=given.images)
    total = next(c for c in parts if c.name == TOTAL)

    # ---- flatten pixels: (N, 3) images, (P, N, 3) passes; their values are checked in the sweep
    n_pix = int(np.prod(shape[:-1], dtype=np.int64))
    rho2 = given.rho.reshape(n_pix, 3) if given.rho is not None else None
    n_labels = (int(labels.max()) + 1) if labels is not None and labels.size else 1
    # the noisy images: G first (its mean weighs the shares), then the others given as passes, then G_1 … G_K
    noisy = ["global"] + [name for name in given.images if name in given.noisy and name != "global"]
    stacks = [(name, given.images[name].reshape(n_passes, n_pix, 3)) for name in noisy]
    if given.bounces is not None:
        stacks += list(zip((bounce_image(k + 1) for k in range(K)), given.bounces.reshape(K, n_passes, n_pix, 3),
                           strict=True))
    fixed = [(name, x.reshape(n_pix, 3)) for name, x in given.images.items() if name not in given.noisy]
    # every input as given, for the error messages, in the order they are reported: the local images first
    by_argument = {IMAGES[name].argument: x for name, x in given.images.items()}
    local_arguments = ("local", "local_shadowed", "local_exact_sky", "local_sky")
    originals: dict[str, np.ndarray] = {a: by_argument[a] for a in local_arguments if a in by_argument}
    if given.rho is not None:
        originals["ambient_reflectance"] = given.rho
    originals.update({a: by_argument[a] for a in ("global_passes", "direct_passes", "sky_passes")
                      if a in by_argument})
    originals.update({a: x for a, x in by_argument.items() if a not in originals})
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
        "relmse_share": "mean(w c T) / mean(w T^2), w = 1/(G^2 + epsilon), T = G - L, noise-corrected "
                        "(the paired passes' covariance of c and T subtracted)",
        "paired_local": sorted(IMAGES[name].argument for name in given.noisy if not IMAGES[name].passes),
        "object_names": {str(i): names[i] for i in label_ids},
    }
    return GapDecomposition(tuple(done), ambient, red.mean_g.reshape(shape), red.standard_error.reshape(shape),
                            float(mG[-1]), est.shares.total_error, objects, parameters, specs, group_info)
