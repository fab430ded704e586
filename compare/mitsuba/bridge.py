"""Scene → Mitsuba: the dict that ``mi.load_dict(..., optimize=False)`` takes, and the sensor.

The geometry is the scene's own tessellation (the very triangles the local
renderer rasterises or casts rays against), transformed to world space here in
float64 and handed to Mitsuba as ``mi.Mesh`` objects with an identity
``to_world`` (:func:`compare.mitsuba.meshes.upload_mesh`). Analytic Mitsuba
shapes are used only when asked for (``analytic=True``). A Mitsuba variant
must be set before calling :func:`to_mitsuba_dict`.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from ..scene import AmbientLight, AreaLight, Object, Scene
from . import bsdf, mapping
from .meshes import upload_mesh

__all__ = ["load", "mesh_object", "sensor_dict", "to_mitsuba_dict"]


def sensor_dict(scene: Scene, mi: ModuleType, *, spp: int = 1, sampler: str | dict = "independent",
                seed: int = 0) -> dict[str, Any]:
    """Mitsuba's ``perspective`` sensor for the scene camera, with a ``box`` filter.

    The box filter keeps each pixel's footprint exactly its own square (the
    default Gaussian spreads samples across pixels), and makes same-seed
    renders bit-identical.
    """
    cam = scene.camera
    return {
        "type": "perspective",
        "fov": float(cam.fov),
        "fov_axis": cam.fov_axis,
        "near_clip": float(cam.near_clip),
        "far_clip": float(cam.far_clip),
        "to_world": mi.ScalarTransform4f().look_at(origin=list(cam.origin), target=list(cam.target), up=list(cam.up)),
        "film": {
            "type": "hdrfilm",
            "width": int(cam.width),
            "height": int(cam.height),
            "rfilter": {"type": "box"},
            "pixel_format": "rgb",
            "component_format": "float32",
        },
        "sampler": (dict(sampler) if isinstance(sampler, dict)
                    else {"type": sampler, "sample_count": int(spp), "seed": int(seed)}),
    }


def mesh_object(obj: Object, mi: ModuleType, props: dict[str, Any], *, texcoords: bool = False) -> Any:
    """A ``mi.Mesh`` holding the object's world-space triangles (float32, as Mitsuba stores them).

    ``texcoords`` uploads the mesh's texture coordinates too (a textured
    material's; only then, since Mitsuba builds the shading frame's tangent
    from them, and untextured renders stay as they were).
    """
    world = obj.world_mesh()
    return upload_mesh(mi, obj.name, world.positions, world.faces, normals=world.normals,
                       texcoords=world.uvs if texcoords else None, props=props)


def _analytic_shape(obj: Object, mi: ModuleType, textured: bool = False) -> dict[str, Any]:
    m = obj.world_from_object
    kinds = {"sphere": "sphere", "rectangle": "rectangle", "disk": "disk", "cube": "cube"}
    if obj.shape not in kinds:
        raise ValueError(f"object {obj.name!r}: shape {obj.shape!r} has no analytic Mitsuba counterpart")
    if textured:
        raise ValueError(f"object {obj.name!r}: a textured material needs the shared tessellation's texture "
                         "coordinates (Mitsuba's analytic shapes parametrise theirs differently)")
    if obj.shape == "sphere":
        s = np.linalg.svd(m[:3, :3], compute_uv=False)
        if not np.allclose(s, s[0], rtol=1e-9):
            raise ValueError(f"object {obj.name!r}: Mitsuba's analytic sphere cannot take a non-uniform scale {s}")
    return {"type": kinds[obj.shape], "to_world": mi.ScalarTransform4f(m.tolist())}


def to_mitsuba_dict(scene: Scene, mi: ModuleType, *, integrator: dict | None = None, spp: int | None = None,
                    seed: int = 0, analytic: bool = False, force_plugin: bool = False,
                    sampler: str | dict = "independent", emitters: str = "all") -> dict[str, Any]:
    """The scene as a dict for ``mi.load_dict(d, optimize=False)``.

    Parameters
    ----------
    scene : Scene
    mi : module
        ``mitsuba`` with a variant set.
    integrator : dict, optional
        Defaults to ``{'type': 'path', 'max_depth': scene.render.max_depth}``.
    spp : int, optional
        Sampler sample count; defaults to ``scene.render.spp``.
    analytic : bool
        Use Mitsuba's analytic shapes instead of the shared tessellation
        (then the two renderers no longer see the same surfaces).
    force_plugin : bool
        Send every material through the ``lightgap_phong`` plugin, even
        purely diffuse ones.
    sampler : str or dict
        A sampler type (given ``spp`` and ``seed``), or a whole sampler dict.
    emitters : {"all", "sky"}
        Every light, or only the ambient lights (Mitsuba's ``constant``
        environment, the uniform sky): the scene whose direct illumination is
        the sky's alone, with its occlusion (docs/design.md §4).

    Notes
    -----
    Shapes are keyed by object name, so ``shape.id()`` is the object's name.
    """
    if emitters not in ("all", "sky"):
        raise ValueError(f"emitters must be 'all' or 'sky', got {emitters!r}")
    uses_plugin = force_plugin or any(m.has_specular or m.is_textured for m in scene.materials.values())
    if uses_plugin:
        bsdf.register()  # the plugin, registered with Mitsuba for the current variant
    d: dict[str, Any] = {
        "type": "scene",
        "sensor": sensor_dict(scene, mi, spp=spp or scene.render.spp, sampler=sampler, seed=seed),
        "integrator": integrator or {"type": "path", "max_depth": int(scene.render.max_depth)},
    }
    emissive = {light.object: light.radiance for light in scene.lights
                if isinstance(light, AreaLight) and emitters == "all"}
    for obj in scene.objects:
        mat = scene.materials[obj.material]
        props: dict[str, Any] = {"bsdf": mi.load_dict(mapping.bsdf_dict(mat, force_plugin=force_plugin))}
        if obj.name in emissive:
            props["emitter"] = mi.load_dict(mapping.area_emitter_dict(emissive[obj.name]))
        if analytic:
            sd = _analytic_shape(obj, mi, mat.is_textured)
            sd.update(props)
            d[obj.name] = sd
        else:
            d[obj.name] = mesh_object(obj, mi, props, texcoords=mat.is_textured)
    for i, light in enumerate(scene.lights):
        if emitters == "sky" and not isinstance(light, AmbientLight):
            continue
        e = mapping.emitter_dict(light, mi)
        if e is not None:
            d[f"emitter-{i}-{light.name}"] = e
    return d


def emits(scene: Scene) -> tuple[bool, bool]:
    """(whether the sky emits, whether anything else does): the ambient lights of non-zero radiance, and
    every other light or emissive object of non-zero power (what :func:`to_mitsuba_dict` gives Mitsuba)."""
    def bright(light: Any) -> bool:
        power = next((getattr(light, k) for k in ("intensity", "irradiance", "radiance") if hasattr(light, k)), None)
        return power is not None and any(float(x) > 0 for x in power)

    sky = any(isinstance(light, AmbientLight) and bright(light) for light in scene.lights)
    other = any(not isinstance(light, AmbientLight) and bright(light) for light in scene.lights)
    return sky, other


def load(scene: Scene, mi: ModuleType, **kwargs: Any) -> Any:
    """``mi.load_dict(to_mitsuba_dict(scene, mi, **kwargs), optimize=False)``."""
    return mi.load_dict(to_mitsuba_dict(scene, mi, **kwargs), optimize=False)
