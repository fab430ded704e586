"""ReferenceRenderer: noise statistics, determinism, convergence control, AOVs, metadata and bad input."""

from __future__ import annotations

import gc
import math

import numpy as np
import pytest

from compare.reference import (ConvergenceStep, ReferenceRenderer, ReferenceResult, image_mean_rse,
                               mean_and_stderr, pass_seed, pixel_rms_rse, render_reference)

from .helpers import ball_on_floor_scene, quad_scene


@pytest.fixture(scope="module")
def ball(make_scene):
    return make_scene(ball_on_floor_scene(32))


@pytest.fixture(scope="module")
def ball_renderer(ball, variant_choice):
    return ReferenceRenderer(ball, variant_choice=variant_choice)


@pytest.fixture(scope="module")
def calibration_pair(ball_renderer):
    """64 passes × 4 spp, and an independent render with 16× the samples (64 passes × 64 spp)."""
    low = ball_renderer.render(spp=4, passes=64, bounces=1, seed=1)
    high = ball_renderer.render(spp=64, passes=64, bounces=1, seed=2)
    return low, high


# --------------------------------------------------------------------------- noise


@pytest.mark.parametrize("image", ["global", "direct"])
def test_stderr_map_is_calibrated_against_16x_samples(calibration_pair, tmp_path, image):
    """z = (mean − mean₁₆ₓ)/√(se² + se₁₆ₓ²) per pixel and channel has a standard deviation in [0.9, 1.1].

    With P = 64 passes the studentised error is t-distributed with 63 degrees
    of freedom (std √(63/61) ≈ 1.016); the 32×32×3 values give the std to ≈ 3 %.
    Pixels without noise (the sky seen directly) are left out.
    """
    low, high = calibration_pair
    m, se = (low.global_, low.global_stderr) if image == "global" else (low.direct, low.direct_stderr)
    mh, seh = (high.global_, high.global_stderr) if image == "global" else (high.direct, high.direct_stderr)
    den = np.sqrt(se.astype(np.float64) ** 2 + seh.astype(np.float64) ** 2)
    noisy = den > 0
    assert noisy.mean() > 0.5
    z = (m - mh)[noisy] / den[noisy]
    if not (0.9 <= z.std() <= 1.1 and abs(z.mean()) < 0.15):
        evidence = tmp_path / f"calibration-{image}.npz"
        np.savez(evidence, mean=m, stderr=se, mean_16x=mh, stderr_16x=seh)
        pytest.fail(f"std(z) = {z.std():.3f}, mean(z) = {z.mean():.3f} (expected std in [0.9, 1.1], |mean| < 0.15); "
                    f"images in {evidence}")


def test_different_pass_seeds_are_independent(calibration_pair):
    """The errors of two passes (against the 16× render) are uncorrelated: |r| small for every pair of 8."""
    low, high = calibration_pair
    noisy = high.global_stderr > 0
    errors = np.array([(low.global_passes[p] - high.global_)[noisy] for p in range(8)])
    r = np.corrcoef(errors)
    off = r[~np.eye(8, dtype=bool)]
    # n ≈ 2300 values per pass (channels of a pixel are correlated: ≈ 770 independent): σ_r ≈ 0.036;
    # the 16× reference's own noise adds a correlation of ≈ 1/16 · (1/64) ≈ 0.001
    assert np.abs(off).max() < 0.15 and abs(off.mean()) < 0.03, r.round(3)
    assert len(set(low.seeds)) == low.passes


def test_images_of_one_pass_share_its_seed(calibration_pair):
    """Global and direct of the same pass share their first bounce: their errors are strongly correlated.

    That is by design (docs/design.md §3): differences such as G − D are less noisy
    than either image, and their standard error comes from per-pass differences.
    """
    low, high = calibration_pair
    noisy = high.direct_stderr > 0
    eg = (low.global_passes[0] - high.global_)[noisy]
    ed = (low.direct_passes[0] - high.direct)[noisy]
    assert np.corrcoef(eg, ed)[0, 1] > 0.5
    mean, se = low.difference("global", "direct")
    _, se_g = mean_and_stderr(low.global_passes)
    assert np.median(se[noisy]) < np.median(se_g[noisy])


