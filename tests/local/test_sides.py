"""One- and two-sided materials, emission, area lights as point lights, and the shadow-ray mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local import LocalRenderer

from .helpers import lambert, load, mitsuba_render, quad_hits, quad_scene

#: float32 machine epsilon (2⁻²³): both renderers' arithmetic.
EPS32 = float(np.finfo(np.float32).eps)

#: A float32 dot product of unit vectors (with the normalisations before it) rounds by ≤ K_DOT·ε on one
#: machine's code (FMA or not; tests/local/test_scalar.py): two independent evaluations differ by ≤ 2·K_DOT·ε.
K_DOT = 10.0


def test_one_sided_material_is_black_from_behind_ambient_included(mi):
    """Seen from below, a one-sided quad reflects nothing, not even the ambient term (Mitsuba's
    one-sided BSDFs return 0 for a back-facing ω_i, so its sky leaves it black too); the
    background shows the sky L_a, in both renderers."""
    lights = [{"type": "point", "position": [0.5, 0.2, -2.0], "intensity": 10.0}, {"type": "ambient", "radiance": 0.3}]
    d = quad_scene(lights, origin=(0.0, 0.0, -5.0), spp=4)
    d["objects"][0]["transform"] = {"scale": 1.5}  # leave some background in view
    scene = load(d)
    img = LocalRenderer(scene, mi=mi).render()
    on = img.object_id == 1
    assert on.sum() > 20 and (~on).sum() > 20
    assert np.all(img.total[on & (img.alpha == 1)] == 0.0)
    assert np.all(img.rho_a == 0.0) and np.all(img.ambient == 0.0)
    np.testing.assert_allclose(img.emission[img.alpha == 0], 0.3)
    ref = mitsuba_render(scene, mi, {"type": "direct"}, spp=4)[..., :3]
    # black on the quad in both; the sky's L_a everywhere else, each renderer's mean of 4 equal samples
    # (3 additions and a scale: ≤ 4 half-ulps each)
    np.testing.assert_allclose(img.total, ref, rtol=0, atol=4 * EPS32 * 0.3)


@pytest.mark.parametrize("model", ["phong", "blinn-phong"])
def test_two_sided_material_flips_the_normal_toward_the_viewer(mi, model):
    """A two-sided quad seen from below, lit from below, is the mirror image of the same quad seen
    and lit from above (the mirror z → −z swaps the image's x axis)."""
    mat = {"model": model, "k_diffuse": 0.5, "k_specular": 0.4, "exponent": 12.0, "two_sided": True}
    top = load(quad_scene([{"type": "point", "position": [0.7, 0.3, 2.0], "intensity": 10.0}], material=mat))
    bottom = load(quad_scene([{"type": "point", "position": [0.7, 0.3, -2.0], "intensity": 10.0}], material=mat,
                             origin=(0.0, 0.0, -5.0)))
    a = LocalRenderer(top, mi=mi).render()
    b = LocalRenderer(bottom, mi=mi).render()
    assert a.specular.max() > 0.05
    # mirrored coordinates round differently: the dot products' K_DOT·ε, times (1 + n) through the lobe, per render
    atol = 2 * K_DOT * (1 + mat["exponent"]) * EPS32 * float(a.total.max())
    np.testing.assert_allclose(b.total, a.total[:, ::-1], rtol=0, atol=atol)
    one_sided = load(quad_scene([{"type": "point", "position": [0.7, 0.3, -2.0], "intensity": 10.0}],
                                material=dict(mat, two_sided=False), origin=(0.0, 0.0, -5.0)))
    assert np.all(LocalRenderer(one_sided, mi=mi).render().total == 0.0)


def test_two_sided_back_face_equals_mitsuba_twosided(mi):
    """The same back view through Mitsuba's ``twosided`` diffuse, at the same samples."""
    mat = {"k_diffuse": 0.6, "two_sided": True}
    scene = load(quad_scene([{"type": "point", "position": [0.7, 0.3, -2.0], "intensity": 10.0}], material=mat,
                            origin=(0.0, 0.0, -5.0), spp=4))
    img = LocalRenderer(scene, mi=mi).render()
    ref = mitsuba_render(scene, mi, {"type": "direct"}, spp=4)[..., :3]
    # a Lambertian term evaluated by two renderers at the same samples: 2·K_DOT·ε relative, and the cosine's
    # absolute rounding (K_DOT·ε of the largest value) where it is small
    np.testing.assert_allclose(img.total, ref, rtol=2 * K_DOT * EPS32, atol=K_DOT * EPS32 * float(ref.max()))


def test_emission_is_seen_from_the_front_only(mi):
    """An emissive quad shows its radiance L_e from the front and nothing from behind (Mitsuba ``area``)."""
    mat = {"k_diffuse": 0.0, "emission": [2.0, 1.0, 0.5]}
    front = load(quad_scene([], material=mat, spp=4))
    back = load(quad_scene([], material=mat, origin=(0.0, 0.0, -5.0), spp=4))
    f = LocalRenderer(front, mi=mi).render()
    b = LocalRenderer(back, mi=mi).render()
    # 2, 1 and 0.5 are exact in float32, and so is the mean of 4 equal samples of them: ≤ 4 half-ulps at most
    np.testing.assert_allclose(f.emission, np.broadcast_to([2.0, 1.0, 0.5], f.emission.shape), rtol=2 * EPS32)
    np.testing.assert_array_equal(f.total, f.emission)
    assert np.all(b.total == 0.0)
    for scene, img in ((front, f), (back, b)):
        ref = mitsuba_render(scene, mi, {"type": "direct"}, spp=4)[..., :3]
        np.testing.assert_allclose(img.total, ref, rtol=4 * EPS32, atol=0)  # each side's mean of 4 samples, as above


def test_area_light_is_a_point_light_at_its_centre(mi):
    """A tilted rectangular emitter of radiance L_e and area A lights the floor as a point light at its
    centre c of intensity L_e·A·max(0, n_e·ω): L = ρ/π·L_e·A·max(0, n_e·ω)·max(0, n·l)/r², and nothing
    reaches the points behind the emitter's plane."""
    rho, l_e, half = 0.8, 5.0, 0.2
    tilt = 120.0  # the emitter's normal +z rotated 120° about x: (0, −sin 120°, cos 120°), pointing down and to −y
    centre = np.array([0.0, 0.3, 1.0])
    d = quad_scene([{"type": "area", "shape": "rectangle", "radiance": l_e,
                     "transform": {"translate": list(centre), "rotate": [{"axis": [1, 0, 0], "angle": tilt}], "scale": half}}],
                   resolution=(41, 41))
    scene = load(d)
    img = LocalRenderer(scene, mi=mi, spp=1).render()
    x, _ = quad_hits(scene)
    n_e = np.array([0.0, -math.sin(math.radians(tilt)), math.cos(math.radians(tilt))])
    area = (2 * half) ** 2
    to = centre - x
    r = np.linalg.norm(to, axis=-1)
    l = to / r[..., None]
    intensity = l_e * area * np.maximum(-(l @ n_e), 0.0)
    expected = lambert(rho, intensity / r**2, l[..., 2])
    floor = img.object_id == 1
    behind = (x - centre) @ n_e < 0
    assert (floor & behind).sum() > 50 and (floor & ~behind).sum() > 50
    np.testing.assert_allclose(img.diffuse[..., 0][floor], expected[floor], rtol=1e-4, atol=1e-7)
    assert np.all(img.diffuse[..., 0][floor & behind] == 0.0)


def test_closed_area_light_radiates_its_projected_area_and_does_not_shadow_itself(mi):
    """A spherical emitter of radius R: intensity L_e·πR² in every direction; with shadow rays on,
    the emitter itself does not block its own light."""
    rho, l_e, radius, height = 0.8, 3.0, 0.3, 1.2
    d = quad_scene([{"type": "area", "shape": "sphere", "radiance": l_e, "segments": 256, "rings": 128,
                     "transform": {"translate": [0.0, 0.0, height], "scale": radius}}], resolution=(21, 21))
    scene = load(d)
    r = LocalRenderer(scene, mi=mi, spp=1)
    img, shadowed = r.render(), r.render(shadows=True)
    x, _ = quad_hits(scene)
    to = np.array([0.0, 0.0, height]) - x
    dist = np.linalg.norm(to, axis=-1)
    area = scene.objects[1].world_mesh().face_areas().sum()  # the tessellation's area, ≈ 4πR²
    expected = lambert(rho, l_e * area / 4.0 / dist**2, to[..., 2] / dist)
    floor = img.object_id == 1
    np.testing.assert_allclose(img.diffuse[..., 0][floor], expected[floor], rtol=1e-4)
    assert area / 4.0 == pytest.approx(math.pi * radius**2, rel=1e-3)
    np.testing.assert_array_equal(shadowed.total, img.total)


@pytest.mark.parametrize("light", [{"type": "point", "position": [0.3, 0.2, 3.0], "intensity": 10.0},
                                   {"type": "spot", "position": [0.3, 0.2, 3.0], "target": [0, 0, 0], "intensity": 10.0,
                                    "cutoff_angle": 40.0},
                                   {"type": "directional", "direction": [-1.0, 0.5, -1.0], "irradiance": 1.0}],
                         ids=["point", "spot", "directional"])
def test_shadow_rays_reproduce_mitsuba_direct_with_an_occluder(mi, light):
    """A ball over the floor: with shadow rays, local == Mitsuba direct (hard shadows) at the same samples,
    in every shading frequency's visibility; without them the shadowed floor is lit; ambient is unshadowed."""
    d = quad_scene([light], resolution=(24, 24), spp=4)
    d["materials"]["b"] = {"k_diffuse": 0.5}
    d["objects"].append({"name": "ball", "shape": "sphere", "material": "b", "segments": 48, "rings": 24,
                         "transform": {"translate": [0.0, 0.0, 1.0], "scale": 0.5}})
    scene = load(d)
    r = LocalRenderer(scene, mi=mi)
    lit, shadowed = r.render(), r.render(shadows=True)
    ref = mitsuba_render(scene, mi, {"type": "direct"}, spp=4)[..., :3]
    np.testing.assert_allclose(shadowed.total, ref, rtol=1e-4, atol=1e-6)
    in_shadow = (lit.object_id == 1) & (shadowed.total[..., 0] < 0.2 * lit.total[..., 0])
    assert in_shadow.sum() > 10
    np.testing.assert_array_equal(lit.ambient, shadowed.ambient)
    faces = r.faces_seen()
    floor = np.all((faces >= 0) & (r.vertices.face_object[np.maximum(faces, 0)] == 0), axis=-1)  # only floor samples
    flat, gouraud = (r.render(shading=s, shadows=True).total[..., 0] for s in ("flat", "gouraud"))
    if light["type"] == "spot":
        # the floor's only vertices, its corners, lie outside the cone: Gouraud leaves it black
        assert np.all(gouraud[floor] == 0.0)
    else:  # the same shadow rays in every shading frequency (a lit floor is lit in all of them)
        np.testing.assert_array_equal(flat[floor] == 0.0, gouraud[floor] == 0.0)
        np.testing.assert_array_equal(flat[floor] == 0.0, shadowed.total[..., 0][floor] == 0.0)


def test_shadow_rays_leave_the_ambient_term_alone(mi):
    scene_d = quad_scene([{"type": "point", "position": [0.0, 0.0, 3.0], "intensity": 5.0},
                          {"type": "ambient", "radiance": 0.2}], resolution=(16, 16))
    scene_d["objects"].append({"name": "lid", "shape": "rectangle", "material": "m",
                               "transform": {"translate": [0.0, 0.0, 2.0], "scale": 10.0}})
    scene_d["camera"]["origin"] = [0.0, 0.0, 1.5]
    scene = load(scene_d)
    r = LocalRenderer(scene, mi=mi)
    a, b = r.render(), r.render(shadows=True)
    # ρ_a = ρ_d by default; ρ_a and L_a rounded to float32 and their product: 3 half-ulps
    np.testing.assert_allclose(a.ambient, 0.8 * 0.2, rtol=2 * EPS32)
    np.testing.assert_array_equal(b.ambient, a.ambient)
    assert np.all(b.diffuse == 0.0) and a.diffuse.min() > 0.0
    np.testing.assert_allclose(a.ambient, a.rho_a * 0.2, rtol=2 * EPS32)  # L_a rounded, and the product: 2 half-ulps
