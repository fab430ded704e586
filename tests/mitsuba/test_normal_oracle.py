"""The geometry both renderers share, against an oracle of its own: the exact normals of an ellipsoid.

A smooth unit sphere scaled by S = diag(1, 2, 0.5), rotated by R and moved by t is the ellipsoid
f(x) = |S⁻¹Rᵀ(x − t)|² = 1, whose exact normal at a point x is its gradient
∇f ∝ R S⁻² Rᵀ (x − t) = R S⁻¹ p, p = S⁻¹Rᵀ(x − t) the point in the sphere's frame.  R is built here
from the scene's axis–angle rotations (Rodrigues' formula), not taken from the library's matrices.
Agreement between the two renderers cannot see a normal matrix both get wrong (both take their
normals from :meth:`compare.scene.Object.world_mesh` or the same (M⁻¹)ᵀ); this oracle can.

Tolerance of interpolated normals
---------------------------------
At the vertices the sphere's normals are its positions, so the world-space vertex normals must be the
gradient exactly (float64 rounding: the normal matrix's inverse rounds by about κ(M)·ε, κ = 4 here).
Inside a triangle both renderers interpolate the per-vertex unit normals g(p_i) with barycentrics λ,
where g(p) = A p/|A p|, A = R S⁻¹ (in world space; camera space only rotates it) is homogeneous of
degree 0, so g(q) at the triangle's point q = Σ λ_i p_i is exactly the gradient's direction at the hit.
Taylor's theorem about q: Σ λ_i g(p_i) = g(q) + Dg·Σ λ_i (p_i − q) + r, and the linear term vanishes
(Σ λ_i (p_i − q) = 0), so |r| ≤ ½ sup‖D²g‖ Σ λ_i |p_i − q|².  On the unit sphere
Σ λ_i |p_i − q|² = Σ λ_i |p_i|² − |q|² = 1 − |q|² ≤ R² for a triangle of circumradius R (its plane lies
at distance √(1 − R²) from the centre).  For u ↦ u/|u|, ‖D²‖ ≤ 3/|u|²; with u = A ξ,
‖D²g(ξ)‖ ≤ 3 κ²/|ξ|² ≤ 3 κ²/(1 − R²), κ = σ_max(A)/σ_min(A) = 4.  The interpolated normal is then
within an angle of 1.5 κ² R²/(1 − R²) (radians, to first order) of the exact one, R the largest
circumradius of the mesh (≈ half a quad's diagonal on the UV sphere).

The hit point is reconstructed from float32 depths (and a float32 ray–triangle intersection), off by
|δx| ≤ 16 ε₃₂ (|eye| + depth); the exact normal n(x) = normalize(S⁻²Rᵀ(x − t)) turns by at most
‖S⁻²‖·max(S)/|q| per unit of x, i.e. 8/|q| here: that is added to the bound, pixel by pixel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local import LocalRenderer
from compare.local.cameras import directions_from_film, film_positions
from compare.reference import ReferenceRenderer
from compare.scene import scene_from_dict

SCALE = np.array([1.0, 2.0, 0.5])
ROTATIONS = [{"axis": [1.0, 1.0, 0.0], "angle": 35.0}, {"axis": [0.0, 0.2, 1.0], "angle": -50.0}]
TRANSLATE = np.array([0.1, 0.2, -0.3])
KAPPA = float(SCALE.max() / SCALE.min())  # the condition of R S⁻¹ (and of M = R S)


def ellipsoid(segments: int = 192, rings: int = 96, resolution=(64, 64)) -> dict:
    return {
        "name": "ellipsoid-oracle",
        "camera": {"origin": [1.2, 1.5, 6.0], "target": TRANSLATE.tolist(), "up": [0.0, 1.0, 0.0], "fov": 30.0,
                   "resolution": list(resolution)},
        "materials": {"m": {"k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]}},
        "objects": [{"name": "egg", "shape": "sphere", "material": "m", "segments": segments, "rings": rings,
                     "smooth": True, "transform": {"scale": SCALE.tolist(), "rotate": ROTATIONS,
                                                   "translate": TRANSLATE.tolist()}}],
        "lights": [{"type": "directional", "direction": [-0.4, -0.6, -0.7], "irradiance": 2.0}],
        "render": {"local_spp": 1, "spp": 1, "passes": 2},
    }


def rodrigues(axis, degrees) -> np.ndarray:
    """The right-handed rotation by ``degrees`` about ``axis``: I + sin θ K + (1 − cos θ) K²."""
    k = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    t = math.radians(degrees)
    return np.eye(3) + math.sin(t) * K + (1.0 - math.cos(t)) * (K @ K)


def rotation() -> np.ndarray:
    """R: the rotations applied in the order the scene lists them (after the scale)."""
    r = np.eye(3)
    for step in ROTATIONS:
        r = rodrigues(step["axis"], step["angle"]) @ r
    return r


def exact_normals(x_world: np.ndarray) -> np.ndarray:
    """The unit gradient R S⁻² Rᵀ (x − t) of the ellipsoid's implicit function at world points x."""
    r = rotation()
    g = (((np.asarray(x_world, dtype=np.float64) - TRANSLATE) @ r) / SCALE ** 2) @ r.T
    return g / np.linalg.norm(g, axis=-1, keepdims=True)


