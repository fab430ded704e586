"""Local frames at the reference's own samples: one set of frames per reference pass, paired with it.

The reference renders P independent passes; pass p's samples sit where
Mitsuba's sampler, seeded for that pass, puts them
(:mod:`compare.mitsuba.samples`). :func:`render_local_passes` renders every
local frame (each shading, without and with shadow rays) at exactly those
samples, pass by pass, so that pass p of a local image and pass p of
Mitsuba's images integrate every pixel over the very same film points: where
both model the same light (delta lights on unoccluded or hard-shadowed
surfaces) their difference is zero sample by sample, to float precision, and
what remains of a difference is transport, not sampling (docs/design.md §2).

The mean of the P passes is the local image users see: an anti-aliased
render with P·spp samples per pixel, the reference's own count. A pass is
rendered in shares of at most :data:`LOCAL_SHARE` samples per pixel (the
samples a frame keeps, one hit face and a shadow test per light each, stay
bounded), averaged with their sample counts as weights; one renderer (one
BVH, vertex stage and shader) serves every pass and share, and the seed and
first sample reach the kernels as opaque values, so every pass runs the
kernels the first one compiled.
"""

from __future__ import annotations

from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from types import ModuleType

import numpy as np

from ..geometry import frozen_array
from ..mitsuba.samples import PassSamples
from ..scene import Scene
from .lights import ambient_radiance
from .options import LocalRenderError
from .render import LocalImage, LocalRenderer

__all__ = ["LOCAL_SHARE", "PassFrames", "check_passes", "exact_sky_images", "render_local_passes", "stack_passes"]

#: The most samples per pixel one local frame takes at once (a pass of more is rendered in shares).
LOCAL_SHARE = 64


@dataclass(frozen=True)
class PassFrames:
    """One local mode (a shading, without or with shadow rays) rendered at every reference pass's samples.

    Attributes
    ----------
    total : ndarray, (H, W, 3) float32
        The mean over the passes: the local image, anti-aliased with every
        sample of every pass.
    total_passes : ndarray, (P, H, W, 3) float32, or None
        Each pass's image (when the mode was asked for ``paired``).
    exact_sky_passes, sky_passes : ndarray, (P, H, W, 3) float32, or None
        Per pass, Lx (the image with its ambient term replaced by the exact
        unoccluded sky) and Ls (that sky alone, and seen directly), see
        :func:`exact_sky_images` (when the mode was asked for them).
    exact_sky, sky : ndarray, (H, W, 3) float32, or None
        Their means.
    rho_a : ndarray, (H, W, 3) float32
        Mean ambient reflectance.
    depth : ndarray, (H, W) float32
        Mean depth of the samples that see a surface (0 elsewhere), pass 0.
    object_id : ndarray, (H, W) int32
        The object most of pass 0's samples see (0: background).
    spp : int
        Samples per pixel of the mean (passes × samples per pass).
    """

    total: np.ndarray
    total_passes: np.ndarray | None
    exact_sky_passes: np.ndarray | None
    sky_passes: np.ndarray | None
    exact_sky: np.ndarray | None
    sky: np.ndarray | None
    rho_a: np.ndarray
    depth: np.ndarray
    object_id: np.ndarray
    spp: int


