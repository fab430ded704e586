"""The ``lightgap_phong`` BSDF: its value, its sides, its flags, its sampling (χ² with Mitsuba's own test)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare import lobes
from compare.mitsuba import bsdf as ref_bsdf
from compare.mitsuba import mapping
from compare.scene import Material

LOBES = ("phong", "blinn-phong")


def plugin_dict(lobe="phong", *, rho_d=0.3, rho_s=0.5, exponent=10.0, two_sided=False) -> dict:
    """The plugin as compare.mitsuba.mapping.bsdf_dict produces it for a scene material."""
    m = Material("m", lobe, None, None, 1.0, (rho_d,) * 3 if np.isscalar(rho_d) else tuple(rho_d), 1.0,
                 (rho_s,) * 3 if np.isscalar(rho_s) else tuple(rho_s), exponent, None, two_sided)
    return mapping.bsdf_dict(m, force_plugin=True)


def load_plugin(mi, **kw):
    ref_bsdf.register()
    return mi.load_dict(plugin_dict(**kw))


def random_directions(rng, n) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def plugin_eval_pdf(mi, b, wi: np.ndarray, wo: np.ndarray):
    """(eval (N, 3), pdf (N,)) of plugin ``b`` for local directions, in the current variant."""
    import drjit as dr

    ctx = mi.BSDFContext()
    if mi.variant().startswith("scalar"):
        vals, pdfs = [], []
        for a, c in zip(wi, wo):
            si = dr.zeros(mi.SurfaceInteraction3f)
            si.wi = mi.Vector3f(*map(float, a))
            v, p = b.eval_pdf(ctx, si, mi.Vector3f(*map(float, c)))
            vals.append(np.array(v, dtype=np.float64))
            pdfs.append(float(p))
        return np.array(vals), np.array(pdfs)
    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(np.ascontiguousarray(wi.T, dtype=np.float32))
    v, p = b.eval_pdf(ctx, si, mi.Vector3f(np.ascontiguousarray(wo.T, dtype=np.float32)))
    return np.array(v, dtype=np.float64).T, np.array(p, dtype=np.float64)


def sample_plugin(mi, b, wi, count: int, seed: int = 0):
    """Sample ``count`` directions for one incident direction; returns bs fields and weight as numpy."""
    import drjit as dr

    rng = np.random.default_rng(seed)
    u = rng.random((3, count)).astype(np.float32)
    si = dr.zeros(mi.SurfaceInteraction3f, count)
    si.wi = mi.Vector3f(*[float(x) for x in wi])
    bs, weight = b.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1], u[2]))
    return {
        "wo": np.array(bs.wo, dtype=np.float64).T,
        "pdf": np.array(bs.pdf, dtype=np.float64),
        "type": np.array(bs.sampled_type),
        "component": np.array(bs.sampled_component),
        "weight": np.array(weight, dtype=np.float64).T,
        "si": si,
    }


# --------------------------------------------------------------------------- registration and parameters


def test_register_is_idempotent(mi):
    ref_bsdf.register()
    ref_bsdf.register()
    assert ref_bsdf.is_registered()
    b = mi.load_dict(plugin_dict())
    assert "LightgapPhongBSDF" in str(b)


def test_plugin_takes_the_mapping_parameters(mi):
    b = load_plugin(mi, lobe="blinn-phong", rho_d=[0.1, 0.2, 0.3], rho_s=[0.4, 0.3, 0.2], exponent=42.0, two_sided=True)
    text = str(b)
    assert "blinn-phong" in text and "exponent=42" in text and "two_sided=True" in text
    params = mi.traverse(b)
    assert np.allclose(np.array(params["diffuse_reflectance.value"]).ravel(), [0.1, 0.2, 0.3])
    assert np.allclose(np.array(params["specular_reflectance.value"]).ravel(), [0.4, 0.3, 0.2])


@pytest.mark.parametrize("two_sided", [False, True])
def test_flags_are_diffuse_and_glossy_reflection(mi, two_sided):
    F = mi.BSDFFlags
    b = load_plugin(mi, two_sided=two_sided)
    flags = b.flags()
    assert mi.has_flag(flags, F.DiffuseReflection) and mi.has_flag(flags, F.GlossyReflection)
    assert mi.has_flag(flags, F.FrontSide)
    assert mi.has_flag(flags, F.BackSide) == two_sided
    assert not mi.has_flag(flags, F.Transmission) and not mi.has_flag(flags, F.Delta)
    assert b.component_count() == 2


def test_flags_without_specular_are_diffuse_only(mi):
    F = mi.BSDFFlags
    b = load_plugin(mi, rho_s=0.0)
    assert b.component_count() == 1
    assert mi.has_flag(b.flags(), F.DiffuseReflection) and not mi.has_flag(b.flags(), F.GlossyReflection)


@pytest.mark.parametrize("key, value, message", [
    ("lobe", "cook-torrance", "lobe 'cook-torrance' is not one of: phong, blinn-phong"),
    ("exponent", -1.0, "exponent -1.0 must be a finite number > 0"),
    ("exponent", 0.0, "exponent 0.0 must be a finite number > 0"),
])
def test_bad_plugin_parameters_raise(mi, key, value, message):
    ref_bsdf.register()
    d = plugin_dict()
    d[key] = value
    with pytest.raises(Exception, match=message.replace("(", r"\(").replace(")", r"\)")):
        mi.load_dict(d)


# --------------------------------------------------------------------------- the value


@pytest.mark.parametrize("variant", ["session", "scalar_rgb"])
@pytest.mark.parametrize("lobe", LOBES)
@pytest.mark.parametrize("two_sided", [False, True])
def test_eval_matches_the_numpy_brdf(mi, variant, lobe, two_sided):
    """eval = (ρ_d/π + ρ_s·D)·cos θ_o for random directions on both sides (closed form, brdf_cos)."""
    rng = np.random.default_rng(7)
    wi, wo = random_directions(rng, 300), random_directions(rng, 300)
    # directions near the mirror direction, where the lobe is large
    wi_near = random_directions(rng, 100)
    wo_near = wi_near * [-1, -1, 1] + 0.05 * rng.normal(size=(100, 3))
    wo_near /= np.linalg.norm(wo_near, axis=1, keepdims=True)
    wi, wo = np.r_[wi, wi_near], np.r_[wo, wo_near]
    rho_d, rho_s, n = [0.3, 0.2, 0.1], [0.5, 0.6, 0.7], 25.0
    expected = ref_bsdf.brdf_cos(lobe, rho_d, rho_s, n, wi, wo, two_sided=two_sided)
    name = mi.variant() if variant == "session" else variant
    with mi.variant_context(name):
        b = load_plugin(mi, lobe=lobe, rho_d=rho_d, rho_s=rho_s, exponent=n, two_sided=two_sided)
        got, pdf = plugin_eval_pdf(mi, b, wi, wo)
    np.testing.assert_allclose(got, expected, rtol=2e-4, atol=1e-6)
    assert np.all(pdf[np.all(expected == 0, axis=1)] == 0)
    assert np.all(pdf[np.any(expected > 0, axis=1)] > 0)


@pytest.mark.parametrize("lobe", LOBES)
@pytest.mark.parametrize("two_sided", [False, True])
def test_light_below_the_surface_contributes_nothing(mi, lobe, two_sided):
    """ω_o just below the horizon near the mirror of a grazing ω_i: the lobe would be large, the BRDF is 0."""
    b = load_plugin(mi, lobe=lobe, rho_d=0.3, rho_s=0.7, exponent=5.0, two_sided=two_sided)
    t = math.radians(85.0)
    wi = np.array([[math.sin(t), 0.0, math.cos(t)]] * 3)
    wo = np.array([[-0.999, 0.0, -0.0447], [-0.9, 0.3, -0.3], [0.0, 0.0, -1.0]])
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    value, pdf = plugin_eval_pdf(mi, b, wi, wo)
    assert np.all(value == 0) and np.all(pdf == 0)
    value, pdf = plugin_eval_pdf(mi, b, wi, wo * [1, 1, -1])  # the same light above the surface
    assert np.all(value > 0) and np.all(pdf > 0)


@pytest.mark.parametrize("lobe", LOBES)
def test_back_side_is_black_one_sided_and_mirrored_two_sided(mi, lobe):
    rng = np.random.default_rng(3)
    wi = random_directions(rng, 200)
    wo = random_directions(rng, 200)
    wi[:, 2], wo[:, 2] = -np.abs(wi[:, 2]), -np.abs(wo[:, 2])  # both below: the back side
    one = load_plugin(mi, lobe=lobe, two_sided=False)
    two = load_plugin(mi, lobe=lobe, two_sided=True)
    v1, p1 = plugin_eval_pdf(mi, one, wi, wo)
    assert np.all(v1 == 0) and np.all(p1 == 0)
    v2, p2 = plugin_eval_pdf(mi, two, wi, wo)
    front, pf = plugin_eval_pdf(mi, two, wi * [1, 1, -1], wo * [1, 1, -1])
    # mirrored inputs: at most the dot products' float32 rounding (K_DOT = 10 ε) times (1 + n) through the lobe
    # (exponent 10); measured bit-identical (the plugin negates z)
    rtol = 10.0 * (1 + 10.0) * float(np.finfo(np.float32).eps)
    np.testing.assert_allclose(v2, front, rtol=rtol, atol=0)
    np.testing.assert_allclose(p2, pf, rtol=rtol, atol=0)
    assert np.all(v2 > 0)


# --------------------------------------------------------------------------- sampling


def _rotated(sample_func, pdf_func, mi):
    """The adapter's functions with every direction rotated by the fixed permutation (x, y, z) → (z, x, y).

    A rotation preserves solid angle, so the density is the same function of the
    rotated direction; it moves the normal and every mirror direction of ω_i in
    the xz plane onto the equator of the χ² test's (φ, cos θ) grid. Cells of
    equal cos θ width are 0.02 rad tall there, but ≈ 0.2 rad at the pole, where
    a narrow lobe would sit inside the first row of thin wedges that the
    trapezoid rule cannot resolve. The horizon lands on the meridians φ = ±π/2,
    which are cell boundaries (the grid has res/2 = 50 cells in φ).
    """

    def sample(s):
        wo, w = sample_func(s)
        return mi.Vector3f(wo.z, wo.x, wo.y), w

    def pdf(w):
        return pdf_func(mi.Vector3f(w.y, w.z, w.x))

    return sample, pdf


def chi2_run(mi, lobe, exponent, theta_deg, *, rho_d=0.0, rho_s=1.0, two_sided=False, below=False,
             sample_count=1_000_000, test_count=1, rotate=True, res=100, ires=32):
    from mitsuba.chi2 import BSDFAdapter, ChiSquareTest, SphericalDomain

    ref_bsdf.register()
    t = math.radians(theta_deg)
    wi = mi.Vector3f(math.sin(t), 0.0, -math.cos(t) if below else math.cos(t))
    d = plugin_dict(lobe, rho_d=rho_d, rho_s=rho_s, exponent=float(exponent), two_sided=two_sided)
    sample_func, pdf_func = BSDFAdapter(mapping.PLUGIN_NAME, d, wi=wi)
    if rotate:
        sample_func, pdf_func = _rotated(sample_func, pdf_func, mi)
    chi2 = ChiSquareTest(domain=SphericalDomain(), sample_func=sample_func, pdf_func=pdf_func, sample_dim=3,
                         sample_count=sample_count, res=res, ires=ires, seed=int(exponent * 1000 + theta_deg))
    ok = chi2.run(0.01, test_count=test_count, quiet=True)
    return ok, chi2


def assert_chi2(ok, chi2, evidence_dir, name):
    """On failure, write the tabulated pdf and histogram next to the test's tmp dir and say where."""
    if ok:
        return
    path = evidence_dir / f"chi2-{name}.npz"
    res = (int(chi2.res.y), int(chi2.res.x))
    np.savez(path, pdf=np.array(chi2.pdf).reshape(res), histogram=np.array(chi2.histogram).reshape(res),
             p_value=chi2.p_value)
    raise AssertionError(f"chi^2 rejected {name}: p = {chi2.p_value}; tables in {path}\n{chi2.messages}")