def interpolation_bound(scene) -> float:
    """1.5 κ² R²/(1 − R²) (module notes), R the largest circumradius of the sphere's triangles (own frame)."""
    mesh = scene.objects[0].mesh
    v = mesh.positions[mesh.faces]
    a, b, c = (np.linalg.norm(v[:, i] - v[:, (i + 1) % 3], axis=1) for i in range(3))
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    r2 = float(np.max((a * b * c / (4.0 * area)) ** 2))
    return 1.5 * KAPPA ** 2 * r2 / (1.0 - r2)


#: |dn/dx| ≤ ‖S⁻²‖·max(S)/|q| (module notes), per unit of |q|.
NORMAL_TURN = float(SCALE.max() / SCALE.min() ** 2)


def angles(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angles (radians) between the rows of a and b (b unit; a normalised here)."""
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    return np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0))


def pixel_rays(camera) -> tuple[np.ndarray, np.ndarray]:
    """World-space origin and unit directions of the primary rays through the pixel centres (float64)."""
    d_cam = directions_from_film(camera, film_positions(camera, 1)[:, :, 0, :])
    return np.asarray(camera.origin, dtype=np.float64), d_cam @ camera.world_from_camera[:3, :3].T


def test_the_scene_transform_is_scale_then_rotations_then_translation():
    """The oracle's frame is the scene's: M = [R S | t] (rounding of a few float64 products)."""
    scene = scene_from_dict(ellipsoid(24, 12))
    m = scene.objects[0].world_from_object
    np.testing.assert_allclose(m[:3, :3], rotation() * SCALE, rtol=0, atol=16 * np.finfo(float).eps)
    np.testing.assert_allclose(m[:3, 3], TRANSLATE, rtol=0, atol=16 * np.finfo(float).eps)


def test_world_mesh_vertex_normals_are_the_exact_gradient():
    """At the vertices there is no interpolation: world_mesh()'s normals are the gradient at its world
    positions, to float64 rounding (64·κ·ε per component: the normal matrix's inverse, the products and the
    normalisations); the model matrix M instead tilts them by tens of degrees."""
    scene = scene_from_dict(ellipsoid(48, 24))
    world = scene.objects[0].world_mesh()
    exact = exact_normals(world.positions)
    bound = 64 * KAPPA * np.finfo(np.float64).eps
    err = np.abs(world.normals - exact).max()
    assert err <= bound, f"world_mesh normals off the gradient by {err:.3g} (bound {bound:.3g})"
    tilted = scene.objects[0].mesh.normals @ scene.objects[0].world_from_object[:3, :3].T  # what M would give
    assert math.degrees(angles(tilted, exact).max()) > 20.0


@pytest.fixture(scope="module")
def fine(mi):
    """The finely tessellated ellipsoid, its pixel rays and the interpolation bound."""
    scene = scene_from_dict(ellipsoid())
    bound = interpolation_bound(scene)
    assert bound < math.radians(1.0)  # measurably small against what a wrong normal matrix does (> 20°)
    return scene, pixel_rays(scene.camera), bound


def _check_hits(depth, normal_world, rays, bound, what):
    """Angles between a renderer's normals and the gradient at the hit points origin + depth·direction,
    within ``bound`` plus the float32 reconstruction's share (module notes), pixel by pixel."""
    origin, dirs = rays
    hit = depth > 0
    assert hit.mean() > 0.2, f"{what}: the ellipsoid covers only {hit.mean():.0%} of the image"
    d = depth[hit].astype(np.float64)
    x = origin + d[:, None] * dirs[hit]
    exact = exact_normals(x)
    q = np.linalg.norm(((x - TRANSLATE) @ rotation()) / SCALE, axis=-1)
    dx = 16.0 * float(np.finfo(np.float32).eps) * (np.linalg.norm(origin) + d)
    allowed = bound + NORMAL_TURN * dx / q
    err = angles(normal_world[hit].astype(np.float64), exact)
    worst = int(np.argmax(err - allowed))
    assert np.all(err <= allowed), (f"{what}: normal {normal_world[hit][worst]} vs exact {exact[worst]}: "
                                    f"{math.degrees(err[worst]):.4f}° > bound {math.degrees(allowed[worst]):.4f}°")
    return err


def test_local_normal_buffer_is_the_exact_gradient_at_the_hits(mi, fine):
    """The local renderer's (camera-space) normal buffer, turned to world space by world_from_camera, at the
    hit points its depth buffer gives (pixel centres, one sample): within the interpolation bound."""
    scene, rays, bound = fine
    img = LocalRenderer(scene, mi=mi).render()
    wc = scene.camera.world_from_camera[:3, :3]
    normal = img.normal.astype(np.float64) @ wc.T
    depth = np.where(img.alpha > 0, img.depth, 0.0)
    _check_hits(depth, normal, rays, bound, "local")


def test_mitsuba_aov_normal_is_the_exact_gradient_at_the_hits(mi, variant_choice, fine):
    """Mitsuba's shading normal (the reference's AOV, world space) at the hit points of its own depth AOV
    (distance from the eye along the pixel-centre ray): within the interpolation bound."""
    scene, rays, bound = fine
    aov = ReferenceRenderer(scene, variant_choice=variant_choice).aov
    _check_hits(aov.depth, aov.normal, rays, bound, "mitsuba")
