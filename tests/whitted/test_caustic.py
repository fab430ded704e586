"""What ray tracing misses and path tracing finds (scenes/caustic.toml): the glass ball's caustic on the floor.

Whitted's shadow rays stop at the glass, so W leaves the ball's shadow dark; the path tracer carries the lamp's
light through the ball onto the floor. On the floor W = Lv sample by sample and the indirect component
G − D − (W − Lv − We) is G − D: the caustic. It must be positive and significant (the per-pixel significance
map: Student's t over the paired passes, Benjamini–Hochberg) inside the ball's shadow, and nowhere on the lit
floor away from it (the floor is a plane: nothing else on it is indirect light but the faint Fresnel
reflection of the lamp off the ball, which the path tracer's samples almost never find).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "scenes"))
from test_scene_library import _small  # noqa: E402

from compare.pipeline import render_scene  # noqa: E402
from compare.presets import RenderOptions  # noqa: E402
from compare.scene import load_scene  # noqa: E402


@pytest.mark.slow
def test_g_minus_w_is_positive_and_significant_under_the_glass_ball_and_nowhere_else_on_the_floor(jit):
    scene = load_scene(ROOT / "scenes" / "caustic.toml")
    # 16 passes: the per-pixel t tests need their degrees of freedom
    r = render_scene(_small(scene, 96, spp=32, passes=16, bounces=2, local_spp=4), RenderOptions(quality="final"))
    assert r.metadata["rungs"]["whitted"]["samples"] == "reference passes"
    floor = r.layers["object_id"] == 1 + [o.name for o in scene.objects].index("floor")
    # the ball's shadow: floor pixels every sample of which the lamp's shadow ray misses (Lv has no ambient)
    shadow = floor & ~r.layers["local_shadowed"].any(axis=-1)
    significance = r.layers["significance_gap_indirect"]
    gap = r.layers["gap_indirect"]
    assert shadow.sum() > 100
    caustic = shadow & (significance > 0)
    assert caustic.sum() >= 3, "no significant caustic under the ball"
    assert (gap[caustic] > 0).all()
    # W is dark there and G is not: the caustic is what the path tracer adds to W
    assert not r.layers["whitted"][caustic].any() and (r.layers["global"][caustic] > 0).all()
    far = floor & (ndimage.distance_transform_edt(~shadow) > 3)  # the lit floor, 3 pixels from the shadow
    assert far.sum() > 1000
    assert not significance[far].any(), f"{np.count_nonzero(significance[far])} significant pixels on the lit floor"