EXPONENTS = (1, 10, 100, 1000)
ANGLES = (0, 30, 60, 85)
_GRID = [(lobe, n, a) for lobe in LOBES for n in EXPONENTS for a in ANGLES]


@pytest.mark.parametrize("lobe, exponent, theta", _GRID)
def test_chi2_specular_lobe_sampling(mi, tmp_path, lobe, exponent, theta):
    """Mitsuba's ChiSquareTest (BSDFAdapter) for the pure lobe (ρ_d = 0), Šidák-corrected over the grid.

    1M samples, a 50 × 100 (φ, cos θ) grid, trapezoid rule with 32² points per
    cell: enough to integrate the narrowest lobe here (n = 1000, σ ≈ 1.8°, in
    cells 7.2° wide in φ) accurately; with 4² points per cell the *reference*
    integral, not the sampler, is off by more than the test can tolerate for
    n ≥ 100.
    """
    if mi.variant().startswith("scalar"):
        pytest.skip("the chi^2 test needs a vectorised variant")
    ok, chi2 = chi2_run(mi, lobe, exponent, theta, test_count=len(_GRID))
    assert_chi2(ok, chi2, tmp_path, f"{lobe}-{exponent}-{theta}")


_MIXTURES = [("phong", 10, 45, 0.5, 0.5, False, False), ("blinn-phong", 100, 20, 0.7, 0.3, False, False),
             ("phong", 1000, 70, 0.2, 0.8, True, True), ("blinn-phong", 10, 60, 0.4, 0.6, True, True)]


