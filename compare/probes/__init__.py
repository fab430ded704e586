"""Le, local illumination with reflection probes: the ladder's real-time rung before Whitted (docs/design.md §6).

:mod:`~compare.probes.cubemap` holds a probe's cube map and its look-up;
:mod:`~compare.probes.render` renders the probes with the local renderer and Le's
frames from them; :mod:`~compare.probes.passes` at every reference pass's own
samples; :mod:`~compare.probes.rung` is the rung the pipeline renders.
"""

from __future__ import annotations

from .render import PROBE_SIZE, Probe, ProbeRenderer, render_probe

__all__ = ["PROBE_SIZE", "Probe", "ProbeRenderer", "render_probe"]
