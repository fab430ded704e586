"""W at the reference's own samples: one image per reference pass, paired with it (docs/design.md §2, §6).

As the local frames (:func:`compare.local.passes.render_local_passes`): pass p of
W integrates every pixel over the film points of the reference's pass p, so
that W − Lv is zero sample by sample wherever the first hit is not a mirror or
glass (the same shader on the same fragment), and a difference such as G − W
holds transport and the reference's own noise only.  A pass is rendered in
shares of at most :data:`WHITTED_SHARE` samples per pixel (the tree of rays of
a share is held at once); one renderer serves every pass and share.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np

from ..geometry import frozen_array
from ..local.passes import check_passes, stack_passes
from ..mitsuba.samples import PassSamples
from ..scene import Scene
from .trace import DEPTH, WhittedRenderer, check_w_shading

__all__ = ["WHITTED_SHARE", "WhittedPasses", "render_whitted_passes"]

#: The most samples per pixel one Whitted frame takes at once.
WHITTED_SHARE = 32


@dataclass(frozen=True)
class WhittedPasses:
    """W at every reference pass's samples.

    Attributes
    ----------
    total : ndarray, (H, W, 3) float32
        The mean of the passes.
    passes : ndarray, (P, H, W, 3) float32
        Each pass's image, paired with the reference's pass.
    emitted, emitted_passes : ndarray, (H, W, 3) and (P, H, W, 3) float32
        We, the part of W that is emission met after exactly one specular vertex (what Mitsuba's direct
        light D also counts there), its mean and passes.
    rays : int
        Rays traced in all by Phong W (camera rays and every level's reflected and refracted rays; shadow rays
        not counted).
    depth : int
        The most specular vertices per path.
    shaded : Mapping of str to ndarray, (H, W, 3) float32
        Flat W (``"flat"``) averaged over the passes, as asked for.
    """

    total: np.ndarray
    passes: np.ndarray
    emitted: np.ndarray
    emitted_passes: np.ndarray
    rays: int
    depth: int
    shaded: Mapping[str, np.ndarray] = field(default_factory=dict)


def render_whitted_passes(scene: Scene, passes: Sequence[PassSamples], *, depth: int = DEPTH,
                          share: int = WHITTED_SHARE, mi: ModuleType | None = None,
                          shadings: Sequence[str] = ()) -> WhittedPasses:
    """W of ``scene`` at each reference pass's own samples (JIT variants), in physical units; with ``shadings``
    (``"flat"``) that variant too, at the same samples.

    Raises
    ------
    LocalRenderError
        No passes, passes of different sample counts, a shading W has not, or a scalar variant.
    """
    spp = check_passes(passes, share, "render_whitted_passes")
    variants = tuple(check_w_shading(s) for s in shadings)
    renderer = WhittedRenderer(scene, samples=passes[0].split(share)[0], depth=depth, mi=mi)
    rays = 0

    def frame(part: PassSamples) -> tuple[np.ndarray, ...]:
        nonlocal rays
        renderer.use_samples(part)
        images = renderer.render_images()
        rays += sum(renderer.rays_per_level)
        return (*images, *(renderer.render(shading=s) for s in variants))

    # the variants' means as the local modes' layers (over the unrounded passes)
    means, stacks = stack_passes(passes, share, spp, frame, unrounded=len(variants))
    shaded = {s: frozen_array(m) for s, m in zip(variants, means[2:], strict=True)}
    return WhittedPasses(frozen_array(means[0]), frozen_array(stacks[0]), frozen_array(means[1]),
                         frozen_array(stacks[1]), rays, depth, shaded)