def test_same_seed_gives_bit_identical_images(ball, variant_choice):
    r1 = ReferenceRenderer(ball, variant_choice=variant_choice)
    r2 = ReferenceRenderer(ball, variant_choice=variant_choice)
    a = r1.render(spp=4, passes=2, bounces=2, seed=123)
    b = r2.render(spp=4, passes=2, bounces=2, seed=123)
    c = r1.render(spp=4, passes=2, bounces=2, seed=123)
    for x in (b, c):
        assert np.array_equal(a.global_passes, x.global_passes)
        assert np.array_equal(a.bounce_passes, x.bounce_passes)
        assert a.seeds == x.seeds
    d = r1.render(spp=4, passes=2, bounces=2, seed=124)
    assert not np.array_equal(a.global_passes, d.global_passes)


def test_pass_seeds_of_nearby_runs_do_not_overlap():
    seeds = {pass_seed(s, p) for s in range(50) for p in range(50)}
    assert len(seeds) == 2500
    assert all(0 <= s < 2**32 for s in seeds)
    assert pass_seed(7, 3) == pass_seed(7, 3)


def test_kernels_are_compiled_once_and_reused_across_passes(ball_renderer):
    """After the first pass every kernel launch is a cache hit (the seed is opaque to Dr.Jit)."""
    import drjit as dr

    if ball_renderer.variant.startswith("scalar"):
        pytest.skip("the scalar variant has no kernels")
    ball_renderer.render(spp=2, passes=2, bounces=2, seed=5)  # warm: compiles what is missing
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
        ball_renderer.render(spp=2, passes=3, bounces=2, seed=6)
        history = dr.kernel_history()
    jit = [h for h in history if h["type"] == dr.KernelType.JIT]
    assert jit and all(h["cache_hit"] for h in jit), [(h["cache_hit"], h.get("backend_time")) for h in jit]


def test_kernels_are_reused_by_a_scene_that_differs_in_its_materials(make_scene, variant_choice):
    """Exponents and albedos reach the kernel as opaque values: the next scene with new numbers compiles nothing."""
    import drjit as dr

    d = ball_on_floor_scene(16)
    first = ReferenceRenderer(make_scene(d), variant_choice=variant_choice, force_plugin=True)
    if first.variant.startswith("scalar"):
        pytest.skip("the scalar variant has no kernels")
    first.render(spp=2, passes=2, bounces=1)
    # Dr.Jit numbers the BSDF instances of a kernel's virtual calls by their registry ids: the first
    # scene must be gone, or the second one's instances get other ids (and other kernels)
    del first
    gc.collect()
    d["materials"]["red"]["exponent"] = 55.0
    d["materials"]["red"]["k_specular"] = 0.2
    d["materials"]["white"]["k_diffuse"] = 0.6
    second = ReferenceRenderer(make_scene(d), variant_choice=variant_choice, force_plugin=True)
    with dr.scoped_set_flag(dr.JitFlag.KernelHistory):
        second.render(spp=2, passes=2, bounces=1)
        history = dr.kernel_history()
    jit = [h for h in history if h["type"] == dr.KernelType.JIT]
    assert jit and all(h["cache_hit"] for h in jit), [(h["cache_hit"], h["operation_count"]) for h in jit]


# --------------------------------------------------------------------------- results and metadata


