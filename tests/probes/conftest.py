"""The reflection probes render in Mitsuba's JIT variants (Dr.Jit loops and wavefronts): their tests need one."""

from __future__ import annotations

import pytest


@pytest.fixture
def jit(mi):
    """``mitsuba`` with a JIT variant set; a test that needs it is skipped in the scalar variant."""
    if str(mi.variant()).startswith("scalar"):
        pytest.skip("reflection probes render in a JIT variant only")
    return mi
