"""The vertex stage: object → world → camera transforms and the normal matrix.

Every object's object-space mesh is carried to camera space by its
model-view matrix ``camera_from_object = camera_from_world · world_from_object``;
vertex normals by that matrix's normal matrix (M⁻¹)ᵀ (docs/design.md §2: a
non-uniform scale must keep normals perpendicular to the surface). All objects
end up in one :class:`VertexBuffer` with global vertex and face indices, the
face order of the scene's objects kept (faces of object i follow those of
object i − 1), so that a face index from the ray caster indexes it directly.

A mesh without vertex normals (faceted) gets its corners split: each corner
becomes a vertex of its own carrying the face normal, as a faceted mesh is
drawn with a real-time API. Its Gouraud and Phong shading are then flat.

Texture coordinates ride along unchanged (a vertex attribute no transform
touches) when some material of the scene is textured (docs/design.md §8).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import geometry
from ..scene import Scene
from .cameras import camera_from_world


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


@dataclass(frozen=True, eq=False)
class VertexBuffer:
    """Every object of a scene in camera space, indexed globally.

    Attributes
    ----------
    positions : ndarray, (V, 3) float64
        Vertex positions, camera space [m].
    normals : ndarray, (V, 3) float64
        Unit vertex normals, camera space (the face normal on the split
        corners of faceted meshes).
    faces : ndarray, (F, 3) int64
        Vertex indices of each triangle (counter-clockwise around the
        outward normal), into ``positions``.
    face_normals : ndarray, (F, 3) float64
        Unit face normals (v₂ − v₁) × (v₃ − v₁), camera space.
    face_centroids : ndarray, (F, 3) float64
        Triangle centroids, camera space [m].
    face_object : ndarray, (F,) int32
        Index into ``scene.objects`` of each face.
    vertex_object : ndarray, (V,) int32
        Index into ``scene.objects`` of each vertex.
    face_offsets : ndarray, (O + 1,) int64
        Faces of object i are ``face_offsets[i]:face_offsets[i + 1]``.
    uvs : ndarray, (V, 2) float64, or None
        Texture coordinates per vertex (0 for a mesh without them), when
        some material of the scene is textured; else None.
    """

    positions: np.ndarray
    normals: np.ndarray
    faces: np.ndarray
    face_normals: np.ndarray
    face_centroids: np.ndarray
    face_object: np.ndarray
    vertex_object: np.ndarray
    face_offsets: np.ndarray
    uvs: np.ndarray | None = None

    @property
    def vertex_count(self) -> int:
        return int(self.positions.shape[0])

    @property
    def face_count(self) -> int:
        return int(self.faces.shape[0])

    @classmethod
    def from_scene(cls, scene: Scene, *,
                   normal_matrix: Callable[[np.ndarray], np.ndarray] = geometry.normal_matrix) -> VertexBuffer:
        """Run the vertex stage on every object of ``scene``.

        Parameters
        ----------
        scene : Scene
        normal_matrix : callable
            Maps a 4×4 model-view matrix to the 3×3 matrix applied to
            normals; (M⁻¹)ᵀ by default. Only tests pass anything else (to
            show what the upper 3×3 block of M itself would do).
        """
        cam_from_world = camera_from_world(scene.camera)
        # (the empty arrays first: a scene without objects, only the sky, has no vertices at all)
        positions, normals = [np.zeros((0, 3))], [np.zeros((0, 3))]
        faces, f_obj, v_obj = [np.zeros((0, 3), np.int64)], [np.zeros(0, np.int32)], [np.zeros(0, np.int32)]
        textured = any(scene.material_of(o).is_textured for o in scene.objects)
        uvs = [np.zeros((0, 2))]
        offsets = [0]
        v_base = 0
        for i, obj in enumerate(scene.objects):
            m = cam_from_world @ obj.world_from_object  # model-view: object → camera space
            mesh = obj.mesh
            p = mesh.positions @ m[:3, :3].T + m[:3, 3]  # camera space
            f = mesh.faces
            uv = mesh.uvs if mesh.uvs is not None else np.zeros((mesh.vertex_count, 2))
            if mesh.normals is not None:
                n = _unit(mesh.normals @ np.asarray(normal_matrix(m), dtype=np.float64).T)
            else:  # faceted: one vertex per corner, carrying the face normal
                tri = p[f]
                fn = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))
                p = tri.reshape(-1, 3)
                n = np.repeat(fn, 3, axis=0)
                uv = uv[f].reshape(-1, 2)
                f = np.arange(3 * mesh.face_count, dtype=np.int64).reshape(-1, 3)
            if textured:
                uvs.append(uv)
            positions.append(p)
            normals.append(n)
            faces.append(f + v_base)
            f_obj.append(np.full(f.shape[0], i, dtype=np.int32))
            v_obj.append(np.full(p.shape[0], i, dtype=np.int32))
            v_base += p.shape[0]
            offsets.append(offsets[-1] + f.shape[0])
        all_positions = np.concatenate(positions)
        all_faces = np.concatenate(faces)
        tri = all_positions[all_faces]
        face_normals = _unit(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]))  # the lecture's (v2−v1)×(v3−v1)
        return cls(
            positions=all_positions,
            normals=np.concatenate(normals),
            faces=all_faces,
            face_normals=face_normals,
            face_centroids=tri.mean(axis=1),
            face_object=np.concatenate(f_obj),
            vertex_object=np.concatenate(v_obj),
            face_offsets=np.asarray(offsets, dtype=np.int64),
            uvs=np.concatenate(uvs) if textured else None,
        )
