"""Re-export shim: moved to compare.mitsuba.variants (remove once nothing imports compare.variants)."""

from .mitsuba.variants import *  # noqa: F403

__all__ = ["MIN_LLVM", "VARIANTS", "VariantChoice", "activate", "choose_variant", "find_libllvm", "prepare",
           "probe_variant", "versions"]
