"""Shading frequencies: flat per triangle, Gouraud per vertex, Phong per sample; perspective-correct interpolation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare import geometry
from compare.local import LocalRenderer

from .helpers import lambert, load, quad_scene, sphere_scene, unit
from .test_scalar import shade_tolerance


def test_flat_constant_per_triangle_and_evaluated_at_centroid(mi):
    """Every sample of a triangle gets one colour: Lambert's law with the face normal at the centroid."""
    lpos, intensity, rho = np.array([2.0, 2.5, 3.0]), 8.0, np.array([1.0, 0.6, 0.3]) * 0.8
    scene = load(sphere_scene([{"type": "point", "position": list(lpos), "intensity": intensity}],
                              segments=12, rings=6, spp=1, resolution=(48, 40)))
    r = LocalRenderer(scene, mi=mi)
    img = r.render(shading="flat")
    faces = r.faces_seen()[..., 0]
    world = scene.objects[0].world_mesh()
    tri = world.positions[world.faces]
    checked = 0
    for f in np.unique(faces[faces >= 0]):
        values = img.total[faces == f]
        assert np.all(values == values[0]), f"face {f} is not flat"
        c = tri[f].mean(0)  # centroid
        n = unit(np.cross(tri[f, 1] - tri[f, 0], tri[f, 2] - tri[f, 0]))  # (v2 − v1) × (v3 − v1)
        to = lpos - c
        expected = lambert(rho, intensity / (to @ to), n @ unit(to))
        np.testing.assert_allclose(values[0], expected, rtol=1e-4, atol=1e-7)
        checked += 1
    assert checked > 20


def test_highlight_inside_triangle_lost_by_gouraud_kept_by_phong(mi):
    """On a coarse sphere, a sharp highlight centred inside a triangle: Phong shading finds its peak,
    Gouraud interpolates vertex colours that all miss it.

    The eye and the light sit together on the axis through one face's centroid, so the mirror
    condition r·v = 1 holds where the interpolated normal points along that axis: inside the face,
    while every vertex normal is ≥ 25° away from it ((cos 25°)²⁰⁰ ≈ 4·10⁻⁹).
    """
    mesh = geometry.sphere(6, 4)
    tri = mesh.positions[mesh.faces]
    dirs = unit(tri.mean(1))
    face = int(np.argmin(np.abs(dirs[:, 2]) + np.abs(dirs[:, 1] - 0.3)))  # a face of a middle ring
    axis = dirs[face]
    assert (unit(tri[face]) @ axis).max() < math.cos(math.radians(25.0))
    eye = 4.0 * axis
    n_exp, k_s, intensity = 200.0, 0.6, 10.0
    mat = {"model": "phong", "k_diffuse": 0.2, "k_specular": k_s, "exponent": n_exp}
    d = sphere_scene([{"type": "point", "position": list(eye), "intensity": intensity}], material=mat,
                     segments=6, rings=4, resolution=(64, 64), fov=40.0)
    d["objects"][0]["transform"] = {}
    d["camera"].update(origin=list(eye), target=[0.0, 0.0, 0.0], up=[0.0, 0.0, 1.0])
    r = LocalRenderer(load(d), mi=mi)
    # fragments on a fine barycentric grid of the face
    k = 60
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    keep = i + j <= k
    lam = np.stack([i[keep], j[keep], k - i[keep] - j[keep]], -1) / k
    faces = np.full(lam.shape[0], face)
    spec_phong = r.shade_fragments(faces, lam, shading="phong")["specular"][:, 0]
    spec_gouraud = r.shade_fragments(faces, lam, shading="gouraud")["specular"][:, 0]
    # the lobe's peak value where r·v = 1: ρ_s (n+2)/(2π)·I·cos θ_i/r², the distance being that to the face's plane
    plane_dist = 4.0 - float(tri[face].mean(0) @ axis)
    peak = k_s * (n_exp + 2) / (2 * math.pi) * intensity / plane_dist**2
    assert spec_phong.max() == pytest.approx(peak, rel=0.02)
    assert spec_gouraud.max() < 1e-6 * peak
    # the same in the image (the box filter spreads the narrow peak over a few pixels)
    phong, gouraud = r.render(shading="phong"), r.render(shading="gouraud")
    assert phong.specular.max() > 0.2 * peak
    assert gouraud.specular.max() < 1e-6 * peak


