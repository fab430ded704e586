"""The reflection-probe rung of the ladder (docs/design.md §6): Le at the reference passes' own samples.

It applies to a scene with a mirror or a dielectric among its objects'
materials (elsewhere Le is Lv, the image's default in the decomposition, and
nothing is rendered): the layer ``local_probe`` (the mean of the passes) and
the decomposition's image ``local_probe`` (Le) as passes paired with the
reference's, and the layers of flat and Gouraud Le (:data:`SHADED_LAYERS`,
at the same samples from the same probes; images only, the decomposition
stays on Phong Le).  In a scalar variant (no reproducible reference samples, no
Dr.Jit loops) it renders nothing and says so in its metadata: the
decomposition then takes Le = Lv.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from ..rungs import RungRender, reference_pass_samples
from .render import PROBE_SIZE

if TYPE_CHECKING:
    from ..backends import LocalRender, ReferenceRender
    from ..scene import Scene

__all__ = ["RUNG", "SHADED_LAYERS", "ProbeRung"]

#: Flat and Gouraud Le: shading → layer (docs/design.md §6).
SHADED_LAYERS = {"flat": "local_probe_flat", "gouraud": "local_probe_gouraud"}


@dataclass(frozen=True)
class ProbeRung:
    """Local illumination with reflection probes (:mod:`compare.probes.render`), 6 × ``size``² texels a probe."""

    size: int = PROBE_SIZE
    name: ClassVar[str] = "probes"

    def applies(self, scene: Scene) -> bool:
        from .render import probe_objects

        return bool(probe_objects(scene))  # a probe for each mirror or dielectric object

    def render(self, scene: Scene, reference: ReferenceRender, local: Mapping[str, LocalRender]) -> RungRender:
        from .passes import render_probe_passes

        passes = reference_pass_samples(reference, "the reflection-probe renderer", "Le = Lv")
        if isinstance(passes, str):
            return RungRender(metadata={"skipped": passes, "size": self.size})
        le = render_probe_passes(scene, passes, size=self.size, shadings=tuple(SHADED_LAYERS))
        probes = [{"object": scene.objects[p.object_index].name, "centre": [float(x) for x in p.centre],
                   "hidden": p.hidden} for p in le.probes]
        layers = {"local_probe": le.total, **{SHADED_LAYERS[s]: image for s, image in le.shaded.items()}}
        return RungRender(layers=layers, images={"local_probe": le.passes},
                          metadata={"size": le.size, "probes": probes, "samples": "reference passes",
                                    "units": "physical", "lookup": "bilinear within a face, seamless",
                                    "shadings": ["phong", *le.shaded]})


RUNG = ProbeRung()
