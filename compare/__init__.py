"""lightgap: what local illumination misses, measured against Mitsuba 3 path tracing."""

__version__ = "0.1.0"
