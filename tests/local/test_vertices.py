"""The vertex stage: model-view transforms and the normal matrix (M⁻¹)ᵀ."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.local import LocalRenderer
from compare.local.cameras import camera_from_world, directions_from_film, film_positions
from compare.local.vertices import VertexBuffer

from .helpers import load, unit

SCALE = (1.0, 0.3, 1.0)
ROTATE = [{"axis": [1.0, 1.0, 0.0], "angle": 30.0}]
TRANSLATE = [0.2, -0.1, 0.3]


def ellipsoid_scene(segments=24, rings=12, resolution=(48, 48), spp=1) -> dict:
    return {
        "name": "ellipsoid",
        "camera": {"origin": [0.5, 0.8, 4.0], "target": TRANSLATE, "fov": 35.0, "resolution": list(resolution)},
        "materials": {"m": {"k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]}},
        "objects": [{"name": "egg", "shape": "sphere", "material": "m", "segments": segments, "rings": rings,
                     "transform": {"translate": TRANSLATE, "rotate": ROTATE, "scale": list(SCALE)}}],
        "lights": [{"type": "directional", "direction": [-0.4, -0.6, -0.7], "irradiance": 2.0}],
        "render": {"local_spp": spp},
    }


def analytic_normals(scene, x_world):
    """The ellipsoid's normals from its implicit equation |S⁻¹Rᵀ(x − t)|² = 1: ∇ ∝ R S⁻² Rᵀ (x − t)."""
    m = scene.objects[0].world_from_object
    r = m[:3, :3] / np.asarray(SCALE)  # the rotation: M = R·S
    q = (np.asarray(x_world) - m[:3, 3]) @ r  # Rᵀ(x − t), row vectors
    return unit((q / np.square(SCALE)) @ r.T)


def test_vertex_stage_is_the_model_view_transform():
    """Camera-space vertices are camera_from_world · world_from_object · p; normals rotate with the camera."""
    scene = load(ellipsoid_scene())
    vb = VertexBuffer.from_scene(scene)
    world = scene.objects[0].world_mesh()
    cw = camera_from_world(scene.camera)
    # float64 products of a few 4×4 matrices with coordinates ≤ 5: ≤ γ₁₂·5 ≈ 7e-15 each, and a matrix inverse
    # of condition ≈ 3: 1e-12 is far above any machine's rounding, far below any wrong transform
    np.testing.assert_allclose(vb.positions, world.positions @ cw[:3, :3].T + cw[:3, 3], atol=1e-12)
    np.testing.assert_allclose(vb.normals, world.normals @ cw[:3, :3].T, atol=1e-12)
    np.testing.assert_allclose(cw @ scene.camera.world_from_camera, np.eye(4), atol=1e-12)


def test_normal_matrix_gives_the_analytic_ellipsoid_normals():
    """A sphere scaled by (1, 0.3, 1): (M⁻¹)ᵀ carries its normals onto the ellipsoid's (to 1e-12)."""
    scene = load(ellipsoid_scene())
    vb = VertexBuffer.from_scene(scene)
    wc = scene.camera.world_from_camera
    world_normals = vb.normals @ wc[:3, :3].T
    world_positions = vb.positions @ wc[:3, :3].T + wc[:3, 3]
    np.testing.assert_allclose(world_normals, analytic_normals(scene, world_positions), atol=1e-12)  # float64, as above


def test_model_matrix_for_normals_fails_the_ellipsoid():
    """Carrying normals with M itself tilts them by up to tens of degrees on the squashed sphere."""
    scene = load(ellipsoid_scene())
    vb = VertexBuffer.from_scene(scene, normal_matrix=lambda m: m[:3, :3])
    wc = scene.camera.world_from_camera
    world_normals = vb.normals @ wc[:3, :3].T
    world_positions = vb.positions @ wc[:3, :3].T + wc[:3, 3]
    cos = (world_normals * analytic_normals(scene, world_positions)).sum(-1)
    assert math.degrees(math.acos(cos.min())) > 30.0


@pytest.mark.parametrize("use_normal_matrix", [True, False], ids=["normal-matrix", "model-matrix"])
def test_rendered_ellipsoid_shades_with_the_analytic_normals(mi, use_normal_matrix):
    """Phong shading of a finely tessellated ellipsoid: the normal buffer and Lambert shading follow the
    analytic normals at the hit points (within the tessellation's error) with (M⁻¹)ᵀ, and fail with M."""
    scene = load(ellipsoid_scene(segments=192, rings=96))
    vertices = None if use_normal_matrix else VertexBuffer.from_scene(scene, normal_matrix=lambda m: m[:3, :3])
    img = LocalRenderer(scene, mi=mi, vertices=vertices).render()
    cam = scene.camera
    dirs = directions_from_film(cam, film_positions(cam, 1)[:, :, 0]) @ cam.world_from_camera[:3, :3].T
    hit = np.asarray(cam.origin) + img.depth[..., None] * dirs
    inside = img.alpha == 1.0
    n_true = analytic_normals(scene, hit[inside])
    n_img = unit(img.normal[inside]) @ cam.world_from_camera[:3, :3].T
    angle = np.degrees(np.arccos(np.clip((n_true * n_img).sum(-1), -1, 1)))
    l = -np.asarray(scene.lights[0].direction)
    expected = 0.8 / math.pi * 2.0 * np.maximum(n_true @ l, 0.0)
    lit = expected > 0.05
    err = np.abs(img.total[inside][:, 0] - expected)
    if use_normal_matrix:
        assert angle.max() < 0.2, f"normal off by {angle.max():.3f}°"
        assert err[lit].max() < 0.005 * expected.max()
    else:
        assert angle.max() > 20.0
        assert err[lit].max() > 0.2 * expected.max()


def test_faceted_mesh_shades_flat_in_every_frequency(mi):
    """A cube has no vertex normals: each corner carries its face's normal, so under a directional
    light (l constant) a diffuse cube looks the same flat, Gouraud or Phong shaded."""
    d = ellipsoid_scene(resolution=(40, 40))
    d["objects"] = [{"name": "box", "shape": "cube", "material": "m",
                     "transform": {"translate": TRANSLATE, "rotate": ROTATE, "scale": 0.6}}]
    scene = load(d)
    vb = VertexBuffer.from_scene(scene)
    assert vb.vertex_count == 3 * vb.face_count
    np.testing.assert_allclose(vb.normals, np.repeat(vb.face_normals, 3, axis=0), atol=1e-12)
    r = LocalRenderer(scene, mi=mi)
    flat, gouraud, phong = (r.render(shading=s).total for s in ("flat", "gouraud", "phong"))
    assert phong.max() > 0.1
    # one normal per face in every frequency: float32 rounding only (Phong renormalises the interpolated normal):
    # the cosine's K_DOT·ε per evaluation (tests/local/test_scalar.py), twice, of the largest value
    eps = float(np.finfo(np.float32).eps)
    np.testing.assert_allclose(gouraud, flat, rtol=0, atol=2 * 10.0 * eps * float(flat.max()))
    np.testing.assert_allclose(phong, flat, rtol=0, atol=2 * 10.0 * eps * float(flat.max()))