def test_vertex_and_pixel_shading_agree_at_the_vertices(mi):
    """At a triangle's corners (λ = e_k) Gouraud's interpolated colour and Phong's per-fragment
    colour are the same evaluation of the reflection model; inside they differ."""
    mat = {"model": "blinn-phong", "k_diffuse": 0.5, "k_specular": 0.4, "exponent": 20.0, "k_ambient": 0.3}
    lights = [{"type": "point", "position": [1.5, 2.0, 3.0], "intensity": 12.0},
              {"type": "directional", "direction": [-0.3, -1.0, -0.4], "irradiance": 0.7},
              {"type": "spot", "position": [-1.0, 2.0, 2.0], "target": [0.0, 0.0, 0.0], "intensity": 9.0},
              {"type": "ambient", "radiance": 0.1}]
    scene = load(sphere_scene(lights, material=mat, segments=10, rings=6))
    r = LocalRenderer(scene, mi=mi)
    nf = r.vertices.face_count
    faces = np.repeat(np.arange(nf), 3)
    lam = np.tile(np.eye(3), (nf, 1))
    g = r.shade_fragments(faces, lam, shading="gouraud")
    p = r.shade_fragments(faces, lam, shading="phong")
    # two kernels (vertex and fragment stage) evaluate the same model: they differ by their rounding, bounded
    # as for the scalar path (shade_tolerance: the dot products' K_DOT·ε times n for the lobe, and the spot's ramp)
    for k in ("ambient", "diffuse", "specular", "rho_a"):
        atol = shade_tolerance(scene, k) * max(float(np.abs(p[k]).max()), 1e-30)
        np.testing.assert_allclose(g[k], p[k], rtol=0, atol=atol, err_msg=f"{k} (atol {atol:.3g})")
    assert p["specular"].max() > 0.01
    # inside: Gouraud is the barycentric mix of the corner colours, Phong is not
    rng = np.random.default_rng(3)
    lam_in = rng.dirichlet(np.ones(3), size=nf)
    g_in = r.shade_fragments(np.arange(nf), lam_in, shading="gouraud")
    p_in = r.shade_fragments(np.arange(nf), lam_in, shading="phong")
    mix = (p["diffuse"].reshape(nf, 3, 3) * lam_in[:, :, None]).sum(1)
    # the corners' colours as above, then a float32 mix of 3 non-negative terms (≤ 5 half-ulps, inside the bound)
    atol = shade_tolerance(scene, "diffuse") * float(np.abs(mix).max())
    np.testing.assert_allclose(g_in["diffuse"], mix, rtol=0, atol=atol)
    assert np.abs(p_in["specular"] - g_in["specular"]).max() > 1e-3


def test_flat_fragments_equal_the_centroid_colour(mi):
    """Flat shading gives every fragment of a face the colour at its centroid (λ = ⅓, ⅓, ⅓) with the face normal."""
    lights = [{"type": "point", "position": [1.5, 2.0, 3.0], "intensity": 12.0}]
    scene = load(sphere_scene(lights, segments=8, rings=5))
    r = LocalRenderer(scene, mi=mi)
    nf = r.vertices.face_count
    rng = np.random.default_rng(4)
    a = r.shade_fragments(np.arange(nf), rng.dirichlet(np.ones(3), size=nf), shading="flat")
    b = r.shade_fragments(np.arange(nf), rng.dirichlet(np.ones(3), size=nf), shading="flat")
    for k in ("ambient", "diffuse", "specular", "rho_a"):
        np.testing.assert_array_equal(a[k], b[k])
    c = r.shade_fragments(np.arange(nf), np.full((nf, 3), 1.0 / 3.0), shading="phong")  # Phong at the centroid ...
    assert np.abs(c["diffuse"] - a["diffuse"]).max() > 1e-4  # ... uses the interpolated normal, not the face normal


def test_interpolated_position_is_perspective_correct(mi):
    """On a quad seen at 60° incidence, the interpolated camera-space position of every sample lies on
    its ray and on the plane: eye + depth·d hits z = 0 (affine screen-space interpolation would not)."""
    d = quad_scene([{"type": "ambient", "radiance": 1.0}], resolution=(33, 25), origin=(0.0, -4.0, 2.3))
    d["camera"]["target"] = [0.0, 0.5, 0.0]
    d["objects"][0]["transform"] = {"scale": 30.0}
    scene = load(d)
    img = LocalRenderer(scene, mi=mi, spp=1).render()
    from compare.local.cameras import directions_from_film, film_positions

    cam = scene.camera
    dirs = directions_from_film(cam, film_positions(cam, 1)[:, :, 0]) @ cam.world_from_camera[:3, :3].T
    hit = np.asarray(cam.origin) + img.depth[..., None] * dirs
    assert np.all(img.alpha == 1.0)
    assert np.abs(hit[..., 2]).max() < 2e-5 * img.depth.max()
    # and the depth is the analytic distance to the plane along each ray
    t = -cam.origin[2] / dirs[..., 2]
    # the float32 ray direction's components round by ≤ 4ε (camera matrix and normalisation), and t = −o_z/d_z
    # turns that into a relative error 4ε/|d_z|: the condition of grazing rays
    rtol = 4 * float(np.finfo(np.float32).eps) * float((1.0 / np.abs(dirs[..., 2])).max())
    np.testing.assert_allclose(img.depth, t, rtol=rtol)
