"""Primary visibility and shadow rays through Mitsuba's own acceleration structure.

The local renderer does not rasterise: it asks Mitsuba which triangle each
camera sample sees, with the same world-space float32 triangles that
:mod:`compare.mitsuba.bridge` gives the reference and the very rays of the scene's
Mitsuba sensor (:func:`compare.local.cameras.sensor_rays`). Coverage and the
depth test are therefore Mitsuba's by construction, down to rays that hit a
shared edge exactly (Embree may let such a ray through the mesh: both
renderers then see the same far surface). Everything a rasteriser does after
that (perspective-correct barycentrics, interpolation, shading) is the local
renderer's own.

All objects are merged into one Mitsuba mesh, face order kept, so that the
primitive index of a hit is the global face index of
:class:`~compare.local.vertices.VertexBuffer`.

Two ray casters share that scene and one interface for shadow rays
(``occluded``, ``first_face``):

==========================  ================================================
:class:`Raycaster`          JIT variants: Dr.Jit arrays of rays, traced into
                            the frame's kernel
:class:`ScalarRaycaster`    scalar variants: NumPy arrays in and out, one
                            Mitsuba call per ray (a scalar variant takes one
                            ray at a time: ~0.5 µs a call from Python)
==========================  ================================================
"""

from __future__ import annotations

from collections.abc import Iterator
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from ..mitsuba import bridge
from ..mitsuba.meshes import upload_mesh
from ..scene import Scene
from .cameras import Samples, camera_directions, film_samples, sensor_rays

#: Face index of a sample that sees no surface.
NO_FACE = 0xFFFFFFFF


def _visibility_scene(scene: Scene, mi: ModuleType) -> tuple[Any, Any, np.ndarray]:
    """Mitsuba's scene of one mesh (every object's world-space triangles), the sensor, the face offsets."""
    positions, faces, offsets = [], [], [0]
    base = 0
    for obj in scene.objects:
        world = obj.world_mesh()  # float64 world space, as compare.mitsuba.bridge computes it
        positions.append(world.positions)
        faces.append(world.faces + base)
        base += world.vertex_count
        offsets.append(offsets[-1] + world.face_count)
    # float32 and uint32 in Mitsuba, through the same upload as the reference's meshes
    mesh = upload_mesh(mi, "lightgap-local-visibility", np.concatenate(positions), np.concatenate(faces))
    mi_scene = mi.load_dict({"type": "scene", "geometry": mesh}, optimize=False)
    sensor = mi.load_dict(bridge.sensor_dict(scene, mi))
    return mi_scene, sensor, np.asarray(offsets, dtype=np.int64)


