"""A node hierarchy's transforms: the world-space triangles and normals are the matrices composed by hand.

The hierarchy has a rotated, translated, non-uniformly scaled root, a child given by a column-major matrix and a
grandchild with translation, rotation and scale; the mesh hangs on the grandchild. By hand: world = M_root ·
M_child · M_grandchild, each TRS as T·R·S with R from Rodrigues' formula (compare.geometry.rotation, not the
importer's quaternion code), positions p ↦ world·p, normals n ↦ normalize((W⁻¹)ᵀ n), W the upper 3×3 block.
Under a non-uniform scale the normal matrix is what keeps normals perpendicular to the surface: W·n is not.
"""

from __future__ import annotations

import numpy as np

from compare import geometry
from compare.scene import load_scene
from compare.scene.gltf.builder import GltfBuilder

from .helpers import QUAD, QUAD_FACES, UP, quaternion, write


def _trs(t, axis, degrees, s):
    return geometry.translation(t) @ geometry.rotation(axis, degrees) @ geometry.scaling(s)


def test_a_hierarchy_with_rotation_translation_and_non_uniform_scale_composes_by_hand(tmp_path):
    b = GltfBuilder()
    root_m = _trs([1.0, 2.0, -0.5], [0, 0, 1], 30.0, [2.0, 0.5, 1.0])
    child_m = _trs([0.0, 1.0, 0.0], [1, 1, 0], 45.0, [1.0, 1.0, 1.0])
    grand_m = _trs([0.2, 0.0, 0.3], [0, 1, 0], -60.0, [1.0, 3.0, 0.7])
    root = b.node(name="root", translation=[1.0, 2.0, -0.5], rotation=quaternion([0, 0, 1], 30.0),
                  scale=[2.0, 0.5, 1.0])
    child = b.node(parent=root, name="child", matrix=child_m.T.reshape(-1).tolist())  # glTF: column-major
    tilted = QUAD.copy()
    tilted[:, 1] = 0.3 * tilted[:, 0]  # a plane y = 0.3 x: its normal is not an axis
    normal = np.array([-0.3, 1.0, 0.0]) / np.hypot(0.3, 1.0)
    m = b.mesh(tilted, QUAD_FACES, normals=np.tile(normal.astype(np.float32), (4, 1)))
    b.node(parent=child, name="grandchild", mesh=m, translation=[0.2, 0.0, 0.3],
           rotation=quaternion([0, 1, 0], -60.0), scale=[1.0, 3.0, 0.7])
    b.node(camera=b.camera(0.8), translation=[0, 0, 12])
    scene = load_scene(write(b, tmp_path))
    world = root_m @ child_m @ grand_m
    mesh = scene.objects[0].world_mesh()
    by_hand = tilted.astype(np.float64) @ world[:3, :3].T + world[:3, 3]
    assert np.allclose(mesh.positions, by_hand, rtol=0, atol=1e-12 * np.abs(by_hand).max())
    n = np.linalg.inv(world[:3, :3]).T @ np.asarray(normal.astype(np.float32), dtype=np.float64)
    n /= np.linalg.norm(n)
    assert np.allclose(mesh.normals, n, rtol=0, atol=1e-12)
    # the normals stay perpendicular to the world-space triangle (to the float32 rounding of the file's
    # positions and normal, a few ε times the world matrix's condition), the matrix itself would tilt them
    edges = mesh.positions[QUAD_FACES[0, 1:]] - mesh.positions[QUAD_FACES[0, 0]]
    eps32 = float(np.finfo(np.float32).eps)
    assert np.abs(edges @ n).max() <= 4 * eps32 * np.linalg.cond(world[:3, :3]) * np.abs(edges).max()
    wrong = world[:3, :3] @ normal
    assert np.abs(edges @ (wrong / np.linalg.norm(wrong))).max() > 0.1


def test_a_mirroring_node_keeps_faces_outward(tmp_path):
    """A negative scale reverses the winding (glTF: front faces clockwise): the face normal still faces out."""
    b = GltfBuilder()
    m = b.mesh(QUAD, QUAD_FACES, normals=UP)
    b.node(mesh=m, scale=[1.0, -1.0, 1.0])
    b.node(camera=b.camera(0.8), translation=[0, 0, 5])
    obj = load_scene(write(b, tmp_path)).objects[0]
    face_n = obj.world_mesh().face_normals()
    assert np.allclose(face_n, [[0, -1, 0]] * 2) and np.allclose(obj.world_mesh().normals, [[0, -1, 0]] * 4)
