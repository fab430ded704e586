"""The [materials.NAME] tables (compare.scene.materials): every bad value named by its key path."""

from __future__ import annotations

import math

import pytest

from .helpers import assert_rejected, malformed_ids

# (key path to change, new value, key path the error must name, words the message must contain)
MALFORMED = [
    ("materials.white.k_diffuse", -0.1, "materials.white.k_diffuse", "range"),
    ("materials.white.color_diffuse", [1.2, 0.5, 0.5], "materials.white.color_diffuse[0]", "above 1"),
    ("materials.white.color_diffuse", [0.5, -0.5, 0.5], "materials.white.color_diffuse[1]", "negative"),
    ("materials.shiny.exponent", 0.0, "materials.shiny.exponent", "range"),
    ("materials.shiny.exponent", -3.0, "materials.shiny.exponent", "range"),
    ("materials.shiny.model", "cook-torrance", "materials.shiny.model", "one of"),
    ("materials.shiny.glossiness", 3, "materials.shiny.glossiness", "unknown key"),
    ("materials.white.emission", [1.0, math.inf, 0.0], "materials.white.emission[1]", "finite"),
    ("materials.white.two_sided", "yes", "materials.white.two_sided", "true or false"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=malformed_ids(MALFORMED))
def test_malformed_material_names_key_path(path, value, where, words):
    assert_rejected(path, value, where, words)
