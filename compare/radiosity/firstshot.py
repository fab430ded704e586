"""The first shot: the irradiance every light delivers to every element directly, with shadow rays.

==================  ===========================================================
light               irradiance E_i of element i (the mean over its area)
==================  ===========================================================
point, spot         I·s(θ)·cos θ_i / r², s Mitsuba's spot profile
                    (:func:`compare.local.lights.incident`), times a shadow ray
directional         E·cos θ_i, times a shadow ray to infinity
area (emitter)      ∫ L_e cos θ_i dω over the emitter's front, by multiple
                    importance sampling (balance heuristic) of two estimators:
                    points on the emitter uniform by area, with a shadow ray
                    each (the ray-traced form factor from a source to a receiver
                    point of Wallace, Elmquist & Haines 1989), and the element's
                    cosine-weighted form-factor rays that hit the emitter
                    (:mod:`~compare.radiosity.formfactors`)
ambient sky L_a     π·L_a·s_i, s_i the element's sky fraction: the rays that
                    escape (the sky's occlusion, exactly as the rays see it)
==================  ===========================================================

Each element takes ``light_samples`` points, stratified over its area, and
one shadow ray per point and light (for an emitter, one point on it per
receiver point). The irradiance is the mean over the element's area, so a
shadow boundary across a patch gives it the fraction of light it receives.
An emitter's radiance enters the solution only through this first shot
(its emission is not part of the radiosity the form factors carry), so a
small bright emitter gives smooth light instead of the noise of a few
form-factor rays hitting it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from ..local.lights import LocalLight, incident
from .device import DeviceScene, element_lanes

__all__ = ["emitter_sample", "light_irradiance", "light_sample", "sky_irradiance", "world_light"]

#: Stream of the per-lane random generators.
STREAM_FIRST_SHOT = 2
#: Most lanes of one kernel launch.
CHUNK_LANES = 1 << 22


def world_light(light: LocalLight) -> LocalLight:
    """The light with its position and direction in world space (what :func:`incident` reads)."""
    return dataclasses.replace(light, position=light.world_position, direction=light.world_direction)


def light_irradiance(device: DeviceScene, lights: tuple[LocalLight, ...], *, light_samples: int, rays: int,
                     seed: int) -> np.ndarray:
    """Irradiance [W/m²] of every element from the point, spot, directional and area lights, (E, 3).

    ``rays`` is the number of form-factor rays per element (the other half of
    the emitters' multiple-importance combination). The sky is not included
    (it needs the form factors' sky fractions; :func:`sky_irradiance`).
    """
    point_lights = tuple(world_light(x) for x in lights if x.kind in ("point", "spot", "directional"))
    out = np.zeros((device.element_count, 3))
    if not point_lights and not device.emitters:
        return out
    per_chunk = max(1, CHUNK_LANES // light_samples)
    for e0 in range(0, device.element_count, per_chunk):
        e1 = min(device.element_count, e0 + per_chunk)
        out[e0:e1] = _chunk(device, point_lights, e0, e1, light_samples, rays, seed)
    return out


def sky_irradiance(ambient: np.ndarray, sky: np.ndarray) -> np.ndarray:
    """π·L_a·s_i: the uniform sky's irradiance of elements of sky fraction s_i, (E, 3)."""
    return math.pi * np.asarray(sky, dtype=np.float64)[:, None] * np.asarray(ambient, dtype=np.float64)[None, :]


def _chunk(device: DeviceScene, lights: tuple[LocalLight, ...], e0: int, e1: int, m_count: int, rays: int,
           seed: int) -> np.ndarray:
    """The mean irradiance over the ``m_count`` points of elements e0..e1 − 1."""
    mi, dr, xp = device.mi, device.dr, device.xp
    m = math.isqrt(m_count)
    e, k, gen, patch, n, n_face = element_lanes(device, e0, e1, m_count, seed, STREAM_FIRST_SHOT)
    up = mi.Point2f((mi.Float(k % m) + gen.next_float32()) / m, (mi.Float(k // m) + gen.next_float32()) / m)
    x = device.point_in(device.corners, patch, mi.warp.square_to_uniform_triangle(up))
    total = xp.zero_colour()
    for light in lights:
        total = total + light_sample(device, light, x, n, n_face, True)
    for j in range(len(device.emitters)):
        total = total + emitter_sample(device, j, x, n, n_face, gen, m_count, rays)
    mean = dr.block_sum(total, m_count) * (1.0 / m_count)
    dr.eval(mean)
    return np.asarray(mean.numpy(), dtype=np.float64).T  # Dr.Jit gives a colour array as (3, N)


def light_sample(device: DeviceScene, light: LocalLight, x: Any, n: Any, n_face: Any, active: Any) -> Any:
    """The irradiance E·cos θ a point, spot or directional ``light`` (world space) gives ``x`` (normal ``n``).

    Zero where the light is behind the surface or a shadow ray from ``x``
    (leaving along the geometric normal ``n_face``) meets anything on the way.
    """
    dr, xp = device.dr, device.xp
    l_dir, value, _ = incident(xp, light, x, "physical")
    cos = dr.dot(n, l_dir)
    lit = active & (cos > 0)
    o = device.offset(x, n_face, l_dir)
    if light.kind == "directional":
        maxt = dr.inf
    else:
        assert light.position is not None  # point and spot lights have one
        maxt = dr.norm(xp.point(light.position) - o) * (1.0 - device.shadow_epsilon)
    visible = lit & ~device.occluded(device.segment(o, l_dir, maxt), lit)
    return dr.select(visible, value * cos, 0.0)


def emitter_sample(device: DeviceScene, j: int, x: Any, n: Any, n_face: Any, gen: Any, n_light: int,
                   n_rays: int) -> Any:
    """One emitter sample's share of the irradiance at ``x`` (normal ``n``), weighted against cosine rays.

    The balance heuristic with ``n_light`` emitter samples and ``n_rays``
    cosine-weighted rays: w = n_L·p_L / (n_L·p_L + n_B·p_B), p_L = r²/(A·cos θ_e)
    and p_B = cos θ / π the two solid-angle densities; the estimate is
    w·L_e·cos θ·cos θ_e·A / r².
    """
    mi, dr = device.mi, device.dr
    em = device.emitters[j]
    u = gen.next_float32()
    sample = mi.Point2f(gen.next_float32(), gen.next_float32())
    y, n_y = device.sample_emitter(j, u, sample)
    to = y - x
    dist2 = dr.squared_norm(to)
    dist = dr.sqrt(dist2)
    w_dir = to / dist
    cos_x = dr.dot(n, w_dir)
    cos_y = -dr.dot(n_y, w_dir)
    lit = (cos_x > 0) & (cos_y > 0) & (dist2 > 0)
    o = device.offset(x, n_face, w_dir)
    maxt = dr.norm(y - o) * (1.0 - device.shadow_epsilon)
    visible = lit & ~device.occluded(device.segment(o, w_dir, maxt), lit)
    p_light = dist2 / (em.area * cos_y)
    p_ray = cos_x / dr.pi
    weight = n_light * p_light / (n_light * p_light + n_rays * p_ray)
    value = mi.Color3f(*(float(c) for c in em.radiance)) * (weight * cos_x * cos_y * em.area / dist2)
    return dr.select(visible, value, 0.0)
