"""The scalar path: in Mitsuba's ``scalar_rgb`` variant the local renderer gives the JIT path's images.

In a scalar variant Mitsuba casts the rays one by one and the stages after visibility run the same
functions on NumPy arrays (:mod:`compare.local.arrays`). The two paths differ only in float32
rounding: Dr.Jit fuses the products of dot products into FMAs and has its own ``acos`` and
``power``, and Mitsuba's scalar sensor rounds the last bit of a ray direction differently from its
LLVM kernel (measured: ≤ 3e-7, on most rays). Rounding then matters in three places only, which the
comparisons mask or bound:

* a ray that hits an edge shared by two triangles exactly may take the other side (the reference
  of each variant does the same, since its rays are the local renderer's);
* barycentrics of a triangle seen at grazing incidence amplify a direction's last bit
  (silhouette pixels: relative differences up to ~1e-4 of the image's maximum);
* a shadow ray that grazes an occluder may flip (one sample of a pixel).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from compare.local import LocalRenderer, render_local_set
from compare.local.arrays import NumPy
from compare.local.cameras import film_samples
from compare.scene import SpotLight

from .helpers import load, mitsuba_render
from .test_alignment import _near_plane_offset, three_objects

LAYERS = ("total", "ambient", "diffuse", "specular", "emission", "rho_a", "depth", "normal", "alpha")


@pytest.fixture
def jit(mi):
    """The session's variant, which the scalar path is compared with: it must be a JIT one."""
    if not mi.variant().startswith(("llvm_", "cuda_")):
        pytest.skip(f"the session variant {mi.variant()!r} is not a JIT one: nothing to compare the scalar path with")
    return mi


def scalar_renderer(mi, scene, **kwargs) -> LocalRenderer:
    """A renderer made in ``scalar_rgb`` (it keeps that variant for every later call)."""
    with mi.variant_context("scalar_rgb"):
        return LocalRenderer(scene, mi=mi, **kwargs)


BALL_OVER_FLOOR = {
    "name": "ball-over-floor",
    "camera": {"origin": [0.6, 2.2, 4.0], "target": [0.0, 0.4, 0.0], "up": [0.0, 1.0, 0.0], "fov": 45.0,
               "resolution": [32, 24]},
    "materials": {"floor": {"k_diffuse": 0.6, "color_diffuse": [0.9, 0.8, 0.7]},
                  "ball": {"model": "phong", "k_diffuse": 0.4, "color_diffuse": [1.0, 0.5, 0.2], "k_specular": 0.4,
                           "exponent": 30.0}},
    "objects": [{"name": "floor", "shape": "rectangle", "material": "floor",
                 "transform": {"rotate": [{"axis": [1.0, 0.0, 0.0], "angle": -90.0}], "scale": 2.5}},
                {"name": "ball", "shape": "sphere", "material": "ball", "segments": 32, "rings": 16,
                 "transform": {"translate": [0.0, 0.7, 0.0], "scale": 0.5}}],
    "lights": [],
    "render": {"local_spp": 4},
}

AMBIENT = {"type": "ambient", "radiance": 0.05}
BLINN = {"model": "blinn-phong", "k_diffuse": 0.3, "k_specular": 0.5, "exponent": 60.0}