@pytest.mark.parametrize("lobe, exponent, theta, rho_d, rho_s, two_sided, below", _MIXTURES)
def test_chi2_mixture_sampling(mi, tmp_path, lobe, exponent, theta, rho_d, rho_s, two_sided, below):
    """The lobe mixture (diffuse chosen with probability ρ_d/(ρ_d+ρ_s)), also from the back of a two-sided one."""
    if mi.variant().startswith("scalar"):
        pytest.skip("the chi^2 test needs a vectorised variant")
    ok, chi2 = chi2_run(mi, lobe, exponent, theta, rho_d=rho_d, rho_s=rho_s, two_sided=two_sided, below=below,
                        test_count=len(_MIXTURES))
    assert_chi2(ok, chi2, tmp_path, f"mix-{lobe}-{exponent}-{theta}")


@pytest.mark.parametrize("lobe", LOBES)
def test_chi2_plain_adapter_broad_lobe(mi, tmp_path, lobe):
    """Mitsuba's BSDFAdapter as Mitsuba's own tests use it (no rotation, 4² points per cell), n = 10.

    The resolution is even (100) so that the horizon cos θ = 0 is a cell
    boundary: Blinn-Phong's pdf jumps there, and the default odd 101 puts the
    jump inside a row of cells, where the trapezoid rule misjudges it (p ≈ 0.004
    for this very sampler).
    """
    if mi.variant().startswith("scalar"):
        pytest.skip("the chi^2 test needs a vectorised variant")
    ok, chi2 = chi2_run(mi, lobe, 10, 30, rho_d=0.5, rho_s=0.5, rotate=False, res=100, ires=4, test_count=2)
    assert_chi2(ok, chi2, tmp_path, f"plain-{lobe}")


