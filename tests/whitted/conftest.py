"""Whitted ray tracing runs in Mitsuba's JIT variants: its tests need one."""

from __future__ import annotations

import pytest


@pytest.fixture
def jit(mi):
    """The ``mitsuba`` module with a JIT variant set (the test skips in a scalar one)."""
    if mi.variant().startswith("scalar"):
        pytest.skip("Whitted ray tracing runs in a JIT variant (this is the scalar one)")
    return mi