def exact_sky_images(image: LocalImage, sky_radiance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Lx, Ls) of a physical-units frame, float64: the images of the ambient term's own error.

    Lx = total − ambient + sky: the frame with its ambient term ρ_a·L_a
    replaced by the unoccluded uniform sky reflected exactly,
    L_a·(ρ_d + ρ_s·A(θ_v)); Ls = sky + L_a·(1 − α): that sky alone, with the
    sky seen directly where no surface is (as the frame shows it). Mitsuba's
    direct light of the sky alone, occluded, against Ls is the sky's
    occlusion (docs/design.md §4).
    """
    total = image.total.astype(np.float64)
    lx = total - image.ambient + image.sky
    ls = image.sky + np.asarray(sky_radiance, dtype=np.float64) * (1.0 - image.alpha.astype(np.float64))[..., None]
    return lx, ls


class _Mode:
    """The running sums of one mode over the passes and within the current pass."""

    def __init__(self, shape: tuple[int, int], passes: int, paired: bool, exact_sky: bool) -> None:
        h, w = shape
        self.sums = {"total": np.zeros((h, w, 3)), "rho_a": np.zeros((h, w, 3))}
        if exact_sky:
            self.sums.update(exact_sky=np.zeros((h, w, 3)), sky=np.zeros((h, w, 3)))
        self.stacks = {name: np.empty((passes, h, w, 3), np.float32) for name in self.sums
                       if (name == "total" and paired) or (name != "rho_a" and name != "total" and exact_sky)}
        self.current = {name: np.zeros_like(x) for name, x in self.sums.items()}
        self.depth: np.ndarray | None = None
        self.object_id: np.ndarray | None = None

    def add(self, image: LocalImage, count: int, sky_radiance: np.ndarray) -> None:
        """A share of ``count`` samples per pixel of the current pass."""
        cur = self.current
        cur["total"] += count * image.total.astype(np.float64)
        cur["rho_a"] += count * image.rho_a.astype(np.float64)
        if "sky" in cur:
            lx, ls = exact_sky_images(image, sky_radiance)
            cur["exact_sky"] += count * lx
            cur["sky"] += count * ls
        if self.object_id is None:  # the first share of the first pass
            self.object_id, self.depth = image.object_id, image.depth

    def end_pass(self, p: int, spp: int) -> None:
        """Pass ``p`` is complete (``spp`` samples per pixel): its images, into the stacks and the sums."""
        for name, x in self.current.items():
            x /= spp
            if name in self.stacks:
                self.stacks[name][p] = x
            self.sums[name] += x
            x.fill(0.0)

    def frames(self, passes: int, spp: int) -> PassFrames:
        def mean(name: str) -> np.ndarray | None:
            return frozen_array((self.sums[name] / passes).astype(np.float32)) if name in self.sums else None

        def stack(name: str) -> np.ndarray | None:
            return frozen_array(self.stacks[name]) if name in self.stacks else None

        assert self.object_id is not None and self.depth is not None  # at least one pass was rendered
        total = mean("total")
        rho_a = mean("rho_a")
        assert total is not None and rho_a is not None
        return PassFrames(total=total, total_passes=stack("total"), exact_sky_passes=stack("exact_sky"),
                          sky_passes=stack("sky"), exact_sky=mean("exact_sky"), sky=mean("sky"), rho_a=rho_a,
                          depth=self.depth, object_id=self.object_id, spp=passes * spp)


def check_passes(passes: Sequence[PassSamples], share: int, who: str) -> int:
    """The samples per pixel of reference passes a renderer follows in shares of at most ``share``.

    Raises
    ------
    LocalRenderError
        No passes (``who`` needs one), passes not whole or of different sample counts, or a share below 1.
    """
    if not passes:
        raise LocalRenderError(f"{who} needs at least one reference pass")
    spp = passes[0].spp
    if any(p.spp != spp or p.first != 0 or p.count != p.spp for p in passes):
        raise LocalRenderError("every reference pass must be whole and take the same samples per pixel")
    if share < 1:
        raise LocalRenderError(f"share must be at least 1 sample per pixel, got {share}")
    return spp


def stack_passes(passes: Sequence[PassSamples], share: int, spp: int,
                 frame: Callable[[PassSamples], Sequence[np.ndarray]],
                 unrounded: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """K images of a renderer that follows the reference passes (a ladder's rung), pass by pass, in shares.

    ``frame(part)`` renders the K images (H, W, 3) of one share of at most ``share`` samples per pixel; a pass's
    image is the mean of its shares weighted by their samples (``spp`` per pass, :func:`check_passes`), in
    float64, rounded once.  Returns (means (K, H, W, 3), passes (K − ``unrounded``, P, H, W, 3)), float32: pass p
    at the film samples of the reference's pass p, the means over the rounded passes; the last ``unrounded``
    images keep no passes, their means over the float64 passes, rounded once, as the local modes' layers
    (:func:`render_local_passes`).
    """
    stacks: np.ndarray | None = None
    sums: np.ndarray | None = None
    for p, whole in enumerate(passes):
        current: np.ndarray | None = None
        for part in whole.split(share):
            images = part.count * np.stack(frame(part)).astype(np.float64)
            current = images if current is None else current + images
        assert current is not None  # a whole pass has at least one share
        kept = current.shape[0] - unrounded
        if stacks is None or sums is None:
            stacks = np.empty((kept, len(passes), *current.shape[1:]), dtype=np.float32)
            sums = np.zeros((unrounded, *current.shape[1:]))
        current /= spp
        stacks[:, p] = current[:kept]
        sums += current[kept:]
    assert stacks is not None and sums is not None  # check_passes: at least one pass
    means = np.concatenate([stacks.astype(np.float64).mean(axis=1), sums / len(passes)]).astype(np.float32)
    return means, stacks


def render_local_passes(scene: Scene, passes: Sequence[PassSamples], modes: Mapping[str, tuple[str, bool]], *,
                        paired: Collection[str] = (), exact_sky: Collection[str] = (), share: int = LOCAL_SHARE,
                        mi: ModuleType | None = None) -> dict[str, PassFrames]:
    """Every local mode at every reference pass's samples, in physical units (JIT variants).

    Parameters
    ----------
    scene : Scene
        The scene as the reference rendered it.
    passes : sequence of PassSamples
        Each reference pass's samples, in pass order
        (:func:`compare.mitsuba.samples.sampler_seed` of the pass's seed and
        the scene's ``render.seed``; every pass the same samples per pixel).
    modes : mapping of str to (str, bool)
        Name → (shading, shadow rays) of each mode.
    paired : collection of str
        Modes whose per-pass images are kept (``total_passes``).
    exact_sky : collection of str
        Modes whose per-pass Lx and Ls are kept (:func:`exact_sky_images`).
    share : int
        Most samples per pixel of one frame (:data:`LOCAL_SHARE`).
    mi : module, optional
        ``mitsuba`` with a JIT variant set (default: the current variant).

    Returns
    -------
    dict of str to PassFrames

    Raises
    ------
    LocalRenderError
        No passes, passes of different sample counts, or a scalar variant.
    """
    spp = check_passes(passes, share, "render_local_passes")
    shares = [part for p in passes for part in p.split(share)]
    renderer = LocalRenderer(scene, mi=mi, samples=shares[0])
    sky_radiance = ambient_radiance(scene)
    shape = (scene.camera.height, scene.camera.width)
    state = {name: _Mode(shape, len(passes), name in paired, name in exact_sky) for name in modes}
    for p, whole in enumerate(passes):
        for part in whole.split(share):
            renderer.use_samples(part)
            for name, (shading, shadows) in modes.items():
                image = renderer.render(shading=shading, units="physical", shadows=shadows)
                state[name].add(image, part.count, sky_radiance)
        for mode in state.values():
            mode.end_pass(p, spp)
    return {name: mode.frames(len(passes), spp) for name, mode in state.items()}