@pytest.mark.slow
@pytest.mark.parametrize("lobe", LOBES)
def test_chi2_exhaustive_grid(mi, tmp_path, lobe):
    """Exponents 1..3000, incidence 0..89°, three lobe mixtures, front and (two-sided) back: 4M samples each.

    64² trapezoid points per cell for n >= 1000: at 4M samples the 32² rule's
    error for n = 3000 (≈ 0.3 % in the peak cells) is detectable.
    """
    if mi.variant().startswith("scalar"):
        pytest.skip("the chi^2 test needs a vectorised variant")
    cases = [(n, a, rd, rs, below) for n in (1, 3, 10, 30, 100, 300, 1000, 3000)
             for a in (0, 15, 30, 45, 60, 75, 85, 89)
             for rd, rs in ((0.0, 1.0), (0.5, 0.5), (0.9, 0.1)) for below in (False, True)]
    failed = []
    for n, a, rd, rs, below in cases:
        ok, chi2 = chi2_run(mi, lobe, n, a, rho_d=rd, rho_s=rs, two_sided=True, below=below,
                            sample_count=4_000_000, test_count=2 * len(cases), ires=64 if n >= 1000 else 32)
        if not ok:
            failed.append((n, a, rd, rs, below, chi2.p_value))
            try:
                assert_chi2(ok, chi2, tmp_path, f"{lobe}-{n}-{a}-{rd}-{below}")
            except AssertionError:
                pass
    assert not failed, f"{failed}; tables in {tmp_path}"


