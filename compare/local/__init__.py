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
``cameras``         sensor rays, sub-pixel samples, the camera frame
``vertices``        object → world → camera space, the normal matrix
``raycast``         coverage and depth test, shadow rays (Mitsuba's BVH)
``lights``          lights in camera space, what reaches a point
``reflection``      Phong and Blinn-Phong lobes, physical and classic
``shading``         the shader and the three shading frequencies
``render``          frames: interpolation, pixel filter, outputs
==================  ==========================================================

A JIT Mitsuba variant (LLVM or CUDA) is required: everything runs as Dr.Jit
kernels.
"""

from .options import SHADINGS, UNITS, LocalRenderError
from .render import LocalImage, LocalRenderer, render_local, render_local_set

__all__ = ["SHADINGS", "UNITS", "LocalImage", "LocalRenderError", "LocalRenderer", "render_local", "render_local_set"]