class Raycaster:
    """Mitsuba's BVH over the scene's world-space triangles, for a JIT variant (Dr.Jit arrays of rays).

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

    def __init__(self, scene: Scene, mi: ModuleType) -> None:
        self.mi = mi
        self.mi_scene, self.sensor, self.face_offsets = _visibility_scene(scene, mi)
        self.camera = scene.camera

    def rays(self, samples: Samples, index: Any = None) -> tuple[Any, Any]:
        """World-space sensor rays of samples and their camera-space directions (unevaluated).

        See :func:`~compare.local.cameras.sensor_rays`; ``index`` selects the
        samples (all H·W·spp by default).
        """
        return sensor_rays(self.mi, self.sensor, self.camera, samples, index)

    def first_face_of(self, ray: Any, active: Any = True) -> Any:
        """Global face index of the first hit of world-space rays, :data:`NO_FACE` if none."""
        import drjit as dr

        pi = self.mi_scene.ray_intersect_preliminary(ray, coherent=True, active=active)
        return dr.select(pi.is_valid() & active, pi.prim_index, NO_FACE)

    def _segment(self, origin: Any, direction: Any, maxt: Any) -> Any:
        mi = self.mi
        return mi.Ray3f(mi.Ray3f(origin, mi.Vector3f(direction)), mi.Float(maxt))  # any variant's wavelengths

    def first_face(self, origin: Any, direction: Any, maxt: Any, active: Any) -> Any:
        """Global face index of the first hit on a world-space segment ``origin + t·direction``, 0 < t < maxt."""
        return self.first_face_of(self._segment(origin, direction, maxt), active)

    def occluded(self, origin: Any, direction: Any, maxt: Any, active: Any) -> Any:
        """Whether anything lies on the world-space segment ``origin + t·direction``, 0 < t < maxt."""
        return self.mi_scene.ray_test(self._segment(origin, direction, maxt), active)


class ScalarRaycaster:
    """The same BVH and sensor in a scalar variant: NumPy arrays in, one Mitsuba call per ray.

    Vectors are (3, N) float32 arrays (a constant one (3, 1)), as
    :class:`compare.local.arrays.NumPy` lays them out; only the lanes where
    ``active`` is True cast a ray.

    Parameters
    ----------
    scene : Scene
    mi : module
        ``mitsuba`` with a scalar variant set (its types are looked up once, here).
    """

    def __init__(self, scene: Scene, mi: ModuleType) -> None:
        self.mi_scene, self.sensor, self.face_offsets = _visibility_scene(scene, mi)
        self.camera = scene.camera
        self._Ray3f, self._Point3f, self._Vector3f, self._Point2f = mi.Ray3f, mi.Point3f, mi.Vector3f, mi.Point2f
        # the variant's default wavelengths (none in RGB variants), for the rays built here
        self._wavelengths = mi.Ray3f(mi.Point3f(0.0, 0.0, 0.0), mi.Vector3f(0.0, 0.0, 1.0)).wavelengths

    def primary(self, spp: int) -> tuple[np.ndarray, np.ndarray]:
        """Cast the sensor ray of every sample: the face each sees and the rays' camera-space directions.

        The rays are Mitsuba's own (its sensor's ``sample_ray`` at
        :func:`~compare.local.cameras.film_samples`), as in a JIT variant.

        Returns
        -------
        face : ndarray, (H·W·spp,) uint32
            Global face index of the first hit, :data:`NO_FACE` if none.
        d_cam : ndarray, (3, H·W·spp) float32
            Unit direction of each ray, camera space.
        """
        from .arrays import NumPy

        xp = NumPy()
        x, y = film_samples(xp, self.camera, spp)
        sample_ray, intersect = self.sensor.sample_ray, self.mi_scene.ray_intersect_preliminary
        point2, aperture = self._Point2f, self._Point2f(0.5, 0.5)
        face: list[int] = []
        d: list[float] = []
        for xi, yi in zip(x.tolist(), y.tolist(), strict=True):
            ray, _ = sample_ray(0.0, 0.0, point2(xi, yi), aperture)
            pi = intersect(ray, True)  # coherent
            face.append(pi.prim_index if pi.is_valid() else NO_FACE)
            d.extend(ray.d)
        d_world = np.asarray(d, dtype=np.float32).reshape(-1, 3)  # world space
        return np.asarray(face, dtype=np.uint32), camera_directions(xp, self.camera, np.ascontiguousarray(d_world.T))

    def _segments(self, origin: np.ndarray, direction: np.ndarray, maxt: npt.ArrayLike,
                  active: np.ndarray) -> tuple[np.ndarray, int, Iterator[Any]]:
        idx = np.flatnonzero(active)
        n = idx.shape[0]
        o = np.broadcast_to(origin, (3, np.shape(active)[0]))[:, idx]
        d = np.broadcast_to(direction, (3, np.shape(active)[0]))[:, idx]
        t = np.broadcast_to(np.asarray(maxt, dtype=np.float32), np.shape(active))[idx]
        ray, p3, v3, wl = self._Ray3f, self._Point3f, self._Vector3f, self._wavelengths
        rays = (ray(p3(ox, oy, oz), v3(dx, dy, dz), ti, 0.0, wl)
                for ox, oy, oz, dx, dy, dz, ti in zip(*o.tolist(), *d.tolist(), t.tolist(), strict=True))
        return idx, n, rays

    def first_face(self, origin: np.ndarray, direction: np.ndarray, maxt: npt.ArrayLike,
                   active: np.ndarray) -> np.ndarray:
        """Global face index of the first hit on each segment ``origin + t·direction``, 0 < t < maxt (uint32)."""
        idx, n, rays = self._segments(origin, direction, maxt, active)
        intersect = self.mi_scene.ray_intersect_preliminary
        out = np.full(np.shape(active)[0], NO_FACE, dtype=np.uint32)
        hits = np.fromiter(((pi.prim_index if pi.is_valid() else NO_FACE) for pi in map(intersect, rays)),
                           dtype=np.uint32, count=n)
        out[idx] = hits
        return out

    def occluded(self, origin: np.ndarray, direction: np.ndarray, maxt: npt.ArrayLike,
                 active: np.ndarray) -> np.ndarray:
        """Whether anything lies on each segment ``origin + t·direction``, 0 < t < maxt (bool, False where inactive)."""
        idx, n, rays = self._segments(origin, direction, maxt, active)
        out = np.zeros(np.shape(active)[0], dtype=bool)
        out[idx] = np.fromiter(map(self.mi_scene.ray_test, rays), dtype=bool, count=n)
        return out
