"""The lights as the local model sees them, in camera space.

Notes
-----
What reaches a shaded point x (camera space) from each light, as a unit
direction l toward the light and a light value. In ``physical`` units the
value is the irradiance E on a surface facing the light [W·m⁻²]; in
``classic`` units it is the lecture's L_light, a colour without units into
which the scene's number enters as it is, with no distance falloff:

===========  ====================================  ==============================
light        physical E                            classic L
===========  ====================================  ==============================
point        I / r²                                I (``intensity``)
spot         I·s(θ) / r²                           I·s(θ)
directional  E (``irradiance``)                    E
area         L_e·P(−l) / r²  (a point light at     L_e·P(−l)
             the emitter's centre)
ambient      — (ρ_a·L_a, unshadowed)               — (ρ_a·L_a)
===========  ====================================  ==============================

r is the distance to the light's position, s(θ) Mitsuba's spot profile
(:meth:`compare.scene.SpotLight.falloff`) at the angle θ between the spot's
axis and the direction from the light to x.

An area light of radiance L_e becomes a point light at the area-weighted
centroid c of its triangles, of radiant intensity L_e·P(ω) toward ω, where
P(ω) is the emitter's projected area. For a planar emitter of area A and unit
normal n_e, P(ω) = A·max(0, n_e·ω): the L_e·A·cosθ_e of real-time engines,
0 behind the emitter. For other shapes the emitter's vector area
a = Σ_k A_k n_k splits P into a planar part and a closed part,
P(ω) = |a|·max(0, â·ω) + (A − |a|)/4, exact for planar emitters and
spheres, and the orientation average (Cauchy's formula) for other closed
convex emitters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..scene import AmbientLight, AreaLight, DirectionalLight, PointLight, Scene, SpotLight
from .arrays import Array, Namespace
from .cameras import camera_from_world


@dataclass(frozen=True, eq=False)
class LocalLight:
    """One light of the scene in the local model, in camera space.

    Attributes
    ----------
    index : int
        Position of the light in ``scene.lights``.
    name : str
    kind : str
        ``"point"``, ``"spot"``, ``"directional"`` or ``"area"``.
    value : ndarray, (3,)
        Radiant intensity I [W/sr] (point, spot), irradiance E [W/m²]
        (directional) or radiance L_e [W·m⁻²·sr⁻¹] (area).
    position : ndarray, (3,) or None
        Camera space [m]: the light's position, the area light's centroid.
    direction : ndarray, (3,) or None
        Camera space, unit: the spot's axis, the direction a directional
        light travels, the area light's mean normal â (None if a = 0).
    world_position, world_direction : ndarray, (3,) or None
        The same in world space (for shadow rays).
    cutoff, beam : float
        Spot cutoff angle and beam width [radians].
    area : float
        Total area A of the emitter [m²].
    vector_area : float
        |a| = |Σ_k A_k n_k| [m²]; equals ``area`` for a planar emitter.
    object_index : int
        The emitter's index in ``scene.objects`` (area lights), else −1.
    """

    index: int
    name: str
    kind: str
    value: np.ndarray
    position: np.ndarray | None = None
    direction: np.ndarray | None = None
    world_position: np.ndarray | None = None
    world_direction: np.ndarray | None = None
    cutoff: float = 0.0
    beam: float = 0.0
    area: float = 0.0
    vector_area: float = 0.0
    object_index: int = -1


def ambient_radiance(scene: Scene) -> np.ndarray:
    """Sum of the scene's ambient radiances L_a [W·m⁻²·sr⁻¹], shape (3,)."""
    total = np.zeros(3)
    for light in scene.lights:
        if isinstance(light, AmbientLight):
            total += np.asarray(light.radiance, dtype=np.float64)
    return total


