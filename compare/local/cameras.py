"""The camera stage: Mitsuba's perspective sensor, its sub-pixel samples and the camera frame.

Camera space is the frame of Mitsuba's ``look_at`` sensor: the eye at the
origin, +z along the view direction, +y up, +x to the *left* (columns of
:attr:`compare.scene.Camera.world_from_camera`). The lecture's OpenGL eye
space (+x right, looking down −z) differs from it by a rotation of 180° about
y, which no lighting computation can tell apart.

Film coordinates are in pixels: x ∈ [0, W] to the right, y ∈ [0, H] down,
pixel (i, j) covering [i, i+1] × [j, j+1]. A pixel's ``spp = k²`` samples
are the centres of a k × k grid of strata, the positions of Mitsuba's
``stratified`` sampler with ``jitter = False`` (:func:`matching_sampler`):
with a box filter, both renderers then integrate each pixel over the same
points.

For film position (x, y), with a = W/H and t_x = ``tan_half_fov_x``, the
camera-space direction is (docs/design.md §2)

    d_cam = normalize((1 − 2x/W)·t_x, (1 − 2y/H)·t_x/a, 1),

and the ray starts on the near plane like Mitsuba's: o = eye + d·near/d_z,
with maximum distance (far − near)/d_z. The renderer takes its rays from
Mitsuba's sensor itself (:func:`sensor_rays`; one by one in a scalar variant,
:class:`compare.local.raycast.ScalarRaycaster`), with the reference's own
float32 arithmetic: a ray that hits a triangle edge exactly then takes the
same side in both renderers. (Mitsuba's scalar and LLVM sensors round the
last bit of a direction differently: each variant's local renderer agrees
with that variant's reference.) :func:`directions_from_film` is the same
formula in float64, for tests.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

import numpy as np

from ..mitsuba.samples import PassSamples, pass_positions
from ..scene import Camera
from .arrays import Array, Namespace
from .options import check_spp


def camera_from_world(camera: Camera) -> np.ndarray:
    """4×4 world → camera matrix, the inverse of the rigid ``world_from_camera``."""
    m = camera.world_from_camera
    r, t = m[:3, :3], m[:3, 3]
    out = np.eye(4)
    out[:3, :3] = r.T
    out[:3, 3] = -r.T @ t
    return out


def stratum_offsets(spp: int) -> np.ndarray:
    """Sub-pixel sample offsets in [0, 1)², shape (spp, 2): the centres of a k × k grid.

    Sample s lies in column ``s % k`` and row ``s // k`` of the grid.
    """
    k = math.isqrt(check_spp(spp))
    s = np.arange(spp)
    return np.stack([(s % k + 0.5) / k, (s // k + 0.5) / k], -1)


def film_positions(camera: Camera, spp: int) -> np.ndarray:
    """Film positions (pixels) of every sample, shape (H, W, spp, 2), (x, y) last."""
    off = stratum_offsets(spp)
    j, i = np.meshgrid(np.arange(camera.height), np.arange(camera.width), indexing="ij")
    x = i[..., None] + off[:, 0]
    y = j[..., None] + off[:, 1]
    return np.stack([x, y], -1)


def directions_from_film(camera: Camera, positions: np.ndarray) -> np.ndarray:
    """Unit camera-space directions through film positions (pixels), float64, shape (..., 3)."""
    positions = np.asarray(positions, dtype=np.float64)
    w, h = camera.width, camera.height
    tx = camera.tan_half_fov_x
    ty = tx * h / w
    d = np.stack([(1.0 - 2.0 * positions[..., 0] / w) * tx,
                  (1.0 - 2.0 * positions[..., 1] / h) * ty,
                  np.ones(positions.shape[:-1])], -1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def matching_sampler(spp: int, seed: int = 0) -> dict:
    """Mitsuba sampler dict whose pixel samples are exactly the local renderer's.

    ``stratified`` with ``jitter = False`` puts the k² samples of a pixel at
    the stratum centres (in a shuffled order, which a box filter ignores).
    """
    return {"type": "stratified", "sample_count": int(check_spp(spp)), "jitter": False, "seed": int(seed)}


def film_samples(xp: Namespace, camera: Camera, spp: int, index: Array | None = None) -> tuple[Array, Array]:
    """Normalised film position (x, y) of samples, as Mitsuba's sampling integrator computes it.

    Samples are numbered pixel by pixel (row-major, top row first), the
    ``spp`` samples of a pixel contiguous: sample ``i`` belongs to pixel
    ``i // spp``. Returns two float32 arrays of ``xp`` (:mod:`~compare.local.arrays`)
    in [0, 1] for the samples ``index`` (unsigned integers; all H·W·spp
    samples by default). The arithmetic is Mitsuba's, in float32: the
    stratum centre (c + ½)·(1/k), plus the pixel index, times 1/W (1/H), as
    its sampling integrator computes it with :func:`matching_sampler` (the
    rays through pixel centres are bit-identical to Mitsuba's own).
    """
    spp = check_spp(spp)
    k = math.isqrt(spp)
    w, h = camera.width, camera.height
    idx = xp.arange(w * h * spp) if index is None else index
    pixel = idx // spp
    sub = idx - pixel * spp
    row = pixel // w
    col = pixel - row * w
    sy = sub // k
    sx = sub - sy * k
    inv_k = float(np.float32(1.0 / k))
    x = xp.to_float(col) + (xp.to_float(sx) + 0.5) * inv_k  # film position, pixels
    y = xp.to_float(row) + (xp.to_float(sy) + 0.5) * inv_k
    return x * float(np.float32(1.0 / w)), y * float(np.float32(1.0 / h))


#: Which samples a renderer takes: its own stratified grid of ``spp`` samples per pixel (an int), or a
#: reference pass's own samples (:class:`compare.mitsuba.samples.PassSamples`, JIT variants).
Samples = int | PassSamples


def samples_per_pixel(samples: Samples) -> int:
    """How many samples per pixel ``samples`` gives a frame."""
    return samples.count if isinstance(samples, PassSamples) else check_spp(samples)


def sample_positions(mi: ModuleType, camera: Camera, samples: Samples, index: Array | None = None) -> Any:
    """Film positions of samples as a Dr.Jit ``Point2f`` of a JIT variant (``index`` a ``UInt32`` array).

    ``samples`` an int: :func:`film_samples` (the stratum centres); a
    :class:`~compare.mitsuba.samples.PassSamples`: where Mitsuba's render of
    that pass put its samples (:func:`compare.mitsuba.samples.pass_positions`),
    so that both renderers integrate every pixel over the very same points.
    """
    from .arrays import Jit

    if isinstance(samples, PassSamples):
        import drjit as dr

        n = camera.width * camera.height * samples.count
        idx = dr.arange(mi.UInt32, n) if index is None else index
        return mi.Point2f(*pass_positions(mi, camera.width, camera.height, samples, idx))
    return mi.Point2f(*film_samples(Jit(mi), camera, samples, index))


def camera_directions(xp: Namespace, camera: Camera, d: Array) -> Array:
    """World-space directions ``d`` (vectors of ``xp``) in camera space: (d·left, d·up, d·forward)."""
    m = camera.world_from_camera
    left, up, fwd = (xp.vector(m[:3, c]) for c in range(3))
    return xp.vector3(xp.dot(d, left), xp.dot(d, up), xp.dot(d, fwd))


def sensor_rays(mi: ModuleType, sensor: Any, camera: Camera, samples: Samples,
                index: Array | None = None) -> tuple[Any, Any]:
    """The world-space rays of Mitsuba's ``sensor`` through samples, and their camera-space directions (JIT variants).

    ``index`` selects the samples as in :func:`film_samples` (all by default).

    ``sensor`` is the scene's ``perspective`` sensor
    (:func:`compare.mitsuba.bridge.sensor_dict`): its rays start on the near plane and
    end on the far plane, so that clipping agrees too. A scalar variant casts
    the same rays one by one (:class:`compare.local.raycast.ScalarRaycaster`).

    Returns
    -------
    ray : mitsuba.Ray3f
        World space.
    d_cam : mitsuba.Vector3f
        Unit direction of each ray, camera space.
    """
    from .arrays import Jit

    ray, _ = sensor.sample_ray(0.0, 0.0, sample_positions(mi, camera, samples, index), mi.Point2f(0.5, 0.5))
    return ray, camera_directions(Jit(mi), camera, ray.d)
