"""An independent Whitted computation in Mitsuba: its own shapes, shading frames, BSDFs and emitters.

From each camera sample it follows only specular chains, branching at every delta BSDF into each of its
components (``BSDFContext.component``: a conductor's reflection; a dielectric's reflection and transmission,
whose weights Mitsuba's ``dielectric`` gives as F and (1 − F)·T·η_ti² when one component is enabled), and at
the first non-specular vertex does next-event estimation of the delta lights (point, spot, directional:
``Emitter.sample_direction`` and a shadow ray), with the BSDF's ``eval``, plus the emission of the surfaces it
meets and the environment where a ray escapes. Where Whitted is exact (delta lights, no ambient light) this
is W, computed by Mitsuba's code alone; the film samples are the local renderer's stratified ones.
"""

from __future__ import annotations

import numpy as np

from compare.local.cameras import sensor_rays
from compare.mitsuba import bridge


def mitsuba_whitted(scene, mi, *, spp: int, depth: int) -> np.ndarray:
    """(H, W, 3) float64: the mean over each pixel's ``spp`` stratified samples of Mitsuba's specular chains."""
    import drjit as dr

    mi_scene = bridge.load(scene, mi)
    cam = scene.camera
    n = cam.width * cam.height * spp
    ray, _ = sensor_rays(mi, mi_scene.sensors()[0], cam, spp, dr.arange(mi.UInt32, n))
    lights = [e for e in mi_scene.emitters() if mi.has_flag(e.flags(), mi.EmitterFlags.Delta)]

    def radiance(ray, active, left):
        si = mi_scene.ray_intersect(ray, active)
        hit = active & si.is_valid()
        out = dr.zeros(mi.Color3f, dr.width(hit))
        env = mi_scene.environment()
        if env is not None:
            out += dr.select(active & ~si.is_valid(), env.eval(si, active & ~si.is_valid()), 0.0)
        out += dr.select(hit, si.emitter(mi_scene).eval(si, hit), 0.0)
        bsdf = si.bsdf(ray)
        delta = mi.has_flag(bsdf.flags(), mi.BSDFFlags.Delta)
        smooth = hit & ~delta
        ctx = mi.BSDFContext()
        for light in lights:
            ds, value = light.sample_direction(si, mi.Point2f(0.5, 0.5), smooth)
            seen = smooth & ~mi_scene.ray_test(si.spawn_ray_to(ds.p), smooth) & (ds.pdf > 0)
            f = bsdf.eval(ctx, si, si.to_local(ds.d), seen)
            out += dr.select(seen, f * value, 0.0)
        dr.eval(out)
        if left == 0:
            return out
        for component in (0, 1):
            ctx = mi.BSDFContext()
            ctx.component = component
            on = hit & delta
            bs, weight = bsdf.sample(ctx, si, 0.5, mi.Point2f(0.5, 0.5), on)
            on = on & (bs.pdf > 0) & (dr.max(weight) > 0)
            if not dr.any(on):
                continue
            out += dr.select(on, weight * radiance(si.spawn_ray(si.to_world(bs.wo)), on, left - 1), 0.0)
            dr.eval(out)
        return out

    value = radiance(ray, mi.Bool(True), depth)
    samples = np.asarray(dr.ravel(value).numpy(), dtype=np.float64).reshape(cam.height * cam.width, spp, 3)
    return samples.mean(axis=1).reshape(cam.height, cam.width, 3)
