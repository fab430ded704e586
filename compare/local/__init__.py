"""Local illumination: the lecture's real-time pipeline, pixel-aligned with Mitsuba.

Phong and Blinn-Phong reflection, flat / Gouraud / Phong shading, point, spot,
directional, ambient and area-as-point lights, in physical units (equal to
Mitsuba's direct illumination wherever the lights are unoccluded) or in the
lecture's classic units. Primary visibility is Mitsuba's own: the same
triangles, the same sensor rays, the same box-filtered sub-pixel samples.

One frame::

    from compare.local import render_local
    img = render_local(scene, shading="gouraud")   # LocalImage; img.total is (H, W, 3) float32

The frames of one scene, sharing the visibility pass::

    frames = render_local_set(scene)                # {(shading, shadows): LocalImage}

==================  ==========================================================
module              stage
==================  ==========================================================
``options``         the option tables (shadings, units) and their validation
``arrays``          the array operations the stages run on: Dr.Jit or NumPy
``cameras``         sensor rays, sub-pixel samples, the camera frame
``vertices``        object → world → camera space, the normal matrix
``raycast``         coverage and depth test, shadow rays (Mitsuba's BVH)
``interpolation``   perspective-correct barycentrics, the varyings of fragments
``lights``          lights in camera space, what reaches a point
``reflection``      Phong and Blinn-Phong lobes, physical and classic
``shading``         the shader and the three shading frequencies
``pixels``          the pixel filter (a box) and the object-id vote
``image``           the outputs: :class:`LocalImage`
``render``          :class:`LocalRenderer`: the stages put together, frames
==================  ==========================================================

Every Mitsuba variant works, with the same results (to float32 rounding): in a
JIT variant (LLVM, CUDA) a frame is one Dr.Jit kernel; in a scalar variant
Mitsuba casts the same rays one at a time and the same stage functions run on
NumPy arrays (:mod:`~compare.local.arrays`), a few seconds for a preview-sized
scene.
"""

from .options import SHADINGS, UNITS, LocalRenderError
from .render import LocalImage, LocalRenderer, render_local, render_local_set

__all__ = ["SHADINGS", "UNITS", "LocalImage", "LocalRenderError", "LocalRenderer", "render_local", "render_local_set"]
