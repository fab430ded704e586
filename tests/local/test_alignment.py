"""Primary visibility and pixel footprint: the local buffers against Mitsuba's ``aov`` integrator.

Both renderers see the same scene through the same samples: Mitsuba's
``stratified`` sampler without jitter puts its k² samples per pixel at the
centres of the strata the local renderer uses (``cameras.matching_sampler``).
"""

from __future__ import annotations

import numpy as np
import pytest

from compare.local import LocalRenderer
from compare.local.cameras import directions_from_film, film_positions, stratum_offsets

from .helpers import load, mitsuba_render


def three_objects(resolution=(56, 40), fov_axis="x", near_clip=0.01, spp=4) -> dict:
    """A sphere in front of a tilted cube, on a floor, seen from an oblique camera."""
    return {
        "name": "three",
        "camera": {"origin": [1.5, 2.2, 6.0], "target": [0.0, 0.6, 0.0], "up": [0.0, 1.0, 0.0], "fov": 38.0,
                   "fov_axis": fov_axis, "resolution": list(resolution), "near_clip": near_clip},
        "materials": {"a": {"k_diffuse": 0.7}, "b": {"k_diffuse": 0.5, "color_diffuse": [0.2, 0.8, 0.3]}},
        "objects": [
            {"name": "ball", "shape": "sphere", "material": "a", "segments": 40, "rings": 20,
             "transform": {"translate": [0.6, 0.8, 1.2], "scale": 0.8}},
            {"name": "box", "shape": "cube", "material": "b",
             "transform": {"translate": [-1.0, 0.7, -0.8], "rotate": [{"axis": [0.3, 1.0, 0.2], "angle": 35.0}],
                           "scale": [0.7, 0.7, 0.9]}},
            {"name": "floor", "shape": "rectangle", "material": "a",
             "transform": {"rotate": [{"axis": [1.0, 0.0, 0.0], "angle": -90.0}], "scale": 4.0}},
        ],
        "lights": [{"type": "point", "position": [2.0, 5.0, 3.0], "intensity": 30.0}],
        "render": {"local_spp": spp},
    }


def mitsuba_object_ids(scene, mi, spp):
    """Mitsuba's object ids (0 background, i + 1 object i) at one sample per pixel.

    JIT variants: the ``shape_index`` AOV (the shape's registry id). Scalar variants, where that
    AOV holds no usable id: the reference scene's own sensor ray through each pixel centre (the
    integrator's ray, see ``test_scalar.test_scalar_rays_are_mitsubas_own``), and the name of the
    shape it hits.
    """
    import drjit as dr

    from compare.mitsuba import bridge
    from compare.local.cameras import matching_sampler

    d = bridge.to_mitsuba_dict(scene, mi, integrator={"type": "aov", "aovs": "si:shape_index"}, spp=spp)
    d["sensor"]["sampler"] = matching_sampler(spp)
    ms = mi.load_dict(d, optimize=False)
    if mi.variant().startswith("scalar_"):
        from compare.local.arrays import NumPy
        from compare.local.cameras import film_samples

        assert spp == 1
        x, y = film_samples(NumPy(), scene.camera, 1)
        sensor = ms.sensors()[0]
        ids = []
        for xi, yi in zip(x.tolist(), y.tolist()):
            ray, _ = sensor.sample_ray(0.0, 0.0, mi.Point2f(xi, yi), mi.Point2f(0.5, 0.5))
            si = ms.ray_intersect(ray)
            ids.append(scene.object_index(si.shape.id()) + 1 if si.is_valid() else 0)
        return np.asarray(ids, dtype=np.int32).reshape(scene.camera.height, scene.camera.width)
    index = np.asarray(mi.render(ms, spp=spp))[..., 0]
    ids = np.zeros(index.shape, dtype=np.int32)
    for shape in ms.shapes():  # the AOV holds the shape's registry id, keyed here by the object's name
        reg = int(dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0])
        ids[index == reg] = scene.object_index(shape.id()) + 1
    return ids


@pytest.mark.parametrize("fov_axis,resolution", [("x", (56, 40)), ("y", (37, 50))])
def test_object_id_matches_mitsuba_shape_index(mi, fov_axis, resolution):
    """One sample per pixel: the object each pixel sees is Mitsuba's, for ≥ 99.5 % of the pixels."""
    scene = load(three_objects(resolution=resolution, fov_axis=fov_axis, spp=1))
    local = LocalRenderer(scene, mi=mi).render()
    ref = mitsuba_object_ids(scene, mi, 1)
    assert set(np.unique(ref)) == {0, 1, 2, 3}
    agree = (local.object_id == ref).mean()
    assert agree >= 0.995, f"only {agree:.4%} of the pixels see the same object"