def test_result_records_what_produced_it(ball_renderer, ball):
    res = ball_renderer.render(spp=3, passes=3, bounces=2, max_depth=-1, seed=9)
    h, w = ball.camera.height, ball.camera.width
    assert res.global_passes.shape == (3, h, w, 3) and res.global_passes.dtype == np.float32
    assert res.bounce_passes.shape == (2, 3, h, w, 3)
    assert res.direct_passes.shape == (3, h, w, 3)
    assert res.global_.shape == res.global_stderr.shape == (h, w, 3) and res.global_.dtype == np.float32
    assert res.aov.depth.shape == (h, w) and res.aov.normal.shape == (h, w, 3)
    assert res.aov.object_id.shape == (h, w) and res.aov.object_id.dtype == np.int32
    assert res.spp_per_pass == 3 and res.spp_total == 9 and res.passes == 3
    assert res.seeds == tuple(pass_seed(9, p) for p in range(3))
    assert res.max_depth == -1 and res.bounce_depths == (2, 3)
    assert res.variant == ball_renderer.variant and res.versions["mitsuba"]
    assert res.versions["variant"] == res.variant
    assert set(res.timings) >= {"load", "aov", "global", "bounces", "first_pass", "render", "total"}
    assert all(v >= 0 for v in res.timings.values())
    assert res.scene_digest == ball.digest and res.scene_name == ball.name
    assert [s.passes for s in res.history] == [1, 2, 3]
    assert [s.spp_total for s in res.history] == [3, 6, 9]
    assert len(res.pass_seconds) == 3 and all(g > 0 and b > 0 for g, b in res.pass_seconds)
    assert math.isnan(res.history[0].error) and res.history[-1].error == res.reached_error
    assert all(isinstance(s, ConvergenceStep) for s in res.history)
    assert res.error_measure == "image-mean" and res.target_error is None and res.converged is None
    np.testing.assert_array_equal(res.direct, res.bounce(1)[0])
    # the same float64 mean and std of the float32 passes, the result rounded once to float32: half an ulp
    # (ε relative), and the float64 sums' rounding (≤ 16 ε₆₄ of the largest pass value) for a tiny std
    eps, floor = float(np.finfo(np.float32).eps), 16 * float(np.finfo(np.float64).eps) * float(res.global_passes.max())
    np.testing.assert_allclose(res.global_, res.global_passes.mean(axis=0, dtype=np.float64), rtol=eps, atol=floor)
    np.testing.assert_allclose(res.global_stderr, res.global_passes.std(axis=0, ddof=1, dtype=np.float64) / math.sqrt(3),
                               rtol=eps, atol=floor)
    with pytest.raises(ValueError):
        res.global_passes[0, 0, 0, 0] = 1.0  # read-only


def test_bounce_image_equal_to_global_depth_is_the_global_image(ball_renderer):
    """max_depth = 3 and G_2 (max_depth = 3) are one render: the same image, not a second estimate."""
    res = ball_renderer.render(spp=2, passes=2, bounces=3, max_depth=3, seed=4)
    assert np.array_equal(res.bounce_passes[1], res.global_passes)
    assert not np.array_equal(res.bounce_passes[2], res.global_passes)


def test_bounce_increment_and_difference_stderr_use_per_pass_differences(ball_renderer):
    res = ball_renderer.render(spp=2, passes=4, bounces=3, seed=8)
    inc, inc_se = res.bounce_increment(3)
    diffs = res.bounce_passes[2] - res.bounce_passes[1]  # float32 per-pass differences, as the renderer takes them
    # their float64 mean and std, rounded once to float32 (ε relative), and the float64 sums' rounding
    eps, floor = float(np.finfo(np.float32).eps), 16 * float(np.finfo(np.float64).eps) * float(np.abs(diffs).max())
    np.testing.assert_allclose(inc, diffs.mean(axis=0, dtype=np.float64), rtol=eps, atol=floor)
    np.testing.assert_allclose(inc_se, diffs.std(axis=0, ddof=1, dtype=np.float64) / 2, rtol=eps, atol=floor)
    d, d_se = res.difference("global", "bounce2")
    np.testing.assert_allclose(d, (res.global_passes - res.bounce_passes[1]).mean(axis=0, dtype=np.float64),
                               rtol=eps, atol=floor)


# --------------------------------------------------------------------------- convergence control


def test_target_error_stops_once_reached(ball_renderer):
    res = ball_renderer.render(spp=2, target_error=2e-3, bounces=1, seed=3, max_passes=200)
    assert res.stop_reason == "target" and res.converged
    assert res.reached_error <= 2e-3 and res.passes >= 2
    # the measure is the relative standard error of the image mean, from the passes
    assert res.reached_error == pytest.approx(image_mean_rse(res.global_passes))
    # it stopped at the first pass that reached it
    assert all(s.error > 2e-3 for s in res.history[1:-1])


def test_time_budget_stops_the_run(ball_renderer):
    res = ball_renderer.render(spp=2, target_error=1e-9, time_budget=0.3, bounces=1, seed=3)
    assert res.stop_reason == "time_budget" and res.converged is False
    assert res.passes >= 2
    assert res.history[-1].seconds <= 0.3 + res.history[-1].seconds / res.passes * 2


def test_time_budget_alone_renders_at_least_two_passes(ball_renderer):
    res = ball_renderer.render(spp=2, time_budget=1e-6, bounces=1)
    assert res.passes == 2 and res.stop_reason == "time_budget"


