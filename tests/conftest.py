"""Shared fixtures: one Mitsuba variant for the whole session, chosen by compare.variants."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENES = ROOT / "scenes"


@pytest.fixture(scope="session")
def variant_choice():
    from compare import variants

    return variants.activate(os.environ.get("LIGHTGAP_VARIANT", "auto"))


@pytest.fixture(scope="session")
def mi(variant_choice):
    """The ``mitsuba`` module with the session's variant set (LLVM where it works)."""
    import mitsuba

    mitsuba.set_variant(variant_choice.name)
    return mitsuba


@pytest.fixture
def scenes_dir() -> Path:
    return SCENES
