"""glTF cameras and ``KHR_lights_punctual`` lights as lightgap's camera and lights (docs/design.md §8).

Cameras look down their node's −z with +y up (glTF 2.0 §3.10). A perspective
camera's ``yfov`` is the vertical field of view (``fov_axis = "y"``), its
``aspectRatio`` gives the image height from the width asked for; ``znear``,
``zfar`` the clip planes. Orthographic cameras are refused (lightgap's camera
is a pinhole). Without a camera a default one frames the scene's bounding
sphere from the front (+z), a little above, with a 45° vertical field of view.

Lights (their node's position; spot and directional lights point down its −z):

===========  ============================  ==========================================
glTF         unit                          lightgap
===========  ============================  ==========================================
point        intensity [cd = lm/sr]        ``point``, intensity = color·I·scale [W/sr]
spot         intensity [cd], cone angles   ``spot``: cutoff_angle = outerConeAngle,
                                           beam_width = innerConeAngle (degrees)
directional  intensity [lux = lm/m²]       ``directional``, irradiance = color·E·scale [W/m²]
===========  ============================  ==========================================

``scale`` is ``light_scale``, watts per lumen: 1/683 by default, the luminous
efficacy of 555 nm light (every photometric unit becomes its radiometric one
per RGB channel, the spectrum ignored). glTF recommends a spot falloff that is
smooth in cos θ (the square of a linear ramp from cos(outer) to cos(inner)); both
lightgap renderers use Mitsuba's, linear in θ from the beam width to the
cutoff: the two agree at the axis, inside the inner cone and beyond the outer
one, and differ in the ramp. ``range`` (a distance beyond which glTF cuts the
light off smoothly) is honoured only where it changes nothing measurable: a
light whose window (1 − (d/range)⁴) stays above 0.99 over the whole scene gets
a warning, any other ``range`` is refused.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...errors import SceneIssue
from .container import GltfFile
from .graph import Placed
from .schema import pointer

__all__ = ["PHOTOMETRIC_SCALE", "camera_table", "default_camera", "light_table"]

#: Watts per lumen at 555 nm: candela → W/sr, lux → W/m², nits → W·m⁻²·sr⁻¹ (per RGB channel).
PHOTOMETRIC_SCALE = 1.0 / 683.0
#: The largest dimming a glTF light's range may cause in the scene and still be ignored.
RANGE_TOLERANCE = 0.01


def _frame(world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, forward −z, up +y) of a node, world space, the directions normalised."""
    fwd = world[:3, :3] @ np.array([0.0, 0.0, -1.0])
    up = world[:3, :3] @ np.array([0.0, 1.0, 0.0])
    return world[:3, 3].copy(), fwd / np.linalg.norm(fwd), up / np.linalg.norm(up)


def camera_table(g: GltfFile, placed: Placed, width: int, height: int | None) -> dict[str, Any]:
    """The ``[camera]`` table of the camera on node ``placed`` (``height`` None: from the aspect ratio)."""
    index = g.doc["nodes"][placed.index]["camera"]
    cam = g.doc["cameras"][index]
    ptr = pointer("cameras", index)
    if cam["type"] == "orthographic":
        raise g.error(ptr + "/type", f"camera {cam.get('name', index)!r} is orthographic; lightgap's camera is "
                                     "perspective (a pinhole): pick a perspective camera with --camera")
    if "perspective" not in cam:
        raise g.error(ptr, "a perspective camera needs its 'perspective' properties")
    p = cam["perspective"]
    if not 0 < p["yfov"] < math.pi:
        raise g.error(ptr + "/perspective/yfov", f"yfov {p['yfov']} must lie in (0, π)")
    if p["znear"] <= 0 or ("zfar" in p and p["zfar"] <= p["znear"]):
        raise g.error(ptr + "/perspective", f"the clip planes znear {p['znear']}, zfar {p.get('zfar')} must have "
                                            "0 < znear < zfar")
    origin, fwd, up = _frame(placed.world)
    if height is None:
        height = max(1, round(width / p.get("aspectRatio", 4.0 / 3.0)))
    table = {"origin": origin.tolist(), "target": (origin + fwd).tolist(), "up": up.tolist(),
             "fov": math.degrees(p["yfov"]), "fov_axis": "y", "resolution": [int(width), int(height)],
             "near_clip": float(p["znear"])}
    if "zfar" in p:
        table["far_clip"] = float(p["zfar"])
    return table


