"""Le at the reference's own samples: one image per reference pass, paired with it (docs/design.md §2, §6).

As the local frames (:func:`compare.local.passes.render_local_passes`), in the
same shares of at most :data:`~compare.local.passes.LOCAL_SHARE` samples per
pixel, summed and weighted the same way: pass p of Le integrates every pixel
over the film points of the reference's pass p, and wherever a pixel's
samples see no mirror or glass it is Lv's pass p bit for bit.  The probes are
rendered once and serve every pass and share.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np

from ..geometry import frozen_array
from ..local.options import check_shading
from ..local.passes import LOCAL_SHARE, check_passes, stack_passes
from ..mitsuba.samples import PassSamples
from ..scene import Scene
from .render import PROBE_SIZE, Probe, ProbeRenderer

__all__ = ["ProbePasses", "render_probe_passes"]


@dataclass(frozen=True)
class ProbePasses:
    """Le at every reference pass's samples.

    Attributes
    ----------
    total : ndarray, (H, W, 3) float32
        Le averaged over the passes (the ``local_probe`` layer).
    passes : ndarray, (P, H, W, 3) float32
        Le of pass p at the film samples of the reference's pass p (the decomposition's image).
    probes : list of Probe
        The probes (their centres and cube maps), one per mirror or dielectric object.
    size : int
        Texels per cube-map face edge.
    shaded : Mapping of str to ndarray, (H, W, 3) float32
        Flat and Gouraud Le (``"flat"``, ``"gouraud"``) averaged over the passes, as asked for.
    """

    total: np.ndarray
    passes: np.ndarray
    probes: list[Probe]
    size: int
    shaded: Mapping[str, np.ndarray] = field(default_factory=dict)


def render_probe_passes(scene: Scene, passes: Sequence[PassSamples], *, size: int = PROBE_SIZE,
                        share: int = LOCAL_SHARE, mi: ModuleType | None = None,
                        shadings: Sequence[str] = ()) -> ProbePasses:
    """Le of ``scene`` in physical units, pass p at the samples of the reference's pass p, in shares of at most
    ``share`` samples per pixel (Lv's, for Le to be Lv bit for bit off the mirrors and glass); the probes, of
    ``size``² texels a face, rendered once; with ``shadings`` (``"flat"``, ``"gouraud"``) those variants of Le
    too, at the same samples from the same probes.  A :class:`~compare.local.options.LocalRenderError` for no
    passes, passes of unequal sample counts, a probe size below 1, an unknown shading, or a scalar variant.
    """
    spp = check_passes(passes, share, "render_probe_passes")
    variants = tuple(check_shading(s) for s in shadings)
    renderer = ProbeRenderer(scene, samples=passes[0].split(share)[0], size=size, mi=mi)

    def frame(part: PassSamples) -> tuple[np.ndarray, ...]:
        renderer.use_samples(part)
        return tuple(renderer.render(shading=s) for s in ("phong", *variants))

    # the variants' means as the local modes' layers: their flat (Gouraud) shadowed layers off the mirrors
    means, stacks = stack_passes(passes, share, spp, frame, unrounded=len(variants))
    shaded = {s: frozen_array(m) for s, m in zip(variants, means[1:], strict=True)}
    return ProbePasses(frozen_array(means[0]), frozen_array(stacks[0]), renderer.probes(), renderer.size, shaded)
