"""A parsed scene validated into a :class:`Scene`: every section read, cross-checked, digested; and sweep points."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import SceneError, SceneIssue
from .camera import read_camera
from .lights import read_light
from .materials import read_materials
from .messages import join_path
from .model import NAME_RE, AreaLight, Light, Material, Object, Scene, Sweep
from .reading import MISSING, Checker, Table, array_of_tables
from .settings import read_render
from .shapes import check_geometry_memory, read_object
from .sweeps import read_sweep, set_key_path
from .textures import Resources


def scene_from_dict(data: Any, *, source: str | Path = "<scene>", base_dir: Path | None = None,
                    extra_digest: bytes = b"", resources: Resources | None = None) -> Scene:
    """Validate a parsed scene (the dict a TOML file gives) into a :class:`Scene`.

    ``base_dir`` is where mesh and texture files are looked for (default: the
    directory of ``source``, or the working directory); ``resources`` holds
    files in memory under the names the scene uses (a glTF file's meshes and
    images), looked up first; ``extra_digest`` is added to what
    :attr:`Scene.digest` covers (the scene as parsed and the bytes of its mesh
    and texture files).

    Raises
    ------
    SceneError
        With every problem found, each naming ``source`` and its key path.
    """
    source = str(source)
    c = Checker(source, resources)
    base_dir = Path(base_dir) if base_dir is not None else (Path(source).parent if source != "<scene>" else Path.cwd())
    top = Table(c, data, "")
    if not top.ok:
        raise SceneError(c.issues)
    name = top.string("name", required=True, pattern=NAME_RE, what="scene name (lowercase letters, digits, dashes)")
    description = top.string("description", default="")
    camera_raw = top.raw("camera", required=True)
    camera = None if camera_raw is MISSING else read_camera(c, camera_raw)

    materials, known_materials = read_materials(c, top, base_dir, resources)
    check_geometry_memory(c, data, base_dir)
    objects, object_paths = _read_objects(c, top, base_dir, materials, known_materials)
    lights = _read_lights(c, top, base_dir, materials, objects, object_paths)

    render = read_render(c, top.raw("render", {}))
    sweep = read_sweep(c, top.raw("sweep")) if top.has("sweep") else None
    top.finish()
    if c.issues:
        raise SceneError(c.issues)
    # a part that failed to read recorded an issue: with none recorded, every part is there
    assert name is not None and description is not None and camera is not None and render is not None
    built = [o for o in objects if o is not None]
    assert len(built) == len(objects)

    raw_json = json.dumps(data, sort_keys=True, default=str)
    scene = Scene(
        name=name,
        description=description,
        camera=camera,
        materials=MappingProxyType(materials),
        objects=tuple(built),
        lights=tuple(lights),
        render=render,
        source=source,
        raw=MappingProxyType(json.loads(raw_json)),
        digest=_digest(raw_json, objects, materials, extra_digest),
        sweep=sweep,
        base_dir=base_dir,
        warnings=_warnings(source, lights, objects),
        resources=resources,
    )
    if sweep is not None:
        _check_sweep_points(scene, sweep)
    return scene


def _read_objects(c: Checker, top: Table, base_dir: Path, materials: dict[str, Material],
                  known_materials: set[str]) -> tuple[list[Object | None], dict[str, str]]:
    """The ``[[objects]]`` (None for each invalid one), and each valid object's name → its key path."""
    objects: list[Object | None] = []
    seen: dict[str, str] = {}
    for opath, odata in array_of_tables(top, "objects"):
        # an object whose material failed validation is not reported twice
        o = read_object(c, opath, odata, base_dir, {k: None for k in known_materials})
        if o is not None:
            if o.name in seen:
                c.error(join_path(opath, "name"), f"duplicate object name {o.name!r} (first at {seen[o.name]})")
            seen[o.name] = opath
            if o.material not in materials:
                o = None  # its material is invalid, reported already
            elif materials[o.material].is_textured and o.mesh.uvs is None:
                c.error(join_path(opath, "material"), f"material {o.material!r} is textured, but the object's mesh "
                                                      "has no texture coordinates")
                o = None
        objects.append(o)
    return objects, seen


