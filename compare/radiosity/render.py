"""The radiosity renderer: patches, form factors, first shot, solve, then frames of the solution.

A :class:`RadiosityRenderer` does the view-independent work once, when it is
made (cut the triangles into patches, cast the form-factor rays, make them
reciprocal, shoot the lights, solve), and then renders any number of frames
of the solution (:meth:`RadiosityRenderer.render`: at the local renderer's
stratified samples or at a reference pass's own), each one Dr.Jit kernel.
:func:`render_radiosity` does both for one frame.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np

from ..geometry import frozen_array
from ..local.cameras import Samples
from ..local.lights import ambient_radiance, local_lights
from ..mitsuba.samples import PassSamples
from ..scene import Scene
from .device import DeviceScene
from .display import Display, render_display
from .firstshot import light_irradiance, sky_irradiance
from .formfactors import FormFactors, reciprocal, trace_form_factors
from .options import RadiosityError, RadiositySettings
from .patches import Patches
from .solvers import EnergyBalance, Solution, energy_balance, solve

__all__ = ["RadiosityRenderer", "RadiosityResult", "RadiosityStats", "render_radiosity"]


@dataclass(frozen=True, eq=False)
class RadiosityStats:
    """What solving a scene took and gave: sizes, timings, the solver's report, the energy balance."""

    patches: int
    elements: int
    vertices: int
    rays: int
    light_samples: int
    nonzeros: int
    scaling_iterations: int
    closure_residual: float
    solution: Solution
    balance: EnergyBalance
    seconds: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class RadiosityResult:
    """One frame of a radiosity solution; images (H, W, 3) float32, linear, W·m⁻²·sr⁻¹ (as LocalImage).

    Attributes
    ----------
    radiosity : ndarray
        The Gouraud image (display notes of :mod:`compare.radiosity.display`),
        plus ``specular``.
    radiosity_gather : ndarray
        The gathered image, plus ``specular``.
    specular : ndarray
        The lights' specular term added to both (the local renderer's
        Phong-shaded term with shadow rays; 0 in a scene without specular
        materials, or when the renderer was asked not to add it).
    emission : ndarray
        Emitters and sky seen directly (in both images).
    spp : int
        Samples per pixel.
    stats : RadiosityStats
        The solution the frame shows: sizes, timings, solver report, energy balance.
    """

    radiosity: np.ndarray
    radiosity_gather: np.ndarray
    specular: np.ndarray
    emission: np.ndarray
    spp: int
    stats: RadiosityStats

    def layers(self) -> dict[str, np.ndarray]:
        """The images by name (for an EXR writer)."""
        return {"radiosity": self.radiosity, "radiosity_gather": self.radiosity_gather,
                "radiosity_specular": self.specular}


