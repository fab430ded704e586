"""The Whitted rung of the ladder (docs/design.md §6): W at the reference passes' own samples.

It applies to a scene with a mirror or a dielectric among its objects' materials
(elsewhere W is Lv, the image's default in the decomposition, and nothing is
rendered): the layer ``whitted`` (the mean of the passes) and the
decomposition's images ``whitted`` (W) and ``whitted_emitted`` (We, its emission
met after one specular vertex, which Mitsuba's direct light also holds) as
passes paired with the reference's.  In a
scalar variant (no reproducible reference samples, no Dr.Jit wavefronts) it
renders nothing and says so in its metadata: the decomposition then takes W = Lv.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from ..rungs import RungRender
from .trace import DEPTH

if TYPE_CHECKING:
    from ..backends import LocalRender, ReferenceRender
    from ..scene import Scene

__all__ = ["RUNG", "WhittedRung"]


class WhittedRung:
    """Whitted ray tracing (:mod:`compare.whitted.trace`), to :data:`~compare.whitted.trace.DEPTH` specular vertices."""

    name = "whitted"

    def __init__(self, depth: int = DEPTH) -> None:
        self.depth = depth

    def applies(self, scene: Scene) -> bool:
        return any(scene.material_of(o).is_delta for o in scene.objects)

    def render(self, scene: Scene, reference: ReferenceRender, local: Mapping[str, LocalRender]) -> RungRender:
        import mitsuba as mi

        variant = str(mi.variant() or "")
        if not variant.startswith(("llvm_", "cuda_")) or not reference.seeds:
            why = (f"not rendered: Whitted ray tracing follows the reference passes' own samples in a JIT variant "
                   f"only (this is {variant or 'none'!r}{'' if reference.seeds else ', without reference seeds'}); "
                   "the decomposition takes W = Lv")
            return RungRender(metadata={"skipped": why, "depth": self.depth})
        from ..mitsuba.samples import PassSamples, sampler_seed
        from .passes import render_whitted_passes

        passes = [PassSamples(sampler_seed(seed, reference.base_seed), reference.spp) for seed in reference.seeds]
        w = render_whitted_passes(scene, passes, depth=self.depth)
        return RungRender(layers={"whitted": w.total},
                          images={"whitted": w.passes, "whitted_emitted": w.emitted_passes},
                          metadata={"depth": w.depth, "rays": w.rays, "samples": "reference passes",
                                    "units": "physical"})


RUNG = WhittedRung()