@pytest.mark.parametrize("lobe", LOBES)
@pytest.mark.parametrize("exponent", [1.0, 10.0, 1000.0])
@pytest.mark.parametrize("theta", [0.0, 40.0, 80.0])
def test_sample_weight_equals_eval_over_pdf(mi, lobe, exponent, theta):
    if mi.variant().startswith("scalar"):
        pytest.skip("vectorised sampling check")
    F = mi.BSDFFlags
    b = load_plugin(mi, lobe=lobe, rho_d=[0.3, 0.2, 0.1], rho_s=[0.4, 0.5, 0.6], exponent=exponent)
    t = math.radians(theta)
    wi = [math.sin(t), 0.0, math.cos(t)]
    s = sample_plugin(mi, b, wi, 20000, seed=int(exponent + theta))
    value, pdf = plugin_eval_pdf(mi, b, np.tile(wi, (len(s["pdf"]), 1)), s["wo"])
    ok = s["pdf"] > 0
    assert ok.mean() > 0.5
    # the same expression of the same sampled wo in both kernels (measured bit-identical); 1e-5 is headroom, not a
    # rounding bound: a pdf computed another way would differ by n·K_DOT·ε (≈ 1e-3 at n = 1000) and fail here
    np.testing.assert_allclose(s["pdf"][ok], pdf[ok], rtol=1e-5)
    np.testing.assert_allclose(s["weight"][ok], value[ok] / pdf[ok][:, None], rtol=1e-4, atol=1e-7)
    assert np.all(s["weight"][~ok] == 0)
    glossy = s["type"] == int(F.GlossyReflection)
    diffuse = s["type"] == int(F.DiffuseReflection)
    assert np.all(glossy | diffuse)
    assert np.array_equal(s["component"] == 1, glossy)
    # lobe choice ∝ albedo: P(glossy) = mean(ρ_s) / (mean(ρ_d) + mean(ρ_s)) = 0.5 / 0.7
    p = 0.5 / 0.7
    assert abs(glossy.mean() - p) < 5 * math.sqrt(p * (1 - p) / glossy.size)


def _blinn_normal_albedo(n: float) -> float:
    """∫ (n+8)/(8π)·cosⁿ(θ/2)·cos θ dω at normal incidence (h·n = cos(θ_o/2)): a 1-D integral, dense trapezoid."""
    th = np.linspace(0.0, math.pi / 2, 400_001)
    f = (n + 8) / (8 * math.pi) * np.cos(th / 2) ** n * np.cos(th) * np.sin(th) * 2 * math.pi
    return float(np.trapezoid(f, th))


@pytest.mark.parametrize("lobe, exponent, expected", [
    ("phong", 1.0, 1.0), ("phong", 10.0, 1.0), ("phong", 100.0, 1.0), ("phong", 1000.0, 1.0),
    # Blinn-Phong: the (n+8)/(8π) normalisation is approximate (docs/design.md §1); a 1-D quadrature
    # gives 1.02426 (n = 1), 1.07478 (n = 10), 1.01810 (n = 100)
    ("blinn-phong", 1.0, _blinn_normal_albedo(1.0)), ("blinn-phong", 10.0, _blinn_normal_albedo(10.0)),
    ("blinn-phong", 100.0, _blinn_normal_albedo(100.0)),
])
def test_sampled_albedo_at_normal_incidence_matches_analytic(mi, lobe, exponent, expected):
    """E[weight] with ρ_s = 1, ρ_d = 0 at θ_i = 0: exactly 1 for Phong; the quadrature for Blinn-Phong."""
    if mi.variant().startswith("scalar"):
        pytest.skip("vectorised sampling check")
    b = load_plugin(mi, lobe=lobe, rho_d=0.0, rho_s=1.0, exponent=exponent)
    s = sample_plugin(mi, b, [0.0, 0.0, 1.0], 1_000_000, seed=11)
    w = s["weight"][:, 0]
    est, se = w.mean(), w.std() / math.sqrt(w.size)
    assert abs(est - expected) < 5 * se + 2e-5, f"sampled {est:.6f} ± {se:.1e}, analytic {expected:.6f}"
    # compare.scene's energy check uses the same number (its max over angles is at normal incidence here)
    assert lobes.lobe_albedo_max(lobe, exponent) == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize("lobe", LOBES)
