"""The local renderer's exact sky term: what a uniform, unoccluded sky reflects, L_a·(ρ_d + ρ_s·A(θ_v)).

It is the exact counterpart of the ambient term ρ_a·L_a (docs/design.md §4):
the attribution splits the ambient term's own error from sky occlusion with
it. Checked against the lobe's albedo computed independently at each pixel's
view angle (the quad's hit points and view vectors in closed form).
"""

from __future__ import annotations

import math

import numpy as np

from compare.lobes import directional_albedos
from compare.local import LocalRenderer
from compare.local.shading import MaterialTable

from .helpers import load, quad_hits, quad_scene

L_A = 0.7
GLOSSY = {"model": "blinn-phong", "k_diffuse": 0.5, "color_diffuse": [1.0, 0.8, 0.6], "k_specular": 0.4,
          "exponent": 50.0}

#: The albedo table's interpolation (≤ 1e-4 away from grazing, tests/lobes) plus the quadrature's own 1e-4,
#: and float32 rounding of the shading (a few ε of the value).
ALBEDO_ERROR = 2e-4


def _expected(scene, material_row: int = 0) -> np.ndarray:
    table = MaterialTable.from_scene(scene)
    _, v = quad_hits(scene)
    cos_v = np.clip(v[..., 2] / np.linalg.norm(v, axis=-1), 0.0, 1.0)  # the quad's normal is +z
    a = np.asarray(directional_albedos("blinn-phong", 50.0, np.arccos(cos_v).ravel())).reshape(cos_v.shape)
    rho_d, rho_s = table.rho_d[material_row], table.rho_s[material_row]
    return L_A * (rho_d + rho_s * a[..., None])


def test_the_sky_term_of_a_glossy_quad_is_its_albedo_toward_each_pixels_eye(mi):
    scene = load(quad_scene([{"type": "ambient", "radiance": L_A}], material=GLOSSY, resolution=(9, 9),
                            origin=(0.0, 0.0, 2.0)))
    renderer = LocalRenderer(scene, mi=mi)
    img = renderer.render(shading="phong")
    expected = _expected(scene)
    bound = L_A * MaterialTable.from_scene(scene).rho_s.max() * ALBEDO_ERROR + 8 * np.finfo(np.float32).eps
    assert np.abs(img.sky - expected).max() <= bound
    # the view angles span enough of the lobe for the term to differ from the ambient term's constant
    assert expected[..., 0].max() - expected[..., 0].min() > 0.01
    # the ambient term is ρ_a·L_a, unchanged
    assert np.allclose(img.ambient, MaterialTable.from_scene(scene).rho_a[0] * L_A, rtol=4 * np.finfo(np.float32).eps)
    # flat shading evaluates the model once per triangle, at its centroid: the quad [−4, 4]² in z = 0 has
    # two, both (4/3, 4/3) off its centre in x and y whichever diagonal splits it; the eye is 2 above the centre
    flat = renderer.render(shading="flat").sky
    cos_c = 2.0 / math.sqrt(2 * (4 / 3) ** 2 + 4.0)
    table = MaterialTable.from_scene(scene)
    a_c = directional_albedos("blinn-phong", 50.0, [math.acos(cos_c)])[0]
    at_centroid = L_A * (table.rho_d[0] + table.rho_s[0] * a_c)
    assert np.abs(flat - at_centroid).max() <= bound


def test_a_diffuse_surfaces_sky_term_is_its_albedo_times_the_sky(mi):
    """No lobe: L_a·ρ_d at every view angle (the ambient term is exact here when ρ_a = ρ_d)."""
    scene = load(quad_scene([{"type": "ambient", "radiance": L_A}], resolution=(9, 9)))
    img = LocalRenderer(scene, mi=mi).render()
    rho_d = MaterialTable.from_scene(scene).rho_d[0]
    assert np.allclose(img.sky, L_A * rho_d, rtol=4 * np.finfo(np.float32).eps, atol=0.0)


def test_without_ambient_light_there_is_no_sky_and_in_classic_units_it_is_the_ambient_term(mi):
    lit = [{"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 3.0}]
    scene = load(quad_scene(lit, material=GLOSSY, resolution=(9, 9)))
    assert np.all(LocalRenderer(scene, mi=mi).render().sky == 0.0)
    scene = load(quad_scene(lit + [{"type": "ambient", "radiance": L_A}], material=GLOSSY, resolution=(9, 9)))
    classic = LocalRenderer(scene, mi=mi).render(units="classic")
    assert np.array_equal(classic.sky, classic.ambient)


def test_a_one_sided_surface_seen_from_behind_reflects_no_sky(mi):
    scene = load(quad_scene([{"type": "ambient", "radiance": L_A}], material=GLOSSY, resolution=(9, 9),
                            origin=(0.0, 0.0, -2.0)))
    img = LocalRenderer(scene, mi=mi).render()
    assert img.alpha.min() == 1.0 and np.all(img.sky == 0.0)
    assert math.isclose(float(img.emission.max()), 0.0)
