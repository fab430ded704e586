"""Radiosity as a rung of the ladder (docs/design.md §6, compare/rungs.py): its layers, its image R, its metadata.

The solution is computed once per scene point (patches of ``render.patch_size``
metres, or the largest size giving at least ``render.radiosity_patches``
patches), then shown at each reference pass's own film samples, in shares of
at most :data:`SHARE` samples per pixel as the local renderer takes them
(docs/design.md §2), so that pass p of R is paired with pass p of G and of Lv:

==========================  ====================================================
what                        is
==========================  ====================================================
layer ``radiosity``         the Gouraud image (per-vertex radiosity interpolated)
layer ``radiosity_gather``  the gathered image (one bounce gathered per sample
                            from the solution), with ``stderr_radiosity_gather``
image ``radiosity`` (R)     the gathered image's passes: the decomposition's R
                            (what radiosity recovers R − Lv, what it misses G − R)
==========================  ====================================================

Both images hold only the diffuse transport plus the lights' specular term of
the local renderer with shadow rays (rendered at the same samples), so on a
glossy surface G − R holds the glossy transport radiosity cannot carry.

Radiosity needs a JIT variant (its kernels are Dr.Jit's); in the scalar variant
the rung declines, with a note in the metadata, and the scene point has no
radiosity layers or components.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from .options import RadiositySettings
from .patches import patch_size_for

if TYPE_CHECKING:
    from ..rungs import RungRender
    from ..scene import Scene

__all__ = ["RUNG", "RadiosityRung", "settings_for"]

#: Most samples per pixel of one display frame (the local renderer's share, compare.local.passes.LOCAL_SHARE).
SHARE = 64
#: Form-factor rays per element, and first-shot points per element, of the rung.
RAYS, LIGHT_SAMPLES = 256, 16
#: The solver's stopping point: the unshot power at most this fraction of the first shot's. The solution's
#: error is then at most tolerance/(1 − ρ_max) of the reflected power (compare.radiosity.solvers): 0.1 %
#: for ρ_max = 0.9, ten times below the 1 % the Cornell box test asks of the gathered image.
TOLERANCE = 1e-4


def settings_for(scene: Scene) -> RadiositySettings:
    """The radiosity settings of a scene point: its ``render.patch_size``, or the size giving its patch count."""
    r = scene.render
    size = r.patch_size if r.patch_size is not None else patch_size_for(scene, r.radiosity_patches)
    return RadiositySettings(patch_size=size, rays=RAYS, light_samples=LIGHT_SAMPLES, tolerance=TOLERANCE,
                             seed=int(r.seed))


class RadiosityRung:
    """The rung: diffuse interreflection by finite elements on the scene's own triangles."""

    name = "radiosity"

    def applies(self, scene: Scene) -> bool:
        """Objects, some light, and some diffuse albedo for radiosity to carry."""
        if not scene.objects or not scene.lights:
            return False
        return any(float(np.max(scene.material_of(o).rho_d)) > 0 for o in scene.objects)

    def render(self, scene: Scene, reference: Any, local: Mapping[str, Any]) -> RungRender:
        """The solution shown at ``reference``'s passes' samples (a compare.backends.ReferenceRender)."""
        import mitsuba as mi

        from ..mitsuba.samples import PassSamples, sampler_seed
        from ..rungs import RungRender
        from .render import RadiosityRenderer

        variant = mi.variant() or ""
        if not variant.startswith(("llvm_", "cuda_")) or not reference.seeds:
            return RungRender(metadata={"declined": f"radiosity runs on a JIT Mitsuba variant (llvm_*, cuda_*); "
                                                    f"this point was rendered with {variant or 'none'!r}"})
        rho_max = max(float(np.max(scene.material_of(o).rho_d)) for o in scene.objects)
        if rho_max >= 1.0:  # B = ρ∘E⁰ + ρ∘(F B) need not have a solution (compare.radiosity.solvers)
            return RungRender(metadata={"declined": f"an albedo of {rho_max:g} reflects all it receives: radiosity "
                                                    f"solves scenes whose every diffuse albedo is below 1"})
        start = time.perf_counter()
        settings = settings_for(scene)
        renderer = RadiosityRenderer(scene, settings, mi=mi)
        solved = time.perf_counter() - start
        passes = [PassSamples(sampler_seed(seed, reference.base_seed), reference.spp) for seed in reference.seeds]
        h, w = scene.camera.height, scene.camera.width
        gouraud = np.zeros((h, w, 3))  # the Gouraud image's mean; R pass by pass, float32 (compare.limits)
        gather = np.zeros((len(passes), h, w, 3), np.float32)
        # the lights' specular term, from one local renderer that follows every share (its kernels reused)
        local_renderer = None
        if renderer.add_specular:
            from ..local import LocalRenderer

            local_renderer = LocalRenderer(scene, mi=mi, samples=passes[0].split(SHARE)[0])
        for p, whole in enumerate(passes):
            this = np.zeros((h, w, 3))
            for part in whole.split(SHARE):
                specular = None
                if local_renderer is not None:
                    local_renderer.use_samples(part)
                    specular = local_renderer.render(shading="phong", shadows=True).specular
                frame = renderer.render(part, specular=specular)
                gouraud += frame.radiosity * (part.count / (whole.spp * len(passes)))
                this += frame.radiosity_gather * (part.count / whole.spp)
            gather[p] = this
        mean = gather.mean(axis=0, dtype=np.float64).astype(np.float32)
        stderr = (gather.std(axis=0, ddof=1, dtype=np.float64) / np.sqrt(len(passes))).astype(np.float32)
        layers = {"radiosity": gouraud.astype(np.float32), "radiosity_gather": mean, "stderr_radiosity_gather": stderr}
        return RungRender(layers=layers, images={"radiosity": gather},
                          metadata=_metadata(renderer, solved, time.perf_counter() - start - solved))


def _metadata(renderer: Any, solved: float, shown: float) -> dict[str, Any]:
    """What the scene's JSON records of a solution: sizes, the solver's report, the energy balance, timings."""
    s, st = renderer.settings, renderer.stats
    sol, bal = st.solution, st.balance
    incident = np.asarray(bal.incident, dtype=np.float64)
    relative = np.where(incident > 0, np.abs(bal.imbalance) / np.where(incident > 0, incident, 1.0), 0.0)
    return {
        "image": "radiosity_gather (R)", "patch_size": s.patch_size, "patches": st.patches,
        "elements": st.elements, "rays": s.rays, "light_samples": s.light_samples, "solver": s.solver,
        "tolerance": s.tolerance, "iterations": sol.iterations, "converged": sol.converged,
        "unshot_fraction": sol.unshot_fraction, "energy_imbalance": float(relative.max(initial=0.0)),
        "closure_residual": st.closure_residual, "nonzeros": st.nonzeros,
        "seconds": {**{k: float(v) for k, v in st.seconds.items()}, "solution": solved, "frames": shown},
    }


#: The rung compare.rungs.BUILTIN names.
RUNG = RadiosityRung()