def case(name: str) -> tuple[dict, str]:
    """A small scene for each feature the scalar path must reproduce, and its units."""
    d = copy.deepcopy(BALL_OVER_FLOOR)
    units = "physical"
    if name == "point":
        d["lights"] = [{"type": "point", "position": [1.0, 3.0, 1.0], "intensity": 12.0}, AMBIENT]
    elif name == "spot":  # Blinn-Phong ball, Phong floor
        d["materials"]["ball"] = dict(BLINN)
        d["materials"]["floor"] = {"model": "phong", "k_diffuse": 0.5, "k_specular": 0.3, "exponent": 12.0}
        d["lights"] = [{"type": "spot", "position": [-1.0, 3.0, 1.5], "target": [0.0, 0.3, 0.0], "intensity": 40.0,
                        "cutoff_angle": 25.0, "beam_width": 15.0}, AMBIENT]
    elif name == "directional":
        d["materials"]["ball"] = dict(BLINN)
        d["lights"] = [{"type": "directional", "direction": [-0.6, -1.0, -0.3], "irradiance": 1.5}]
    elif name == "area":  # an emitter tilted toward the camera: its emission is seen directly, from the front
        d["materials"]["floor"] = dict(BLINN, k_diffuse=0.5, exponent=20.0)
        d["lights"] = [{"type": "area", "shape": "rectangle", "radiance": 4.0,
                        "transform": {"translate": [1.0, 1.3, -0.6], "rotate": [{"axis": [1, 0, 0], "angle": 60.0}],
                                      "scale": 0.3}}, AMBIENT]
    elif name == "two-sided":  # seen and lit from below the floor, the ball below it too
        d["camera"].update(origin=[0.6, -2.4, 4.0], target=[0.0, -0.3, 0.0])
        d["materials"]["floor"] = dict(BLINN, k_diffuse=0.5, exponent=15.0, two_sided=True)
        d["objects"][1]["transform"]["translate"] = [0.0, -0.7, 0.0]
        d["lights"] = [{"type": "point", "position": [0.5, -3.0, 0.8], "intensity": 15.0}, AMBIENT]
    elif name == "classic":
        units = "classic"
        d["lights"] = [{"type": "point", "position": [1.0, 3.0, 1.0], "intensity": 0.8},
                       {"type": "directional", "direction": [0.5, -1.0, -0.5], "irradiance": 0.4}, AMBIENT]
    else:
        raise ValueError(name)
    return d, units


def assert_frames_agree(reference: LocalRenderer, test: LocalRenderer, frames_ref: dict, frames_test: dict) -> None:
    """Scalar frames (``test``) equal JIT frames (``reference``) to float32 rounding (module notes).

    Pixels whose samples all see the same faces (≥ 97 % of them) must agree within
    2e-4·max + 1e-4·|value| per layer, but for at most 1 % of them (grazing shadow rays
    and barycentrics); everywhere, within 1e-6·max + 1e-5·|value| for ≥ 95 % of the pixels.
    """
    same = np.all(reference.faces_seen() == test.faces_seen(), axis=-1)
    assert same.mean() >= 0.97, f"only {same.mean():.2%} of the pixels see the same faces"
    for key, ref in frames_ref.items():
        img = frames_test[key]
        assert (img.shading, img.units, img.shadows, img.spp) == (ref.shading, ref.units, ref.shadows, ref.spp)
        np.testing.assert_array_equal(img.object_id[same], ref.object_id[same])
        for name in LAYERS:
            a, b = getattr(ref, name).astype(np.float64), getattr(img, name).astype(np.float64)
            assert b.shape == a.shape and getattr(img, name).dtype == np.float32, (key, name)
            scale = max(float(np.abs(a).max()), 1e-12)
            err = np.abs(a - b)
            if err.ndim == 3:
                err, mag = err.max(-1), np.abs(a).max(-1)
            else:
                mag = np.abs(a)
            loose = err <= 2e-4 * scale + 1e-4 * mag
            tight = err <= 1e-6 * scale + 1e-5 * mag
            assert loose[same].mean() >= 0.99, f"{key} {name}: {(~loose[same]).sum()} pixels differ, worst {err.max():.3g}"
            assert tight.mean() >= 0.95, f"{key} {name}: only {tight.mean():.2%} of the pixels agree to float32 rounding"