class RadiosityRenderer:
    """The radiosity solution of one scene, and frames of it.

    Parameters
    ----------
    scene : Scene
    settings : RadiositySettings, optional
        Patch size, rays, solver... (:mod:`compare.radiosity.options`).
    mi : module, optional
        ``mitsuba`` with a JIT variant set (the current one if None).
    add_specular : bool
        Add the lights' specular term (the local renderer's) to the images,
        in scenes with specular materials.

    Attributes
    ----------
    patches : Patches
    form_factors : FormFactors
    irradiance : ndarray, (E, 3)
        The first shot E⁰ [W/m²], sky included.
    solution : Solution
    stats : RadiosityStats
    """

    def __init__(self, scene: Scene, settings: RadiositySettings | None = None, *, mi: ModuleType | None = None,
                 add_specular: bool = True) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a compare.scene.Scene, got {type(scene).__name__}")
        self.scene = scene
        self.settings = s = settings if settings is not None else RadiositySettings()
        if mi is None:
            import mitsuba as mi_module

            mi = mi_module
        if mi.variant() is None:
            raise RadiosityError("no Mitsuba variant is set (compare.mitsuba.variants.activate chooses one)")
        self.mi = mi
        self.variant: str = mi.variant()
        self.add_specular = add_specular and any(scene.material_of(o).has_specular for o in scene.objects)
        seconds: dict[str, float] = {}
        t0 = time.perf_counter()
        self.patches = Patches.from_scene(scene, s.patch_size, rays=s.rays)
        seconds["patches"] = time.perf_counter() - t0
        self.ambient = ambient_radiance(scene)
        self.lights = local_lights(scene)
        with mi.variant_context(self.variant):
            self.device = DeviceScene(scene, self.patches, mi)
            t0 = time.perf_counter()
            raw = trace_form_factors(self.device, rays=s.rays, light_samples=s.light_samples, seed=s.seed)
            seconds["form_factor_rays"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            self.form_factors: FormFactors = reciprocal(raw, self.patches.element_area)
            seconds["reciprocity"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            direct = light_irradiance(self.device, self.lights, light_samples=s.light_samples, rays=s.rays,
                                      seed=s.seed)
            seconds["first_shot"] = time.perf_counter() - t0
        ff = self.form_factors
        exposed = raw.exposed
        #: each element's exposed area φ_i·A_i [m²] (compare.radiosity.formfactors: buried area)
        self.area = area = frozen_array(self.patches.element_area * exposed)
        # the lights' samples cover the whole element, buried points receiving nothing: their mean over the
        # exposed part is the mean over all divided by φ (a ratio estimator)
        direct = np.where(exposed[:, None] > 0, direct / np.where(exposed > 0, exposed, 1.0)[:, None], 0.0)
        self.irradiance = frozen_array(direct + raw.emitted + sky_irradiance(self.ambient, ff.sky))
        rho = self.patches.rho
        self.solution = solve(ff.matrix, rho, self.irradiance, area, solver=s.solver, tolerance=s.tolerance,
                              max_iterations=s.max_iterations)
        seconds["solve"] = self.solution.seconds
        balance = energy_balance(ff.matrix, ff.sky, ff.back, rho, self.irradiance, area, self.solution.radiosity)
        self.stats = RadiosityStats(patches=self.patches.patch_count, elements=self.patches.element_count,
                                    vertices=self.patches.vertex_count, rays=s.rays, light_samples=s.light_samples,
                                    nonzeros=int(ff.matrix.nnz), scaling_iterations=ff.scaling_iterations,
                                    closure_residual=ff.closure_residual, solution=self.solution, balance=balance,
                                    seconds=seconds)
        with mi.variant_context(self.variant):
            self._display = Display(scene, self.device, self.solution.radiosity, area, self.ambient, self.lights)

    @property
    def radiosity(self) -> np.ndarray:
        """Total radiosity of every element [W/m²]: the emitters' exitance π·L_e plus the reflected B, (E, 3)."""
        return np.pi * self.patches.emission + self.solution.radiosity

    def render(self, samples: Samples | None = None, *, specular: np.ndarray | None = None) -> RadiosityResult:
        """One frame of the solution.

        Parameters
        ----------
        samples : int or PassSamples, optional
            Sub-pixel samples: a perfect square (the local renderer's
            stratified grid), or a reference pass's own samples; default
            ``scene.render.local_spp``.
        specular : ndarray, (H, W, 3), optional
            The specular term to add (e.g. the local renderer's with shadow
            rays, rendered at the same samples); by default the renderer
            renders it itself when the scene has specular materials.
        """
        scene = self.scene
        samples = scene.render.local_spp if samples is None else samples
        h, w = scene.camera.height, scene.camera.width
        with self.mi.variant_context(self.variant), np.errstate(all="ignore"):
            images = render_display(self._display, scene, samples, self.settings.seed)
            if specular is None:
                specular = self._specular(samples) if self.add_specular else np.zeros((h, w, 3), np.float32)
        specular = np.asarray(specular, dtype=np.float32)
        if specular.shape != (h, w, 3):
            raise RadiosityError(f"specular has shape {specular.shape}; expected {(h, w, 3)}")
        return RadiosityResult(radiosity=frozen_array(images.gouraud + images.emission + specular),
                              radiosity_gather=frozen_array(images.gather + images.emission + specular),
                              specular=frozen_array(specular), emission=images.emission, spp=images.spp,
                               stats=self.stats)

    def _specular(self, samples: Samples) -> np.ndarray:
        """The local renderer's specular term with shadow rays, at the same samples."""
        from ..local import LocalRenderer

        if isinstance(samples, PassSamples):
            local = LocalRenderer(self.scene, mi=self.mi, samples=samples)
        else:
            local = LocalRenderer(self.scene, spp=samples, mi=self.mi)
        return np.asarray(local.render(shading="phong", shadows=True).specular)


def render_radiosity(scene: Scene, settings: RadiositySettings | None = None, *, samples: Samples | None = None,
                     mi: ModuleType | None = None) -> RadiosityResult:
    """Solve ``scene``'s radiosity and render one frame of it (see :class:`RadiosityRenderer`)."""
    return RadiosityRenderer(scene, settings, mi=mi).render(samples)
