"""Fixtures of the reference tests."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def make_scene():
    from compare.scene import scene_from_dict

    return scene_from_dict