@pytest.mark.parametrize("name", ["point", "spot", "directional", "area", "two-sided", "classic"])
def test_scalar_frames_equal_the_jit_frames(jit, name):
    """Every shading frequency with and without shadow rays, in both variants, from one scene each."""
    d, units = case(name)
    scene = load(d)
    a = LocalRenderer(scene, mi=jit)
    b = scalar_renderer(jit, scene)
    assert b.variant == "scalar_rgb" and jit.variant() == a.variant  # the session's variant is left alone
    frames_a = {(s, sh): a.render(shading=s, units=units, shadows=sh) for s in ("flat", "gouraud", "phong")
                for sh in (False, True)}
    frames_b = {(s, sh): b.render(shading=s, units=units, shadows=sh) for s in ("flat", "gouraud", "phong")
                for sh in (False, True)}
    assert_frames_agree(a, b, frames_a, frames_b)
    phong, shadowed = frames_b[("phong", False)], frames_b[("phong", True)]
    assert phong.total.max() > 0.0 and np.all(np.isfinite(phong.total))
    if name in ("point", "spot", "directional", "area"):  # the ball shadows the floor
        assert (shadowed.total < phong.total - 1e-3 * phong.total.max()).any()
    if name == "area":
        assert phong.emission.max() > 1.0  # the emitter, seen from the front
    if name == "two-sided":
        assert phong.specular.max() > 0.0  # the floor's underside, lit through its flipped normal


#: float32 machine epsilon (2⁻²³).
EPS32 = float(np.finfo(np.float32).eps)

#: How far one path's dot product of unit vectors may round, in ε: the three-term sum itself γ₃ ≈ 1.5ε
#: (FMA or not), and each of the two unit vectors it takes (v/√(v·v): the sum, the square root and the
#: division) ≈ 1.5ε more; the difference of the two paths is at most twice that, ≈ 9ε, taken as 10ε.
K_DOT = 10.0


def shade_tolerance(scene, layer: str) -> float:
    """The largest difference of the two paths' fragments, per unit of the layer's peak value.

    A term is a product of dot products c of unit vectors (each rounds by ≤ K_DOT·ε, above) and of
    functions of them; its absolute error is the sum of each factor's derivative times K_DOT·ε:

    * the diffuse term's l·n and the light's geometry: derivative 1 (of the term at its peak);
    * the specular lobe (c)ⁿ, c = n·h or r·v: n·cⁿ⁻¹ ≤ n, so n·K_DOT·ε at most (the largest exponent);
    * a spot's ramp (cutoff − acos c)/(cutoff − beam): 1/(sin θ·(cutoff − beam)) with θ ≥ beam.

    Ambient, emission and ρ_a involve no dot product (a factor 1 covers them).
    """
    condition = 1.0
    for light in scene.lights:
        if isinstance(light, SpotLight) and light.cutoff_angle > light.beam_width:
            beam, cutoff = math.radians(light.beam_width), math.radians(light.cutoff_angle)
            condition = max(condition, 1.0 + 1.0 / (math.sin(beam) * (cutoff - beam)))
    if layer == "specular":
        condition += max(m.exponent for m in scene.materials.values())
    return K_DOT * EPS32 * condition


def test_scalar_shade_fragments_equal_the_jit_ones(jit):
    """The same fragments (faces, barycentrics) through both paths: no rays involved, so only the
    arithmetic's rounding differs, bounded by :func:`shade_tolerance` times the layer's largest value
    over the 4000 fragments (which stands in for the peak of each term: every light's highlight is hit)."""
    d, _ = case("spot")
    d["lights"] += [{"type": "point", "position": [1.0, 3.0, 1.0], "intensity": 12.0},
                    {"type": "directional", "direction": [-0.6, -1.0, -0.3], "irradiance": 1.5}]
    d["materials"]["floor"]["two_sided"] = True
    scene = load(d)
    a, b = LocalRenderer(scene, mi=jit), scalar_renderer(jit, scene)
    rng = np.random.default_rng(7)
    nf = a.vertices.face_count
    faces = rng.integers(0, nf, size=4000)
    lam = rng.dirichlet(np.ones(3), size=faces.shape[0])
    for units in ("physical", "classic"):
        for shading in ("flat", "gouraud", "phong"):
            ta = a.shade_fragments(faces, lam, shading=shading, units=units)
            tb = b.shade_fragments(faces, lam, shading=shading, units=units)
            for k, v in ta.items():
                assert tb[k].shape == v.shape and tb[k].dtype == np.float32
                atol = shade_tolerance(scene, k) * max(float(np.abs(v).max()), 1e-30)
                np.testing.assert_allclose(tb[k], v, rtol=0.0, atol=atol,
                                           err_msg=f"{shading} {units} {k} (atol {atol:.3g})")
            assert ta["specular"].max() > 0.0


