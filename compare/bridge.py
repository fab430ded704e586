"""Re-export shim: moved to compare.mitsuba.bridge (remove once nothing imports compare.bridge)."""

from .mitsuba.bridge import *  # noqa: F403

__all__ = ["load", "mesh_object", "sensor_dict", "to_mitsuba_dict"]
