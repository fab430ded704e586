"""Re-export shim: moved to compare.mitsuba.mapping (remove once nothing imports compare.mapping)."""

from .mitsuba.mapping import *  # noqa: F403

__all__ = ["PLUGIN_NAME", "area_emitter_dict", "bsdf_dict", "emitter_dict", "rgb"]
