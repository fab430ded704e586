"""What ray tracing misses and path tracing finds: a glass ball's caustic on the floor (scenes/caustic.toml and
Beason's smallpt, scenes/smallpt.toml).

Whitted's shadow rays stop at the glass, so W leaves the ball's shadow dark; the path tracer carries the lamp's
light through the ball onto the floor. On the floor W = Lv sample by sample and the indirect component
G − D − (W − Lv − We) is G − D: the caustic, with whatever else the floor receives indirectly. The region under
the ball comes from the scene's geometry (:mod:`caustics`: the floor points that see the lamp's centre through
the ball's sphere, no local sample lit); the statistics are the per-pixel standard errors of the reference's
paired passes.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

sys.path.insert(0, str(Path(__file__).resolve().parent))
from caustics import above_elsewhere, object_pixels, render_small, under_ball


@pytest.mark.slow
def test_g_minus_w_is_positive_and_significant_under_the_glass_ball_and_nowhere_else_on_the_floor(jit):
    """The caustic scene: a floor under one lamp, nothing else for light to bounce off but the ball, so G − W
    is significant (the significance map: Student's t over the paired passes, Benjamini–Hochberg) inside the
    ball's shadow and nowhere on the lit floor away from it (nothing else on it is indirect light but the faint
    Fresnel reflection of the lamp off the ball, which the path tracer's samples almost never find)."""
    scene, r = render_small("caustic", 96, spp=32, bounces=2)
    assert r.metadata["rungs"]["whitted"]["samples"] == "reference passes"
    floor = object_pixels(scene, r, "floor")
    shadow = under_ball(scene, r, floor="floor", ball="ball")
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


@pytest.mark.slow
def test_smallpt_g_minus_w_under_the_glass_ball_rises_above_the_whole_floors_and_under_the_mirror_ball_not(jit):
    """smallpt: the walls bounce light onto the whole floor, so G − W is positive and significant everywhere on
    it (diffuse interreflection); the caustic is where it rises above that. Under the glass ball some pixels'
    G − W exceeds G − W on every pixel of the rest of the floor (3 pixels away from both balls' shadows),
    beyond the noise of both; under the mirror ball, of the same size, resting on the same floor and hiding the
    same lamp but focusing nothing onto the floor, none does."""
    scene, r = render_small("smallpt", 128, spp=32, bounces=2)
    passes = scene.render.passes
    floor = object_pixels(scene, r, "bottom")
    glass = under_ball(scene, r, floor="bottom", ball="glass-ball")
    mirror = under_ball(scene, r, floor="bottom", ball="mirror-ball")
    elsewhere = floor & (ndimage.distance_transform_edt(~(glass | mirror)) > 3)
    assert glass.sum() >= 10 and mirror.sum() >= 5 and elsewhere.sum() > 300
    significance, gap = r.layers["significance_gap_indirect"], r.layers["gap_indirect"]
    assert (significance[floor & (gap > 0).all(axis=-1)] > 0).mean() > 0.9  # interreflection: the whole floor
    caustic = above_elsewhere(r, glass, elsewhere, passes)
    assert caustic.sum() >= 3, "no caustic under the glass ball"
    assert (significance[caustic] > 0).all() and (gap[caustic] > 0).all()
    # W = Lv there, at the reference passes' samples: dark but for the shadow's edge, whose few lit samples
    # give less than the caustic
    assert (r.layers["whitted"][caustic] < gap[caustic]).all()
    assert not above_elsewhere(r, mirror, elsewhere, passes).any(), "a caustic under the mirror ball"
