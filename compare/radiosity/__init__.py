"""Radiosity on the scene's own triangles: diffuse interreflection by finite elements (docs/design.md §6).

The lecture's third global-illumination algorithm. The scene's world-space
triangles are cut into patches (``patch_size``); Monte Carlo form factors with
visibility are cast through Mitsuba's BVH of the same triangles and made
exactly reciprocal; the lights shoot first (shadow rays), the system
B = ρ·E⁰ + ρ·F·B is solved by Gauss–Seidel or progressive refinement to a
stated unshot power, and the solution is shown two ways: per-vertex radiosity
interpolated across the patches (Gouraud, the classic radiosity image) and a
per-pixel final gather of one bounce from it. Only the diffuse albedo carries
light between patches: that is what radiosity assumes.

One frame::

    from compare.radiosity import RadiositySettings, render_radiosity
    result = render_radiosity(scene, RadiositySettings(patch_size=0.1))
    result.radiosity_gather          # (H, W, 3) float32, W·m⁻²·sr⁻¹, as the local renderer's images
    result.stats.solution.iterations, result.stats.balance.imbalance

==================  ==========================================================
module              what it is for
==================  ==========================================================
``options``         the settings and their validation
``patches``         triangles → patches, elements (sides), display vertices
``device``          the patches on Dr.Jit: BVH, patch lookup, rays, emitters
``formfactors``     form-factor rays, sparse counts, reciprocity and closure
``firstshot``       the lights' direct irradiance of every element
``solvers``         Gauss–Seidel, progressive refinement, energy balance
``display``         the Gouraud and gathered images of a solution
``render``          :class:`RadiosityRenderer`: all of it put together
==================  ==========================================================
"""

from .options import SOLVERS, RadiosityError, RadiositySettings
from .patches import Patches, patch_count, patch_size_for
from .render import RadiosityRenderer, RadiosityResult, RadiosityStats, render_radiosity

__all__ = ["SOLVERS", "Patches", "RadiosityError", "RadiosityRenderer", "RadiosityResult", "RadiositySettings",
           "RadiosityStats", "patch_count", "patch_size_for", "render_radiosity"]
