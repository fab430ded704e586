"""The one mesh upload (compare.mitsuba.meshes): what it stores, and that both renderers see the same triangles."""

from __future__ import annotations

import numpy as np

from compare.local.raycast import _visibility_scene
from compare.mitsuba import bridge
from compare.mitsuba.meshes import upload_mesh
from compare.scene import scene_from_dict


def _two_objects() -> dict:
    return {
        "name": "two",
        "camera": {"origin": [0.0, 0.0, 5.0], "target": [0.0, 0.0, 0.0], "fov": 40.0, "resolution": [8, 6]},
        "materials": {"m": {"k_diffuse": 0.5}},
        "objects": [
            {"name": "quad", "shape": "rectangle", "material": "m",
             "transform": {"scale": [2.0, 0.5, 1.0], "rotate": {"axis": [0, 0, 1], "angle": 30},
                           "translate": [0.1, 0.2, 0.3]}},
            {"name": "ball", "shape": "sphere", "material": "m", "smooth": True, "segments": 12, "rings": 6,
             "transform": {"translate": [0.0, 0.0, 1.0], "scale": 0.2}},
        ],
        "lights": [{"type": "point", "position": [0.0, 0.0, 2.0], "intensity": 1.0}],
    }


def test_upload_stores_float32_positions_uint32_faces_and_normals(mi):
    rng = np.random.default_rng(1)
    positions = rng.normal(size=(5, 3))  # float64, rounded to float32 by the upload
    faces = np.array([[0, 1, 2], [2, 3, 4]], dtype=np.int64)
    normals = rng.normal(size=(5, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    mesh = upload_mesh(mi, "m", positions, faces, normals=normals)
    params = mi.traverse(mesh)
    assert 'name = "m"' in str(mesh) and mesh.vertex_count() == 5 and mesh.face_count() == 2
    np.testing.assert_array_equal(np.asarray(params["vertex_positions"]).reshape(-1, 3), positions.astype(np.float32))
    np.testing.assert_array_equal(np.asarray(params["faces"]).reshape(-1, 3), faces.astype(np.uint32))
    np.testing.assert_array_equal(np.asarray(params["vertex_normals"]).reshape(-1, 3), normals.astype(np.float32))
    assert mesh.has_vertex_normals()
    assert not upload_mesh(mi, "flat", positions, faces).has_vertex_normals()


def test_reference_and_local_visibility_see_the_same_triangles(mi):
    """The reference's per-object meshes, concatenated, are the local renderer's visibility mesh, bit for bit."""
    scene = scene_from_dict(_two_objects())
    ms = bridge.load(scene, mi)
    shapes = {s.id(): s for s in ms.shapes()}
    reference = [np.asarray(mi.traverse(shapes[o.name])["vertex_positions"]).reshape(-1, 3) for o in scene.objects]
    vis_scene, _, offsets = _visibility_scene(scene, mi)
    (merged,) = vis_scene.shapes()
    local = np.asarray(mi.traverse(merged)["vertex_positions"]).reshape(-1, 3)
    np.testing.assert_array_equal(local, np.concatenate(reference))
    assert offsets.tolist() == [0, *np.cumsum([o.mesh.face_count for o in scene.objects]).tolist()]