def _read_lights(c: Checker, top: Table, base_dir: Path, materials: dict[str, Material],
                 objects: list[Object | None], object_paths: dict[str, str]) -> list[Light]:
    """The ``[[lights]]``, then an area light for every emissive object no light names.

    An area light with a shape of its own adds its object to ``objects`` (and
    its material to ``materials``).
    """
    lights: list[Light] = []
    lseen: dict[str, str] = {}
    emitters: dict[str, str] = {}  # object → key path of its area light
    for i, (lpath, ldata) in enumerate(array_of_tables(top, "lights")):
        light = read_light(c, lpath, ldata, i, base_dir, materials, objects)
        if light is not None:
            if light.name in lseen:
                c.error(join_path(lpath, "name"), f"duplicate light name {light.name!r} (first at {lseen[light.name]})")
            if isinstance(light, AreaLight) and light.name in object_paths and light.object == light.name:
                c.error(join_path(lpath, "name"), f"light name {light.name!r} is also an object's name")
            if isinstance(light, AreaLight) and light.object in emitters:
                # the reference gives an object one emitter; the local renderer would add each light
                c.error(join_path(lpath, "object"), f"object {light.object!r} is already the area light at "
                                                    f"{emitters[light.object]}: an object emits once")
            if isinstance(light, AreaLight):
                emitters.setdefault(light.object, lpath)
            lseen[light.name] = lpath
            lights.append(light)
    # every emissive object is an area light, listed or not
    listed = {light.object for light in lights if isinstance(light, AreaLight)}
    for o in objects:
        if o is not None and o.name not in listed and o.material in materials and materials[o.material].is_emissive:
            emission = materials[o.material].emission
            assert emission is not None  # is_emissive: an emission > 0
            lights.append(AreaLight(f"emitter:{o.name}", o.name, emission))
    return lights


def _warnings(source: str, lights: Sequence[Light], objects: Sequence[Object | None]) -> tuple[SceneIssue, ...]:
    """What is valid but rarely meant: a black or empty scene (its metrics say what is undefined), a mesh
    file's non-planar polygons."""
    warnings = []
    if not lights:
        warnings.append(SceneIssue(source, "lights", "the scene has no lights and no emissive objects: "
                                                     "every image is black"))
    if not objects:
        warnings.append(SceneIssue(source, "objects", "the scene has no objects: the images show only the sky"))
    for i, o in enumerate(objects):  # what reading a mesh file noticed (non-planar polygons)
        if o is not None:
            warnings.extend(SceneIssue(source, f"objects[{i}].file", text) for text in o.mesh.warnings)
    return tuple(warnings)


def _digest(raw_json: str, objects: Sequence[Object | None], materials: Mapping[str, Material],
            extra_digest: bytes) -> str:
    """SHA-256 of the scene as parsed (sorted JSON), the bytes read of each mesh and texture file, and ``extra_digest``.

    It feeds the batch's cache keys: what it covers, and how, must not change
    (a scene without textures digests as it always did).
    """
    h = hashlib.sha256(raw_json.encode())
    for o in objects:
        if o is not None and o.file is not None:
            h.update(o.file_sha256.encode())  # the bytes read, not the file as it may be now
    for name in sorted(materials):
        for tex in (materials[name].diffuse_texture, materials[name].specular_texture):
            if tex is not None:
                h.update(tex.sha256.encode())  # the image's bytes as read
    h.update(extra_digest)
    return h.hexdigest()


def with_value(scene: Scene, key: str, value: Any) -> Scene:
    """The scene re-validated with the value at ``key`` replaced (no sweep of its own).

    Raises
    ------
    SceneError
        At ``sweep.key`` if the key path cannot be set; else what validation finds.
    """
    data = {k: v for k, v in scene.raw.items() if k != "sweep"}
    try:
        data = set_key_path(data, key, value)
    except KeyError as e:  # its message is args[0] (str() would quote it)
        raise SceneError.single(scene.source, "sweep.key", e.args[0]) from None
    except ValueError as e:
        raise SceneError.single(scene.source, "sweep.key", str(e)) from None
    return scene_from_dict(data, source=scene.source, base_dir=scene.base_dir, resources=scene.resources)


def _check_sweep_points(scene: Scene, sweep: Sweep) -> None:
    """Every sweep point must be a valid scene too: a SceneError with the first problem of each that is not."""
    issues = []
    for i, value in enumerate(sweep.values):
        try:
            with_value(scene, sweep.key, value)
        except SceneError as e:
            issues.append(SceneIssue(scene.source, f"sweep.values[{i}]",
                                     f"makes the scene invalid: {e.issues[0].path}: {e.issues[0].message}"))
    if issues:
        raise SceneError(issues)


def sweep_points(scene: Scene) -> list[tuple[str, Scene]]:
    """Every point of a scene's sweep as (label, scene), each validated again; ``[("", scene)]`` without one."""
    if scene.sweep is None:
        return [("", scene)]
    return [(label, with_value(scene, scene.sweep.key, value))
            for label, value in zip(scene.sweep.labels, scene.sweep.values, strict=True)]
