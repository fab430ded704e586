"""Whitted ray tracing, the ladder's rung between local illumination and path tracing (docs/design.md §6).

:mod:`~compare.whitted.trace` renders W on the local renderer's BVH, shader and
samples; :mod:`~compare.whitted.passes` at every reference pass's own samples;
:mod:`~compare.whitted.rung` is the rung the pipeline renders.
"""

from __future__ import annotations

from .trace import DEPTH, WhittedRenderer

__all__ = ["DEPTH", "WhittedRenderer"]