def test_max_passes_caps_the_run(ball_renderer):
    res = ball_renderer.render(spp=1, target_error=1e-9, max_passes=5, bounces=1)
    assert res.passes == 5 and res.stop_reason == "max_passes" and not res.converged


def test_custom_error_hook_is_the_stopping_criterion(ball_renderer):
    """A callable on the partial result (here 1/passes) decides when to stop: the hook for later metrics."""
    seen = []

    def one_over_passes(result: ReferenceResult) -> float:
        assert isinstance(result, ReferenceResult)
        seen.append(result.passes)
        return 1.0 / result.passes

    res = ball_renderer.render(spp=1, target_error=0.2, error=one_over_passes, bounces=1)
    assert res.passes == 5 and res.stop_reason == "target" and res.error_measure == "one_over_passes"
    assert seen == [2, 3, 4, 5]
    assert [s.error for s in res.history[1:]] == [0.5, 1 / 3, 0.25, 0.2]


def test_pixel_rms_measure_and_progress_callback(ball_renderer):
    steps = []
    res = ball_renderer.render(spp=2, passes=3, error="pixel-rms", progress=steps.append, bounces=1)
    assert [s.passes for s in steps] == [1, 2, 3]
    assert res.reached_error == pytest.approx(pixel_rms_rse(res.global_passes))
    assert res.reached_error > image_mean_rse(res.global_passes)


def test_error_measures_on_known_passes():
    rng = np.random.default_rng(0)
    base = np.full((4, 4, 3), 2.0)
    passes = base + rng.normal(0, 0.1, size=(50, 4, 4, 3))
    m = passes.reshape(50, -1).mean(axis=1)
    assert image_mean_rse(passes) == pytest.approx(m.std(ddof=1) / math.sqrt(50) / m.mean())
    assert pixel_rms_rse(passes) == pytest.approx(0.1 / math.sqrt(50) / 2.0, rel=0.1)
    assert image_mean_rse(np.zeros((3, 2, 2, 3))) == 0.0
    assert math.isinf(image_mean_rse(passes[:1]))
    mean, se = mean_and_stderr(passes)
    assert mean.dtype == se.dtype == np.float32
    with pytest.raises(ValueError, match="at least 2 passes"):
        mean_and_stderr(passes[:1])


# --------------------------------------------------------------------------- AOVs


def test_aov_depth_normal_and_id_of_a_facing_quad(make_scene, variant_choice):
    """A quad 5 m in front of the eye: depth at the centre pixel is 5 (from the eye, not the near plane)."""
    scene = make_scene(quad_scene(distance=5.0, resolution=17, fov=30.0))
    aov = ReferenceRenderer(scene, variant_choice=variant_choice).aov
    # Mitsuba's float32 ray–quad intersection and the near-plane offset: a few ε of 5 each, 16 ε in all;
    # the mesh's exact normal interpolated and renormalised in float32: ≤ 8 half-ulps per component
    eps = float(np.finfo(np.float32).eps)
    assert aov.depth[8, 8] == pytest.approx(5.0, abs=16 * eps * 5.0)
    np.testing.assert_allclose(aov.normal[8, 8], [0.0, 0.0, 1.0], atol=4 * eps)
    assert aov.object_id[8, 8] == 1
    # the quad is 2 m wide and the view 2·5·tan 15° ≈ 2.68 m: the border is background
    assert aov.object_id[0, 0] == 0 and aov.depth[0, 0] == 0 and np.all(aov.normal[0, 0] == 0)
    inside = aov.object_id == 1
    assert 0.4 < inside.mean() < 0.7


