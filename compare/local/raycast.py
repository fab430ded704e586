"""Primary visibility and shadow rays through Mitsuba's own acceleration structure.

The local renderer does not rasterise: it asks Mitsuba which triangle each
camera sample sees, with the same world-space float32 triangles that
:mod:`compare.bridge` gives the reference and the very rays of the scene's
Mitsuba sensor (:func:`compare.local.cameras.sensor_rays`). Coverage and the
depth test are therefore Mitsuba's by construction, down to rays that hit a
shared edge exactly (Embree may let such a ray through the mesh: both
renderers then see the same far surface). Everything a rasteriser does after
that (perspective-correct barycentrics, interpolation, shading) is the local
renderer's own.

All objects are merged into one Mitsuba mesh, face order kept, so that the
primitive index of a hit is the global face index of
:class:`~compare.local.vertices.VertexBuffer`.
"""

from __future__ import annotations

import numpy as np

from .. import bridge
from ..scene import Scene
from .cameras import sensor_rays

#: Face index of a sample that sees no surface.
NO_FACE = 0xFFFFFFFF


class Raycaster:
    """Mitsuba's BVH over the scene's world-space triangles.

    Parameters
    ----------
    scene : Scene
    mi : module
        ``mitsuba`` with a JIT (LLVM or CUDA) variant set.

    Attributes
    ----------
    mi_scene : mitsuba.Scene
        A scene holding one mesh: every object's world-space triangles.
    sensor : mitsuba.Sensor
        The scene camera as Mitsuba's ``perspective`` sensor.
    face_offsets : ndarray, (O + 1,) int64
        Faces of object i are ``face_offsets[i]:face_offsets[i + 1]``.
    """

    def __init__(self, scene: Scene, mi):
        import drjit as dr

        self.mi = mi
        positions, faces, offsets = [], [], [0]
        base = 0
        for obj in scene.objects:
            world = obj.world_mesh()  # float64 world space, as compare.bridge computes it
            positions.append(world.positions)
            faces.append(world.faces + base)
            base += world.vertex_count
            offsets.append(offsets[-1] + world.face_count)
        p = np.concatenate(positions).astype(np.float32)  # float32, as Mitsuba stores them
        f = np.concatenate(faces).astype(np.uint32)
        mesh = mi.Mesh("lightgap-local-visibility", p.shape[0], f.shape[0])
        params = mi.traverse(mesh)
        params["vertex_positions"] = dr.ravel(mi.Point3f(np.ascontiguousarray(p.T)))
        params["faces"] = mi.UInt32(np.ascontiguousarray(f.reshape(-1)))
        params.update()
        self.mi_scene = mi.load_dict({"type": "scene", "geometry": mesh}, optimize=False)
        self.sensor = mi.load_dict(bridge.sensor_dict(scene, mi))
        self.camera = scene.camera
        self.face_offsets = np.asarray(offsets, dtype=np.int64)

    def rays(self, spp: int, index=None):
        """World-space sensor rays of samples and their camera-space directions (unevaluated).

        See :func:`~compare.local.cameras.sensor_rays`; ``index`` selects the
        samples (all H·W·spp by default).
        """
        return sensor_rays(self.mi, self.sensor, self.camera, spp, index)

    def first_face_of(self, ray, active=True):
        """Global face index of the first hit of world-space rays, :data:`NO_FACE` if none."""
        import drjit as dr

        pi = self.mi_scene.ray_intersect_preliminary(ray, coherent=True, active=active)
        return dr.select(pi.is_valid() & active, pi.prim_index, NO_FACE)

    def first_face(self, origin, direction, maxt, active):
        """Global face index of the first hit on a world-space segment ``origin + t·direction``, 0 < t < maxt."""
        return self.first_face_of(self.mi.Ray3f(origin, direction, maxt, 0.0, []), active)

    def occluded(self, origin, direction, maxt, active):
        """Whether anything lies on the world-space segment ``origin + t·direction``, 0 < t < maxt."""
        return self.mi_scene.ray_test(self.mi.Ray3f(origin, direction, maxt, 0.0, []), active)
