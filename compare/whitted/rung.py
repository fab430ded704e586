"""The Whitted rung of the ladder (docs/design.md §6): W at the reference passes' own samples.

It applies to a scene with a mirror or a dielectric among its objects' materials
(elsewhere W is Lv, the image's default in the decomposition, and nothing is
rendered): the layer ``whitted`` (the mean of the passes) and the
decomposition's images ``whitted`` (W) and ``whitted_emitted`` (We, its emission
met after one specular vertex, which Mitsuba's direct light also holds) as
passes paired with the reference's, and the layer of flat W
(:data:`SHADED_LAYERS`, at the same samples; an image only, the
decomposition stays on Phong W).  In a
scalar variant (no reproducible reference samples, no Dr.Jit wavefronts) it
renders nothing and says so in its metadata: the decomposition then takes W = Lv.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from ..rungs import RungRender, reference_pass_samples
from .trace import DEPTH

if TYPE_CHECKING:
    from ..backends import LocalRender, ReferenceRender
    from ..scene import Scene

__all__ = ["RUNG", "SHADED_LAYERS", "WhittedRung"]

#: Flat W: shading → layer (Gouraud W is declined, docs/design.md §6).
SHADED_LAYERS = {"flat": "whitted_flat"}


class WhittedRung:
    """Whitted ray tracing (:mod:`compare.whitted.trace`), to :data:`~compare.whitted.trace.DEPTH` specular vertices."""

    name = "whitted"

    def __init__(self, depth: int = DEPTH) -> None:
        self.depth = depth

    def applies(self, scene: Scene) -> bool:
        return any(scene.material_of(o).is_delta for o in scene.objects)

    def render(self, scene: Scene, reference: ReferenceRender, local: Mapping[str, LocalRender]) -> RungRender:
        from .passes import render_whitted_passes

        passes = reference_pass_samples(reference, "Whitted ray tracing", "W = Lv")
        if isinstance(passes, str):
            return RungRender(metadata={"skipped": passes, "depth": self.depth})
        w = render_whitted_passes(scene, passes, depth=self.depth, shadings=tuple(SHADED_LAYERS))
        layers = {"whitted": w.total, **{SHADED_LAYERS[s]: image for s, image in w.shaded.items()}}
        return RungRender(layers=layers,
                          images={"whitted": w.passes, "whitted_emitted": w.emitted_passes},
                          metadata={"depth": w.depth, "rays": w.rays, "samples": "reference passes",
                                    "units": "physical", "shadings": ["phong", *w.shaded]})


RUNG = WhittedRung()