def default_camera(lo: np.ndarray, hi: np.ndarray, width: int, height: int | None) -> dict[str, Any]:
    """A camera framing the box [lo, hi] (module notes)."""
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    fov = 45.0
    distance = radius / math.sin(math.radians(fov) / 2) * 1.05
    direction = np.array([0.0, 0.35, 1.0]) / np.linalg.norm([0.0, 0.35, 1.0])
    height = height if height is not None else max(1, round(width * 3 / 4))
    return {"origin": (centre + distance * direction).tolist(), "target": centre.tolist(), "up": [0.0, 1.0, 0.0],
            "fov": fov, "fov_axis": "y", "resolution": [int(width), int(height)],
            "near_clip": max(distance - 1.5 * radius, distance * 1e-4), "far_clip": distance + 4 * radius}


def _check_range(g: GltfFile, light: dict, ptr: str, position: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                 warnings: list[SceneIssue]) -> None:
    if "range" not in light or light["type"] == "directional":
        return
    corners = np.array([[(lo, hi)[(k >> i) & 1][i] for i in range(3)] for k in range(8)])
    farthest = float(np.linalg.norm(corners - position, axis=1).max())
    dimming = min(1.0, (farthest / light["range"]) ** 4) if light["range"] > 0 else 1.0
    if dimming > RANGE_TOLERANCE:
        raise g.error(ptr + "/range", f"range {light['range']:g} would dim the light by up to {100 * dimming:.3g} % "
                                      f"within the scene (its farthest point is {farthest:.4g} away); both renderers "
                                      "use an unbounded inverse-square falloff: remove the range")
    warnings.append(SceneIssue(g.file, ptr + "/range", f"range {light['range']:g} is ignored: it dims the light by "
                                                       f"at most {100 * dimming:.2g} % within the scene"))


def light_table(g: GltfFile, placed: Placed, name: str, scale: float, bounds: tuple[np.ndarray, np.ndarray],
                warnings: list[SceneIssue]) -> dict[str, Any]:
    """The ``[[lights]]`` table of the KHR_lights_punctual light on node ``placed``."""
    index = g.doc["nodes"][placed.index]["extensions"]["KHR_lights_punctual"]["light"]
    light = g.doc["extensions"]["KHR_lights_punctual"]["lights"][index]
    ptr = pointer("extensions", "KHR_lights_punctual", "lights", index)
    colour = np.asarray(light.get("color", [1.0, 1.0, 1.0]), dtype=np.float64)
    if (colour < 0).any():
        raise g.error(ptr + "/color", f"{colour.tolist()}: a light's colour is not negative")
    power = (colour * float(light.get("intensity", 1.0)) * scale).tolist()
    position, fwd, _ = _frame(placed.world)
    _check_range(g, light, ptr, position, *bounds, warnings)
    if light["type"] == "directional":
        return {"type": "directional", "name": name, "direction": fwd.tolist(), "irradiance": power}
    if light["type"] == "point":
        return {"type": "point", "name": name, "position": position.tolist(), "intensity": power}
    spot = light.get("spot", {})
    inner, outer = float(spot.get("innerConeAngle", 0.0)), float(spot.get("outerConeAngle", math.pi / 4))
    if not (inner < outer and outer > 0):
        raise g.error(ptr + "/spot", f"innerConeAngle {inner:g} must be smaller than outerConeAngle {outer:g}")
    return {"type": "spot", "name": name, "position": position.tolist(), "target": (position + fwd).tolist(),
            "intensity": power, "cutoff_angle": math.degrees(outer), "beam_width": math.degrees(inner)}