def _near_plane_offset(scene, spp):
    """Per pixel, the mean over its samples of near_clip/d_z: Mitsuba's depth starts on the near plane."""
    d = directions_from_film(scene.camera, film_positions(scene.camera, spp))
    return (scene.camera.near_clip / d[..., 2]).mean(-1)


@pytest.mark.parametrize("near_clip", [0.01, 0.5])
def test_depth_matches_mitsuba_on_interior_pixels(mi, near_clip):
    """Box-filtered depth over 4 samples per pixel: within 1e-4 relative of Mitsuba's ``depth`` AOV
    (plus the near-plane offset) wherever all of a pixel's samples see the same object."""
    spp = 4
    scene = load(three_objects(near_clip=near_clip, spp=spp))
    r = LocalRenderer(scene, mi=mi)
    local = r.render()
    aov = mitsuba_render(scene, mi, {"type": "aov", "aovs": "dd.y:depth"}, spp=spp)[..., 0]
    faces = r.faces_seen()
    obj = np.where(faces >= 0, r.vertices.face_object[np.maximum(faces, 0)], -1)
    interior = np.all(obj == obj[..., :1], axis=-1) & (obj[..., 0] >= 0)
    assert interior.mean() > 0.5
    expected = aov + _near_plane_offset(scene, spp)
    rel = np.abs(local.depth - expected) / expected
    assert rel[interior].max() <= 1e-4, f"worst relative depth error {rel[interior].max():.3g}"
    assert np.all(local.depth[~np.any(faces >= 0, axis=-1)] == 0.0)


def test_normals_match_mitsuba_shading_normals(mi):
    """The camera-space normal buffer is Mitsuba's ``sh_normal`` AOV rotated into camera space."""
    spp = 4
    scene = load(three_objects(spp=spp))
    local = LocalRenderer(scene, mi=mi).render()
    nn = mitsuba_render(scene, mi, {"type": "aov", "aovs": "nn:sh_normal"}, spp=spp)[..., :3]
    rot = scene.camera.world_from_camera[:3, :3]
    expected = nn @ rot  # world → camera: Rᵀ·n, written for row vectors
    assert np.abs(local.normal - expected).max() <= 2e-4


def test_sample_grid_is_stratum_centres():
    """k × k strata, one sample at each centre, for every perfect square."""
    for k in (1, 2, 3, 4):
        off = stratum_offsets(k * k)
        grid = {(round(x * k - 0.5, 9), round(y * k - 0.5, 9)) for x, y in off}
        assert grid == {(float(i), float(j)) for i in range(k) for j in range(k)}


def test_rays_follow_the_design_camera_formula(mi):
    """The rays the renderer takes from Mitsuba's sensor are docs/design.md's camera formula (§2) (to 1e-6)."""
    for fov_axis, res in (("x", (31, 17)), ("y", (20, 33))):
        scene = load(three_objects(resolution=res, fov_axis=fov_axis, spp=4))
        r = LocalRenderer(scene, mi=mi)
        if r.xp.jit:
            _, d_cam = r.raycaster.rays(4)
            got = np.stack([d_cam.x.numpy(), d_cam.y.numpy(), d_cam.z.numpy()], -1)
        else:  # a scalar variant casts them one by one
            got = r.raycaster.primary(4)[1].T
        got = got.reshape(res[1], res[0], 4, 3)
        expected = directions_from_film(scene.camera, film_positions(scene.camera, 4))
        assert np.abs(got - expected).max() < 1e-6


def test_primary_rays_are_mitsubas_own(mi):
    """At one sample per pixel the renderer's rays are the reference's bit for bit: cast into the
    reference's own scene (compare.mitsuba.bridge), they hit at exactly Mitsuba's ``depth`` AOV distances.
    (JIT variants; ``test_scalar.test_scalar_rays_are_mitsubas_own`` checks the scalar ones.)"""
    if not mi.variant().startswith(("llvm_", "cuda_")):
        pytest.skip("the rays of a scalar variant are checked by test_scalar")
    import drjit as dr

    from compare.mitsuba import bridge

    scene = load(three_objects(spp=1))
    r = LocalRenderer(scene, mi=mi)
    ray, _ = r.raycaster.rays(1)
    ms = bridge.load(scene, mi, integrator={"type": "aov", "aovs": "dd.y:depth"}, spp=1)
    pi = ms.ray_intersect_preliminary(ray)
    t = dr.select(pi.is_valid(), pi.t, 0.0).numpy().reshape(scene.camera.height, scene.camera.width)
    aov = mitsuba_render(scene, mi, {"type": "aov", "aovs": "dd.y:depth"}, spp=1)[..., 0]
    np.testing.assert_array_equal(t, aov.astype(np.float32))
