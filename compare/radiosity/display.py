"""Display: the solution seen through the camera, as two images.

====================  ==========================================================
image                 radiance of a camera sample that sees element i at x
====================  ==========================================================
``gouraud``           L_e(x) + B̃(x)/π, B̃ the radiosity of the patch's corners
                      interpolated across it: each display vertex holds the
                      area-weighted mean of the patches around it on the same
                      surface (:mod:`~compare.radiosity.patches`); the classic
                      radiosity image, with its artefacts (light leaking past
                      a patch boundary, Mach bands at creases, blurred shadows)
``gather``            L_e(x) + ρ/π·E_d(x) + ρ·L_g(x): one bounce of light
                      gathered per sample from the solution. E_d the direct
                      irradiance of the point, spot and directional lights
                      (a shadow ray each) and of the emitters (one point on
                      each, weighted against the gathered ray by the balance
                      heuristic, as Mitsuba's path tracer does); L_g the
                      radiance B_j/π of the element a cosine-weighted ray from
                      x hits (its emission counted with its MIS weight), or the
                      sky L_a if the ray escapes. Discretisation then affects
                      only the second and later bounces
====================  ==========================================================

Both are diffuse: ρ is the material's diffuse albedo, the specular term is
not in them (:class:`compare.radiosity.RadiosityRenderer` adds the local
renderer's on top). A sample that sees no surface sees the sky L_a; a
one-sided surface seen from behind is black, as in Mitsuba. Sidedness and the
cosines use the shading normal (interpolated vertex normals on smooth
objects), as Mitsuba's BSDFs do; rays leave along the geometric normal.
Each pixel is the mean of its samples (a box filter), the samples those of
:mod:`compare.local.cameras` (its stratified grid, or a reference pass's own).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..geometry import frozen_array
from ..local.cameras import Samples, samples_per_pixel
from ..local.lights import LocalLight
from ..mitsuba.samples import PassSamples
from ..scene import Scene
from .device import NO_FACE, DeviceScene, rng
from .firstshot import emitter_sample, light_sample, world_light
from .patches import Patches

__all__ = ["DisplayImages", "render_display", "vertex_radiosity"]

#: Stream of the per-lane random generators.
STREAM_GATHER = 3


@dataclass(frozen=True, eq=False)
class DisplayImages:
    """The two diffuse images of the solution, (H, W, 3) float32 each, and the emission seen directly."""

    gouraud: np.ndarray
    gather: np.ndarray
    emission: np.ndarray
    spp: int


def vertex_radiosity(patches: Patches, radiosity: np.ndarray, area: np.ndarray) -> np.ndarray:
    """Radiosity of every display vertex and side: the mean of its elements weighted by ``area``, (2·V, 3).

    Row ``side·V + v`` is vertex v seen from the front (side 0) or back (1);
    a vertex no element of that side touches (or only buried ones: ``area`` 0) holds 0.
    """
    v = patches.vertex_count
    corner = patches.element_side[:, None].astype(np.int64) * v + patches.corner_vertex[patches.element_patch]
    w = np.repeat(np.asarray(area, dtype=np.float64), 3)
    total = np.zeros((2 * v, 3))
    np.add.at(total, corner.reshape(-1), np.repeat(radiosity, 3, axis=0) * w[:, None])
    weight = np.bincount(corner.reshape(-1), weights=w, minlength=2 * v)
    return total / np.where(weight > 0, weight, 1.0)[:, None]


def shading_normals(scene: Scene) -> np.ndarray:
    """World-space shading normal at each corner of every face (the face normal on faceted meshes), (F·3, 3)."""
    out = []
    for obj in scene.objects:
        world = obj.world_mesh()
        if world.normals is not None:
            out.append(world.normals[world.faces].reshape(-1, 3))
        else:
            out.append(np.repeat(world.face_normals(), 3, axis=0))
    return np.concatenate(out) if out else np.zeros((0, 3))


class Display:
    """The arrays the display kernel reads: the solution per element and vertex, normals, sidedness."""

    def __init__(self, scene: Scene, device: DeviceScene, radiosity: np.ndarray, area: np.ndarray,
                 ambient: np.ndarray, lights: tuple[LocalLight, ...]) -> None:
        xp = device.xp
        patches = device.patches
        self.device = device
        self.radiosity = xp.colours(radiosity)
        self.vertices = xp.colours(vertex_radiosity(patches, radiosity, area))
        v = patches.vertex_count
        corner = patches.element_side[:, None].astype(np.int64) * v + patches.corner_vertex[patches.element_patch]
        self.element_corner = xp.uints(corner.reshape(-1))
        self.normals = xp.vectors(shading_normals(scene))
        two = np.array([scene.material_of(o).two_sided for o in scene.objects], dtype=bool)
        self.face_two_sided = xp.bools(two[patches.face_object])
        self.ambient = np.asarray(ambient, dtype=np.float64)
        self.lights = tuple(world_light(x) for x in lights if x.kind in ("point", "spot", "directional"))


def render_display(display: Display, scene: Scene, samples: Samples, seed: int) -> DisplayImages:
    """Render the Gouraud and gathered images at ``samples`` (module notes), one Dr.Jit kernel."""
    device = display.device
    mi, dr = device.mi, device.dr
    cam = scene.camera
    spp = samples_per_pixel(samples)
    n_pix = cam.width * cam.height
    pixel = dr.arange(mi.UInt32, n_pix)
    if isinstance(samples, PassSamples):
        seed = (seed + samples.seed * 0x9E3779B9) & 0xFFFFFFFF
        first, pass_spp = samples.first, samples.spp
    else:
        first, pass_spp = 0, spp

    first_u, pass_spp_u = dr.opaque(mi.UInt32, first), dr.opaque(mi.UInt32, pass_spp)  # one kernel for every share

    def body(j: Any, gouraud: Any, gather: Any, emission: Any) -> tuple[Any, ...]:
        index = pixel * spp + j
        ray, _ = device.raycaster.rays(samples, index)
        gen = rng(mi, seed, STREAM_GATHER, pixel * pass_spp_u + first_u + j)
        g, h, e = _sample(display, ray, gen)
        return j + 1, gouraud + g, gather + h, emission + e

    zero = dr.zeros(mi.Color3f, n_pix)
    _, gouraud, gather, emission = dr.while_loop((dr.zeros(mi.UInt32, n_pix), zero, zero, zero),
                                                 lambda j, *_: j < spp, body, label="lightgap-radiosity-display")
    out = [dr.ravel(x * (1.0 / spp)) for x in (gouraud, gather, emission)]  # (H, W, 3) interleaved by Dr.Jit
    dr.eval(*out)
    images = [frozen_array(np.asarray(x.numpy(), dtype=np.float32).reshape(cam.height, cam.width, 3)) for x in out]
    return DisplayImages(gouraud=images[0], gather=images[1], emission=images[2], spp=spp)


def _sample(display: Display, ray: Any, gen: Any) -> tuple[Any, Any, Any]:
    """The Gouraud and gathered radiance, and the emission, of one camera sample per lane."""
    device = display.device
    mi, dr, xp = device.mi, device.dr, device.xp
    pi = device.intersect(ray)
    valid = pi.is_valid()
    face = dr.select(valid, pi.prim_index, 0)
    uv = pi.prim_uv
    p = ray.o + ray.d * pi.t
    n_geo = dr.gather(mi.Vector3f, device.face_normal, face, valid)
    n_sh = dr.normalize(dr.gather(mi.Vector3f, display.normals, face * 3, valid) * (1.0 - uv[0] - uv[1])
                        + dr.gather(mi.Vector3f, display.normals, face * 3 + 1, valid) * uv[0]
                        + dr.gather(mi.Vector3f, display.normals, face * 3 + 2, valid) * uv[1])
    front = dr.dot(n_sh, -ray.d) > 0
    seen = valid & (front | dr.gather(mi.Bool, display.face_two_sided, face, valid))
    n = dr.select(front, n_sh, -n_sh)  # the shading normal on the side the camera sees
    patch, w = device.locate(face, uv, seen)
    element = device.element(patch, front, seen)
    seen &= element != NO_FACE
    emitter = dr.gather(mi.UInt32, device.face_emitter, face, valid)
    glows = valid & front & (emitter != NO_FACE)
    sky = xp.colour(display.ambient)
    emission = dr.select(glows, dr.gather(mi.Color3f, device.emitter_radiance, emitter, glows),
                         dr.select(valid, 0.0, sky))
    corner = [dr.gather(mi.UInt32, display.element_corner, element * 3 + k, seen) for k in range(3)]
    b = sum((dr.gather(mi.Color3f, display.vertices, corner[k], seen) * w[k] for k in range(3)), xp.zero_colour())
    gouraud = dr.select(seen, b * (1.0 / dr.pi), 0.0)
    rho = dr.gather(mi.Color3f, device.rho, element, seen)
    direct = xp.zero_colour()
    for light in display.lights:
        direct = direct + light_sample(device, light, p, n, n_geo, seen)
    for k in range(len(device.emitters)):
        direct = direct + dr.select(seen, emitter_sample(device, k, p, n, n_geo, gen, 1, 1), 0.0)
    gathered = _gather_ray(display, p, n, n_geo, gen, seen)
    gather = dr.select(seen, rho * (direct * (1.0 / dr.pi) + gathered), 0.0)
    return gouraud, gather, emission


def _gather_ray(display: Display, p: Any, n: Any, n_geo: Any, gen: Any, active: Any) -> Any:
    """The radiance one cosine-weighted ray from ``p`` brings back from the solution (module notes)."""
    device = display.device
    mi, dr, xp = device.mi, device.dr, device.xp
    local = mi.warp.square_to_cosine_hemisphere(mi.Point2f(gen.next_float32(), gen.next_float32()))
    d = mi.Frame3f(n).to_world(local)
    o = device.offset(p, n_geo, d)
    hit = device.intersect(device.segment(o, d, dr.inf), active)
    valid = active & hit.is_valid()
    face = dr.select(valid, hit.prim_index, 0)
    n_hit = dr.gather(mi.Vector3f, device.face_normal, face, valid)
    front = dr.dot(d, n_hit) < 0
    patch, _ = device.locate(face, hit.prim_uv, valid)
    element = device.element(patch, front, valid)
    reflected = dr.gather(mi.Color3f, display.radiosity, element, valid & (element != NO_FACE)) * (1.0 / dr.pi)
    out = dr.select(valid, reflected, dr.select(active, xp.colour(display.ambient), 0.0))
    if device.emitters:
        emitter = dr.gather(mi.UInt32, device.face_emitter, face, valid)
        lit = valid & front & (emitter != NO_FACE)
        p_light = device.emitter_pdf_solid_angle(emitter, dr.square(hit.t), -dr.dot(d, n_hit), lit)
        p_ray = local.z / dr.pi
        weight = p_ray / (p_ray + p_light)
        out = out + dr.select(lit, dr.gather(mi.Color3f, device.emitter_radiance, emitter, lit) * weight, 0.0)
    return out