def local_lights(scene: Scene) -> tuple[LocalLight, ...]:
    """Every non-ambient light of ``scene`` in camera space, in scene order."""
    cam = camera_from_world(scene.camera)
    rot, t = cam[:3, :3], cam[:3, 3]
    out = []
    for i, light in enumerate(scene.lights):
        if isinstance(light, PointLight):
            wp = np.asarray(light.position, dtype=np.float64)
            out.append(LocalLight(i, light.name, "point", np.asarray(light.intensity, dtype=np.float64),
                                  position=rot @ wp + t, world_position=wp))
        elif isinstance(light, SpotLight):
            wp = np.asarray(light.position, dtype=np.float64)
            out.append(LocalLight(i, light.name, "spot", np.asarray(light.intensity, dtype=np.float64),
                                  position=rot @ wp + t, direction=rot @ light.axis, world_position=wp,
                                  world_direction=light.axis.copy(), cutoff=math.radians(light.cutoff_angle),
                                  beam=math.radians(light.beam_width)))
        elif isinstance(light, DirectionalLight):
            wd = np.asarray(light.direction, dtype=np.float64)
            wd = wd / np.linalg.norm(wd)
            out.append(LocalLight(i, light.name, "directional", np.asarray(light.irradiance, dtype=np.float64),
                                  direction=rot @ wd, world_direction=wd))
        elif isinstance(light, AreaLight):
            k = scene.object_index(light.object)
            world = scene.objects[k].world_mesh()
            areas = world.face_areas()
            a_total = float(areas.sum())
            centre = (world.positions[world.faces].mean(axis=1) * areas[:, None]).sum(0) / a_total
            vec = (world.face_normals() * areas[:, None]).sum(0)  # vector area Σ A_k n_k, world space
            vnorm = float(np.linalg.norm(vec))
            if vnorm > 1e-9 * a_total:
                wdir = vec / vnorm
            else:
                wdir, vnorm = None, 0.0
            out.append(LocalLight(i, light.name, "area", np.asarray(light.radiance, dtype=np.float64),
                                  position=rot @ centre + t, direction=None if wdir is None else rot @ wdir,
                                  world_position=centre, world_direction=wdir, area=a_total,
                                  vector_area=min(vnorm, a_total), object_index=k))
    return tuple(out)


def incident(xp: Namespace, light: LocalLight, p: Array, units: str) -> tuple[Array, Array, Array]:
    """Direction toward ``light`` and its value at camera-space points ``p``.

    Parameters
    ----------
    xp : namespace
        The array operations (:mod:`compare.local.arrays`): Dr.Jit or NumPy.
    light : LocalLight
    p : vectors of ``xp``
        Shaded points, camera space [m].
    units : str
        ``"physical"`` or ``"classic"`` (see the module notes).

    Returns
    -------
    l : vectors of ``xp``
        Unit direction from ``p`` toward the light, camera space.
    value : colours of ``xp``
        Irradiance on a surface facing the light [W/m²] (physical), or the
        lecture's L_light (classic).
    dist : scalars of ``xp``
        Distance to the light's position [m] (infinite for a directional light).
    """
    physical = units == "physical"
    color = xp.colour(light.value)
    if light.kind == "directional":
        return -xp.vector(light.direction), color, math.inf
    to_light = xp.vector(light.position) - p
    r2 = xp.squared_norm(to_light)
    dist = xp.sqrt(r2)
    l_dir = to_light / dist
    value = color
    if light.kind == "spot":
        axis = xp.vector(light.direction)
        cos_theta = -xp.dot(axis, l_dir)  # angle between the axis and the direction light → p
        ramp = ((light.cutoff - xp.acos(cos_theta))
                * (1.0 / (light.cutoff - light.beam) if light.cutoff > light.beam else 0.0))
        profile = xp.select(cos_theta >= math.cos(light.beam), 1.0, ramp)
        value = value * xp.select(cos_theta > math.cos(light.cutoff), profile, 0.0)
    elif light.kind == "area":
        closed = (light.area - light.vector_area) / 4.0
        if light.direction is not None:
            n_e = xp.vector(light.direction)
            projected = light.vector_area * xp.maximum(-xp.dot(n_e, l_dir), 0.0) + closed  # P(ω), ω = −l
        else:
            projected = closed
        value = value * projected
    if physical:
        value = value / r2  # inverse-square law
    ok = r2 > 0
    return l_dir, xp.select(ok, value, 0.0), dist
