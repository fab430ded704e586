"""Local illumination (physical units) against Mitsuba's direct illumination on unoccluded convex scenes.

Where every light reaches a point unoccluded, the local model is exact (docs/design.md §1), so the local
image must equal Mitsuba's ``direct`` integrator there up to the reference's Monte Carlo noise.

On a *tessellated* sphere, Mitsuba's shadow rays find the mesh itself in a thin band along the
terminator, where the interpolated normal still faces a light that the flat facet does not (the
"shadow terminator" of smooth-shaded meshes). The local model has no shadows, so those pixels are
compared through the local renderer's own shadow rays (``shadows=True``), which must reproduce
Mitsuba's direct light everywhere.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local import LocalRenderer

from .helpers import load, mitsuba_render, sphere_scene

LIGHTS = {
    "point": {"type": "point", "position": [2.0, 2.0, 3.0], "intensity": 10.0},
    "spot": {"type": "spot", "position": [-2.0, 1.0, 3.0], "target": [0.2, 0.0, 0.0], "intensity": 30.0,
             "cutoff_angle": 12.0, "beam_width": 6.0},
    "directional": {"type": "directional", "direction": [1.0, -1.0, -0.5], "irradiance": 0.5},
}
SPECULAR = {
    "phong": {"model": "phong", "k_diffuse": 0.4, "color_diffuse": [1.0, 0.7, 0.4], "k_specular": 0.5, "exponent": 25.0},
    "blinn-phong": {"model": "blinn-phong", "k_diffuse": 0.4, "k_specular": 0.5, "exponent": 60.0},
}


def relmse(reference, test, epsilon=1e-2):
    """mean((test − reference)² / (reference² + ε)), Rousselle et al. 2011 (as compare.metrics)."""
    return float(np.mean((test - reference) ** 2 / (reference**2 + epsilon)))


def needs_plugin():
    return pytest.importorskip("compare.mitsuba.bsdf", reason="the lightgap_phong BSDF plugin "
                               "(compare.mitsuba.bsdf) is needed for specular materials in Mitsuba")


def check_same_samples(mi, scene, spp=4):
    """Mitsuba direct with the local renderer's sample positions: equal to float32 precision."""
    r = LocalRenderer(scene, mi=mi, spp=spp)
    local, shadowed = r.render(), r.render(shadows=True)
    ref = mitsuba_render(scene, mi, {"type": "direct"}, spp=spp)[..., :3]
    tol = 1e-5 * ref.max() + 1e-5 * ref
    err = np.abs(shadowed.total - ref)
    assert np.all(err <= tol), f"local + shadow rays vs Mitsuba direct: worst {err.max():.3g}"
    unshadowed = np.all(shadowed.total == local.total, axis=-1)
    covered = local.alpha > 0
    band = covered & ~unshadowed
    assert band.sum() <= 0.2 * covered.sum(), "the self-shadowed terminator band should be thin"
    err = np.abs(local.total - ref)[unshadowed]
    assert np.all(err <= tol[unshadowed]), f"local vs Mitsuba direct (unshadowed pixels): worst {err.max():.3g}"
    assert ref[unshadowed & covered].mean() > 0.01


@pytest.mark.parametrize("light", list(LIGHTS))
def test_diffuse_sphere_equals_mitsuba_direct_at_the_same_samples(mi, light):
    """One light (Mitsuba then samples it deterministically) and the same sub-pixel samples:
    no noise at all, the images agree to float32 precision."""
    check_same_samples(mi, load(sphere_scene([LIGHTS[light]])))


@pytest.mark.parametrize("model", list(SPECULAR))
@pytest.mark.parametrize("light", ["point", "directional"])
def test_specular_sphere_equals_mitsuba_direct_at_the_same_samples(mi, model, light):
    """Phong and Blinn-Phong materials through the ``lightgap_phong`` plugin."""
    needs_plugin()
    check_same_samples(mi, load(sphere_scene([LIGHTS[light]], material=SPECULAR[model])))