@pytest.mark.parametrize("theta", [30.0, 60.0, 80.0])
def test_sampled_albedo_at_oblique_incidence_matches_quadrature(mi, lobe, theta):
    if mi.variant().startswith("scalar"):
        pytest.skip("vectorised sampling check")
    n = 10.0
    b = load_plugin(mi, lobe=lobe, rho_d=0.0, rho_s=1.0, exponent=n)
    t = math.radians(theta)
    s = sample_plugin(mi, b, [math.sin(t), 0.0, math.cos(t)], 1_000_000, seed=int(theta))
    w = s["weight"][:, 0]
    est, se = w.mean(), w.std() / math.sqrt(w.size)
    expected = lobes.directional_albedo(lobe, n, t)
    assert abs(est - expected) < 5 * se + 2e-4, f"sampled {est:.6f} ± {se:.1e}, quadrature {expected:.6f}"


def test_scalar_and_vector_variants_sample_the_same_directions(mi):
    """The plugin is one piece of Python for every variant: same sample → same direction, weight, pdf."""
    if mi.variant().startswith("scalar"):
        pytest.skip("compares a vectorised variant with scalar_rgb")
    import drjit as dr

    rng = np.random.default_rng(5)
    u = rng.random((3, 64)).astype(np.float32)
    wi = [0.3, -0.2, 0.93]
    kw = dict(lobe="phong", rho_d=[0.3, 0.2, 0.1], rho_s=[0.4, 0.5, 0.6], exponent=30.0)
    b = load_plugin(mi, **kw)
    si = dr.zeros(mi.SurfaceInteraction3f, 64)
    si.wi = dr.normalize(mi.Vector3f(*wi))
    bs, weight = b.sample(mi.BSDFContext(), si, mi.Float(u[0]), mi.Point2f(u[1], u[2]))
    vec_wo, vec_w = np.array(bs.wo).T, np.array(weight).T
    with mi.variant_context("scalar_rgb"):
        bsc = load_plugin(mi, **kw)
        for k in range(64):
            ssi = dr.zeros(mi.SurfaceInteraction3f)
            ssi.wi = dr.normalize(mi.Vector3f(*wi))
            sbs, sw = bsc.sample(mi.BSDFContext(), ssi, float(u[0, k]), mi.Point2f(float(u[1, k]), float(u[2, k])))
            np.testing.assert_allclose(np.array(sbs.wo), vec_wo[k], atol=2e-5)
            np.testing.assert_allclose(np.array(sw), vec_w[k], rtol=1e-3, atol=1e-6)


def test_cuda_variant_evaluates_like_llvm(mi):
    """Runs only where a CUDA GPU is usable (cuda_ad_rgb probed by compare.mitsuba.variants)."""
    from compare.mitsuba import variants

    ok, detail = variants.probe_variant("cuda_ad_rgb") if variants._has_gpu() else (False, "no GPU")
    if not ok:
        pytest.skip(f"cuda_ad_rgb unavailable: {detail}")
    rng = np.random.default_rng(9)
    wi, wo = random_directions(rng, 200), random_directions(rng, 200)
    expected = ref_bsdf.brdf_cos("blinn-phong", [0.3] * 3, [0.5] * 3, 20.0, wi, wo)
    with mi.variant_context("cuda_ad_rgb"):
        b = load_plugin(mi, lobe="blinn-phong", rho_d=0.3, rho_s=0.5, exponent=20.0)
        got, _ = plugin_eval_pdf(mi, b, wi, wo)
    np.testing.assert_allclose(got, expected, rtol=2e-4, atol=1e-6)