def test_scalar_rays_are_mitsubas_own(mi):
    """In scalar_rgb the sample positions are the JIT ones bit for bit, and the rays through them hit
    at exactly the scalar reference's ``depth`` AOV distances (one sample per pixel); the local depth
    buffer then equals that AOV plus the near-plane offset, within 1e-5 relative."""
    scene = load(three_objects(spp=1))
    cam = scene.camera
    x, y = film_samples(NumPy(), cam, 1)
    if mi.variant().startswith(("llvm_", "cuda_")):
        from compare.local.arrays import Jit

        xj, yj = film_samples(Jit(mi), cam, 1)
        np.testing.assert_array_equal(x, xj.numpy())
        np.testing.assert_array_equal(y, yj.numpy())
    from compare.mitsuba import bridge

    with mi.variant_context("scalar_rgb"):
        r = LocalRenderer(scene, mi=mi)
        ms = bridge.load(scene, mi, integrator={"type": "aov", "aovs": "dd.y:depth"}, spp=1)
        aov = mitsuba_render(scene, mi, {"type": "aov", "aovs": "dd.y:depth"}, spp=1)[..., 0].astype(np.float32)
        sensor = r.raycaster.sensor
        t = []
        for xi, yi in zip(x.tolist(), y.tolist()):
            ray, _ = sensor.sample_ray(0.0, 0.0, mi.Point2f(xi, yi), mi.Point2f(0.5, 0.5))
            pi = ms.ray_intersect_preliminary(ray)
            t.append(pi.t if pi.is_valid() else 0.0)
    np.testing.assert_array_equal(np.asarray(t, dtype=np.float32).reshape(cam.height, cam.width), aov)
    img = r.render()
    covered = img.alpha > 0
    assert covered.mean() > 0.5 and np.array_equal(covered, aov > 0)
    expected = aov + _near_plane_offset(scene, 1)
    # The local depth is the length of the hit's interpolated camera-space position: float32 barycentrics of a
    # triangle seen at incidence θ amplify the hit's rounding by ~1/cos θ (module notes), so this is no
    # fixed bound: measured ≤ 12 ε on this scene; 1e-5 ≈ 84 ε leaves a 7-fold margin.
    np.testing.assert_allclose(img.depth[covered], expected[covered], rtol=1e-5)


def test_scalar_render_local_set_shares_visibility_and_leaves_the_variant_alone(mi):
    d, _ = case("point")
    scene = load(d)
    before = mi.variant()
    with mi.variant_context("scalar_rgb"):
        frames = render_local_set(scene, mi=mi)
    assert mi.variant() == before
    first = frames[("flat", False)]
    assert len(frames) == 6
    for img in frames.values():
        assert img.depth is first.depth and img.object_id is first.object_id
        assert img.total.dtype == np.float32 and not img.total.flags.writeable
    r = scalar_renderer(mi, scene)
    np.testing.assert_array_equal(r.render(shading="gouraud", shadows=True).total, frames[("gouraud", True)].total)


def test_scalar_spectral_variant_renders_the_rgb_frames(mi):
    """Any scalar variant runs the same path: ``scalar_spectral`` (whose rays carry wavelengths) gives
    ``scalar_rgb``'s frames, shadow rays toward an area light included."""
    if "scalar_spectral" not in mi.variants():
        pytest.skip("this Mitsuba has no scalar_spectral variant")
    d, _ = case("area")
    scene = load(d)
    rgb = scalar_renderer(mi, scene)
    with mi.variant_context("scalar_spectral"):
        spectral = LocalRenderer(scene, mi=mi)
    for shadows in (False, True):
        np.testing.assert_array_equal(spectral.render(shadows=shadows).total, rgb.render(shadows=shadows).total)