def noise_check(mi, scene, *, seeds: int, spp_ref: int, spp_local: int):
    """Local vs the mean of independent Mitsuba passes, with a tolerance from the passes' own spread.

    With R̄ the mean of ``seeds`` passes and SE its standard error per pixel:
    (1) relMSE(R̄, L) ≤ 2·mean(SE²/(R̄² + ε)) + 1e-5: the local image is as close as the noise
    allows (the expected relMSE of an exact image is the noise term; the local image's own
    stratified quadrature error on silhouettes may add to it);
    (2) on pixels inside the sphere, every |L − R̄| ≤ t·SE, t the Šidák-corrected two-sided
    Student quantile (seeds − 1 degrees of freedom, family-wise α = 1 %).
    """
    stats = pytest.importorskip("scipy.stats")
    r = LocalRenderer(scene, mi=mi, spp=spp_local)
    local, shadowed = r.render(), r.render(shadows=True)
    passes = np.stack([mitsuba_render(scene, mi, {"type": "direct"}, spp=spp_ref, seed=s, matching=False)[..., :3]
                       for s in range(seeds)])
    mean = passes.mean(0)
    se = passes.std(0, ddof=1) / math.sqrt(seeds)
    unshadowed = np.all(shadowed.total == local.total, axis=-1)
    eps = 1e-2
    noise = float(np.mean((se**2 / (mean**2 + eps))[unshadowed]))
    for name, img, mask in (("local", local.total, unshadowed), ("local + shadow rays", shadowed.total, slice(None))):
        value = float(np.mean(((img - mean) ** 2 / (mean**2 + eps))[mask]))
        assert value <= 2.0 * noise + 1e-5, f"{name}: relMSE {value:.3g} vs noise {noise:.3g}"
    inside = (local.alpha == 1.0) & unshadowed
    count = int(inside.sum()) * 3
    t = stats.t.ppf(1.0 - 0.5 * (1.0 - (1.0 - 0.01) ** (1.0 / count)), seeds - 1)
    z = np.abs(local.total - mean)[inside] / np.maximum(se[inside], 1e-7)
    assert z.max() <= t, f"largest |L − R̄|/SE = {z.max():.2f} above the Šidák threshold {t:.2f}"
    return noise


def test_diffuse_sphere_matches_mitsuba_direct_within_noise(mi):
    """Point, spot, directional and ambient light at once, Mitsuba's default (independent) sampler:
    Mitsuba picks one light per sample, and samples the ambient sky, so its passes are noisy."""
    lights = [LIGHTS["point"], dict(LIGHTS["spot"], cutoff_angle=25.0, beam_width=15.0), LIGHTS["directional"],
              {"type": "ambient", "radiance": 0.05}]
    scene = load(sphere_scene(lights, resolution=(32, 24), segments=64, rings=32))
    noise_check(mi, scene, seeds=8, spp_ref=16, spp_local=16)


def test_specular_sphere_matches_mitsuba_direct_within_noise(mi):
    needs_plugin()
    lights = [LIGHTS["point"], LIGHTS["directional"]]
    scene = load(sphere_scene(lights, material=SPECULAR["phong"], resolution=(32, 24), segments=64, rings=32))
    noise_check(mi, scene, seeds=8, spp_ref=16, spp_local=16)


def slow_check(mi, scene):
    r = LocalRenderer(scene, mi=mi, spp=64)
    local, shadowed = r.render(), r.render(shadows=True)
    ref = np.mean([mitsuba_render(scene, mi, {"type": "direct"}, spp=512, seed=s, matching=False)[..., :3]
                   for s in range(8)], axis=0)  # 4096 samples per pixel
    unshadowed = np.all(shadowed.total == local.total, axis=-1)
    assert relmse(ref[unshadowed], local.total[unshadowed]) <= 1e-3
    assert relmse(ref, shadowed.total) <= 1e-3


@pytest.mark.slow
def test_diffuse_sphere_converges_to_mitsuba_direct(mi):
    """High sample counts: relMSE ≤ 1e-3 between local and Mitsuba direct (4096 spp)."""
    lights = [LIGHTS["point"], dict(LIGHTS["spot"], cutoff_angle=25.0, beam_width=15.0), LIGHTS["directional"],
              {"type": "ambient", "radiance": 0.05}]
    slow_check(mi, load(sphere_scene(lights, resolution=(64, 48), segments=96, rings=48)))


@pytest.mark.slow
@pytest.mark.parametrize("model", list(SPECULAR))
def test_specular_sphere_converges_to_mitsuba_direct(mi, model):
    needs_plugin()
    lights = [LIGHTS["point"], LIGHTS["directional"], dict(LIGHTS["spot"], cutoff_angle=25.0, beam_width=15.0)]
    slow_check(mi, load(sphere_scene(lights, material=SPECULAR[model], resolution=(64, 48), segments=96, rings=48)))
