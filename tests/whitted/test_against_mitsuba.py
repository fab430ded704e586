"""W against an independent Mitsuba computation where Whitted ray tracing is exact (docs/design.md §6).

Delta lights only and no ambient light: then the radiance of a path of specular (mirror, glass) vertices
ending on a Phong surface is exactly the local model with shadow rays there, and Whitted's tree of rays is
the whole light transport that ends in a first non-specular vertex's direct light. :mod:`mitsuba_chains`
computes it with Mitsuba's own shapes, shading frames, ``conductor`` / ``dielectric`` / Phong plugin and
emitters; W with the local renderer's BVH, interpolation and shader. At the same film samples they agree
per sample to float precision, except where a chain's float32 rounding (ray directions and offsets of
≈ 1e-7 relative) sends a ray to the other side of an edge in the reflected image: such samples lie within
≈ 1e-6 of the image of an edge, a vanishing fraction of them.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from mitsuba_chains import mitsuba_whitted

from compare.scene import scene_from_dict
from compare.whitted import WhittedRenderer

EPS32 = float(np.finfo(np.float32).eps)


def _scene(**lights) -> dict:
    return {
        "name": "chains",
        "camera": {"origin": [0.0, 1.4, 5.0], "target": [0.0, 0.7, 0.0], "up": [0.0, 1.0, 0.0], "fov": 45.0,
                   "resolution": [48, 36]},
        "materials": {
            "floor": {"k_diffuse": 0.7, "color_diffuse": [0.9, 0.8, 0.6]},
            "shiny": {"model": "blinn-phong", "k_diffuse": 0.4, "color_diffuse": [0.2, 0.5, 0.9],
                      "k_specular": 0.4, "exponent": 40.0},
            "mirror": {"model": "mirror", "reflectance": [0.95, 0.9, 0.8]},
            "glass": {"model": "dielectric", "ior": 1.5, "transmittance": [1.0, 0.95, 0.9]},
        },
        "objects": [
            {"name": "floor", "shape": "rectangle", "material": "floor",
             "transform": {"scale": 4.0, "rotate": [{"axis": [1, 0, 0], "angle": -90.0}]}},
            {"name": "mirror", "shape": "rectangle", "material": "mirror",
             "transform": {"scale": [1.6, 1.0, 1.0], "translate": [0.0, 1.0, -1.5]}},
            {"name": "glass", "shape": "sphere", "material": "glass", "segments": 48, "rings": 24,
             "transform": {"scale": 0.6, "translate": [-0.6, 0.6, 0.3]}},
            {"name": "ball", "shape": "sphere", "material": "shiny", "segments": 32, "rings": 16,
             "transform": {"scale": 0.4, "translate": [0.9, 0.4, -0.3]}},
        ],
        "lights": [lights.get("light", {"type": "point", "position": [1.5, 3.5, 2.5], "intensity": 12.0})],
        "render": {"local_spp": 4},
    }


@pytest.mark.parametrize("light", [
    {"type": "point", "position": [1.5, 3.5, 2.5], "intensity": 12.0},
    {"type": "directional", "direction": [-0.4, -1.0, -0.5], "irradiance": 2.0},
], ids=["point", "directional"])
def test_whitted_equals_mitsubas_specular_chains_at_the_same_samples(jit, light):
    depth = 5
    scene = scene_from_dict(_scene(light=light))
    w = WhittedRenderer(scene, spp=4, depth=depth, mi=jit).render().astype(np.float64)
    m = mitsuba_whitted(scene, jit, spp=4, depth=depth)
    # the mirror, the glass and what they show are there, and lit: the test sees chains, not a black image
    assert (w > 0).mean() > 0.5 and w.max() > 0.1
    # per pixel: a few hundred roundings on either side (chains of ≤ 5 vertices, shading), relative to the
    # pixel's value and to the image's scale for the dark pixels
    tol = 256 * EPS32 * (np.abs(m) + np.abs(m).max() * 1e-3)
    off = (np.abs(w - m) > tol).any(axis=-1)
    # only edge samples may differ: a few pixels of the 1728 (each differs in ≤ 1 of its 4 samples' chains)
    assert off.mean() < 0.01, f"{off.sum()} pixels differ beyond float precision"
    np.testing.assert_allclose(w.sum(axis=(0, 1)), m.sum(axis=(0, 1)), rtol=0.01)