def test_aov_object_ids_follow_the_scene_objects(ball_renderer, ball):
    ids = ball_renderer.aov.object_id
    assert set(np.unique(ids)) <= {0, 1, 2}
    floor, sphere = ball.object_index("floor") + 1, ball.object_index("ball") + 1
    assert (ids == floor).sum() > 0 and (ids == sphere).sum() > 0
    h, w = ids.shape
    assert ids[h // 2, w // 2] == sphere  # the ball is in the middle of the view


def test_aovs_are_identical_on_scalar_and_vector_variants(make_scene, variant_choice):
    """Object ids come from the hit shape's id, not the shape_index AOV (which differs between variants)."""
    scene = make_scene(ball_on_floor_scene(12))
    a = ReferenceRenderer(scene, variant_choice=variant_choice).aov
    b = ReferenceRenderer(scene, variant_choice="scalar_rgb").aov
    assert np.array_equal(a.object_id, b.object_id)
    # The scalar sensor's ray directions differ from the vector kernel's in the last bit (≤ 3e-7, see
    # tests/local/test_scalar.py): the hits move by that times the depth over the cosine of incidence, and the
    # interpolated normals with them. Not a bound at grazing incidence: measured 2.6 ε (depth) and 9.5 ε (normal)
    # on this scene, 1e-5 ≈ 84 ε leaves a 9-fold margin.
    np.testing.assert_allclose(a.depth, b.depth, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(a.normal, b.normal, atol=1e-5)


def test_scalar_variant_renders_the_same_expectation(make_scene, variant_choice):
    """A tiny scalar_rgb render (the plugin called per sample) agrees with the session's variant within noise."""
    import mitsuba

    d = ball_on_floor_scene(8)
    scene = make_scene(d)
    before = mitsuba.variant()
    s = render_reference(scene, variant_choice="scalar_rgb", spp=16, passes=4, bounces=1, seed=1)
    assert mitsuba.variant() == before  # the caller's variant is left alone
    assert s.variant == "scalar_rgb"
    v = render_reference(scene, variant_choice=variant_choice, spp=64, passes=4, bounces=1, seed=2)
    ms = s.global_passes.reshape(4, -1).mean(axis=1)
    mv = v.global_passes.reshape(4, -1).mean(axis=1)
    se = math.hypot(ms.std(ddof=1) / 2, mv.std(ddof=1) / 2)
    assert abs(ms.mean() - mv.mean()) < 5 * se + 1e-4


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize("kwargs, error, message", [
    ({"spp": 0}, ValueError, r"spp = 0 is out of range; expected in \[1, 1048576\]"),
    ({"spp": 2.5}, TypeError, "spp must be an integer"),
    ({"passes": 1}, ValueError, r"passes = 1 is out of range; expected >= 2 \(a standard error needs 2 passes\)"),
    ({"max_depth": 0}, ValueError, "max_depth = 0 is invalid; expected -1 \\(unbounded\\) or >= 1"),
    ({"max_depth": -2}, ValueError, "max_depth = -2 is invalid"),
    ({"bounces": 0}, ValueError, r"bounces = 0 is out of range; expected in \[1, 64\]"),
    ({"seed": -1}, ValueError, r"seed = -1 is out of range"),
    ({"seed": 2**32}, ValueError, r"seed = 4294967296 is out of range"),
    ({"target_error": 0.0}, ValueError, r"target_error = 0.0 must be a finite number > 0"),
    ({"target_error": float("nan")}, ValueError, r"target_error = nan must be a finite number > 0"),
    ({"time_budget": -1}, ValueError, r"time_budget = -1.0 must be a finite number > 0"),
    ({"target_error": 0.1, "passes": 4}, ValueError, "passes fixes the number of passes"),
    ({"target_error": 0.1, "min_passes": 1}, ValueError, r"min_passes = 1 is out of range; expected >= 2"),
    ({"target_error": 0.1, "min_passes": 4, "max_passes": 3}, ValueError, r"max_passes = 3 is out of range"),
    ({"error": "psnr"}, ValueError, "unknown error measure 'psnr'; expected one of: image-mean, pixel-rms"),
    ({"error": 3}, TypeError, "error must be one of"),
    ({"progress": "yes"}, TypeError, "progress must be callable"),
])
def test_bad_render_arguments_raise_clear_errors(ball_renderer, kwargs, error, message):
    with pytest.raises(error, match=message):
        ball_renderer.render(**kwargs)


def test_too_many_samples_per_pass_raise(make_scene, variant_choice):
    renderer = ReferenceRenderer(make_scene(quad_scene(resolution=2048)), variant_choice=variant_choice)
    with pytest.raises(ValueError, match=r"spp = 1024 at 2048x2048 is 4294967296 samples per pass, more than"):
        renderer.render(spp=1024, passes=2)


def test_bad_renderer_arguments_raise_clear_errors(ball, variant_choice):
    from compare.errors import VariantError

    with pytest.raises(TypeError, match="scene must be a compare.scene.Scene"):
        ReferenceRenderer({"name": "x"})
    with pytest.raises(TypeError, match="force_plugin must be True or False"):
        ReferenceRenderer(ball, variant_choice=variant_choice, force_plugin="yes")
    with pytest.raises(VariantError, match="unknown variant 'llvm_ad_rgbx'"):
        ReferenceRenderer(ball, variant_choice="llvm_ad_rgbx")
    with pytest.raises(TypeError, match="variant_choice must be None, a variant name"):
        ReferenceRenderer(ball, variant_choice=3)
    res = ReferenceRenderer(ball, variant_choice=variant_choice).render(spp=1, passes=2, bounces=2)
    with pytest.raises(ValueError, match=r"bounce 3 was not rendered; expected an integer in 1..2"):
        res.bounce(3)
    with pytest.raises(ValueError, match="bounce increment 1 needs G_k and G_\\(k-1\\)"):
        res.bounce_increment(1)
    with pytest.raises(ValueError, match="unknown image 'indirect'"):
        res.difference("indirect", "direct")


# --------------------------------------------------------------------------- slow


@pytest.mark.slow
def test_same_seed_is_bit_identical_across_processes(variant_choice):
    """A fresh process renders the very same bits (box filter; docs/design.md §2)."""
    import hashlib
    import subprocess
    import sys
    from pathlib import Path

    here = Path(__file__).resolve().parent
    code = (
        "import sys, hashlib\n"
        f"sys.path.insert(0, {str(here)!r})\n"
        "from compare.mitsuba import variants\n"
        f"variants.activate({variant_choice.name!r})\n"
        "from compare.scene import scene_from_dict\n"
        "from compare.reference import render_reference\n"
        "from helpers import ball_on_floor_scene\n"
        "r = render_reference(scene_from_dict(ball_on_floor_scene(16)), spp=4, passes=2, bounces=2, seed=77)\n"
        "print(hashlib.sha256(r.global_passes.tobytes() + r.bounce_passes.tobytes()).hexdigest())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                         cwd=here.parents[1])
    assert out.returncode == 0, out.stderr
    from compare.scene import scene_from_dict

    r = render_reference(scene_from_dict(ball_on_floor_scene(16)), variant_choice=variant_choice, spp=4, passes=2,
                         bounces=2, seed=77)
    here_hash = hashlib.sha256(r.global_passes.tobytes() + r.bounce_passes.tobytes()).hexdigest()
    assert out.stdout.strip().splitlines()[-1] == here_hash


@pytest.mark.slow
@pytest.mark.parametrize("image", ["global", "bounce2-increment", "global-direct"])
def test_stderr_maps_of_two_independent_runs_are_calibrated(make_scene, variant_choice, image):
    """Two independent runs of equal spp inside the closed sphere: (m₁ − m₂)/√(se₁² + se₂²) has std in [0.9, 1.1].

    Also for the per-pass-difference standard errors of G_2 − G_1 and G − D.
    Against a 16× render this scene gives std(z) ≈ 1.3: its indirect light
    beyond depth 5 comes from the few paths that survive Russian roulette
    (survival ≈ ρ⁵ ≈ 3 %, weight 1/ρ⁵), so at 4 spp × 64 passes a pixel's
    estimate is right-skewed and its error correlates with its own standard
    error; two runs of the same spp are skewed alike, and their difference is
    symmetric, which isolates the calibration of the maps from that skew.
    """
    from .helpers import inside_sphere_scene

    r = ReferenceRenderer(make_scene(inside_sphere_scene(0.5, resolution=32, segments=64)),
                          variant_choice=variant_choice)
    one = r.render(spp=4, passes=64, bounces=2, seed=21)
    two = r.render(spp=4, passes=64, bounces=2, seed=22)
    if image == "global":
        (m1, se1), (m2, se2) = (one.global_, one.global_stderr), (two.global_, two.global_stderr)
    elif image == "bounce2-increment":
        (m1, se1), (m2, se2) = one.bounce_increment(2), two.bounce_increment(2)
    else:
        (m1, se1), (m2, se2) = one.difference("global", "direct"), two.difference("global", "direct")
    den = np.sqrt(se1.astype(np.float64) ** 2 + se2.astype(np.float64) ** 2)
    z = (m1 - m2)[den > 0] / den[den > 0]
    assert z.size > 0.9 * m1.size
    assert 0.9 <= z.std() <= 1.1, f"std(z) = {z.std():.3f}"
