"""A glTF file as a lightgap scene: the TOML-shaped table, the meshes and images it names, and the warnings.

:func:`convert` reads the file (:mod:`~compare.scene.gltf.container`), picks
the scene, places its nodes (:mod:`~compare.scene.gltf.graph`) and turns
each mesh primitive into an object (``shape = "mesh"``, a ``transform``
matrix: its node's world matrix, shears of non-uniform scales included), each
material used into a lecture material (:mod:`~compare.scene.gltf.materials`),
each light and the camera into lightgap's (:mod:`~compare.scene.gltf.views`).
The table names the glTF file itself for each mesh primitive and embedded
image (:mod:`~compare.scene.gltf.sources`: ``file = "x.glb"``, ``primitive =
"/meshes/0/primitives/1"``; ``texture = "x.glb"``, ``image = 2``), relative to
``base_dir``, so it validates again on its own; the arrays and bytes decoded
are in the :class:`~compare.scene.textures.Resources` returned with it.

A glTF scene's ``extras.lightgap`` (glTF's place for an application's own
data; other extras are ignored) may give the scene's ``description`` and its
``[render]`` table, as a TOML scene does: ``{"description": "...", "render":
{"spp": 32}}`` (the scenes of ``tools/make_gltf_scenes.py``).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ... import limits
from ...errors import SceneError, SceneIssue
from ...geometry import TriangleMesh
from ..model import NAME_RE
from ..textures import Resources
from .container import GltfFile, read_gltf_file
from .graph import Placed, placed_nodes
from .materials import lecture_material
from .meshes import primitive_counts, read_primitive
from .schema import pointer
from .sources import image_key, mesh_key
from .views import PHOTOMETRIC_SCALE, camera_table, default_camera, light_table

__all__ = ["SUPPORTED_EXTENSIONS", "Converted", "GltfOptionError", "GltfOptions", "convert", "option_problem"]

#: Extensions lightgap reads; any other one in ``extensionsRequired`` is refused, in ``extensionsUsed`` warned of.
SUPPORTED_EXTENSIONS = ("KHR_lights_punctual", "KHR_materials_emissive_strength")


@dataclass(frozen=True)
class GltfOptions:
    """How a glTF file becomes a scene.

    Attributes
    ----------
    scene : int, optional
        The glTF scene (default: the file's ``scene``, else the first).
    camera : str, optional
        The camera by its node's or its own name (default: the first
        perspective camera of the scene; none: a default camera, announced).
    width, height : int
        The image size; ``height`` None: from the camera's aspect ratio.
    light_scale, emission_scale : float
        Watts per lumen for the lights' and the materials' emission
        photometric units (default 1/683).
    default_light : bool
        Add a point light at the camera when the file has none.
    """

    scene: int | None = None
    camera: str | None = None
    width: int = 320
    height: int | None = None
    light_scale: float = PHOTOMETRIC_SCALE
    emission_scale: float = PHOTOMETRIC_SCALE
    default_light: bool = False


class GltfOptionError(SceneError):
    """An option does not fit the file: ``--gltf-scene`` names no scene of it, ``--camera`` no camera of its scene."""


@dataclass
class Converted:
    """A converted glTF file: the scene table, the files it names held in memory, warnings."""

    data: dict[str, Any]
    resources: Resources
    warnings: list[SceneIssue] = field(default_factory=list)


def _ident(text: str, taken: set[str], fallback: str) -> str:
    """A unique object/material/light name (letters, digits, '_', '-') made from ``text``."""
    base = re.sub(r"[^A-Za-z0-9_-]", "_", text or fallback) or fallback
    base = base if re.match(r"^[A-Za-z0-9_]", base) else "_" + base
    name, k = base, 2
    while name in taken:
        name, k = f"{base}-{k}", k + 1
    taken.add(name)
    return name


def scene_name(path: Path) -> str:
    """A scene name (lowercase letters, digits, dashes) from a file name."""
    name = re.sub(r"[^a-z0-9]+", "-", path.stem.lower()).strip("-") or "gltf"
    return name if NAME_RE.match(name) else "gltf"


def _extensions(g: GltfFile, warnings: list[SceneIssue]) -> None:
    for i, ext in enumerate(g.doc.get("extensionsRequired", [])):
        if ext not in SUPPORTED_EXTENSIONS:
            reads = ", ".join(SUPPORTED_EXTENSIONS)
            raise g.error(pointer("extensionsRequired", i), f"the file requires extension {ext!r}, which lightgap "
                                                            f"does not read (it reads {reads})")
    ignored = [e for e in g.doc.get("extensionsUsed", []) if e not in SUPPORTED_EXTENSIONS]
    if ignored:
        warnings.append(SceneIssue(g.file, "/extensionsUsed", f"ignored extensions: {', '.join(ignored)} "
                                                              f"(lightgap reads {', '.join(SUPPORTED_EXTENSIONS)})"))


def _scene_index(g: GltfFile, options: GltfOptions) -> int:
    scenes = g.doc.get("scenes", [])
    if not scenes:
        raise g.error("/scenes", "the file has no scene to render (a glTF library of meshes only)")
    if options.scene is not None:
        if not 0 <= options.scene < len(scenes):
            raise GltfOptionError.single(g.file, "/scenes", f"--gltf-scene {options.scene}: the file has "
                                                            f"{len(scenes)} scene(s)")
        return options.scene
    return int(g.doc.get("scene", 0))


def _check_memory(g: GltfFile, placed: list[Placed]) -> None:
    """Refuse, before decoding, meshes that would need more memory than the limit (from accessor counts)."""
    meshes = {p.index: g.doc["nodes"][p.index]["mesh"] for p in placed if "mesh" in g.doc["nodes"][p.index]}
    sizes = []
    for mesh in meshes.values():
        counts = [primitive_counts(g, mesh, k) for k in range(len(g.doc["meshes"][mesh]["primitives"]))]
        sizes.append((limits.mesh_memory(sum(c[0] for c in counts), sum(c[1] for c in counts), True), mesh))
    total = sum(s for s, _ in sizes) * 2  # arrays held by the conversion, then by the scene
    over = limits.over_limit_text(total, "to read and render") if sizes else None
    if over is not None:
        biggest = max(sizes)[1]
        raise g.error(pointer("meshes", biggest), f"the scene's meshes would need {over}; use fewer triangles, "
                                                  f"or raise {limits.MEMORY_LIMIT_ENV}")


def _box(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) of an (N, 3) array, column by column (NumPy's ``min(axis=0)`` of an (N, 3) array is ~40× slower)."""
    columns = positions.T
    return np.array([c.min() for c in columns]), np.array([c.max() for c in columns])


class _Builder:
    """The state of one conversion: names taken, meshes and images held, warnings."""

    def __init__(self, g: GltfFile, options: GltfOptions, base_dir: Path) -> None:
        self.g, self.options, self.base_dir = g, options, base_dir
        self.name = Path(os.path.relpath(g.path, base_dir)).as_posix()  # the glTF file, as the table names it
        self.warnings: list[SceneIssue] = []
        self.meshes: dict[str, TriangleMesh] = {}
        self.images: dict[str, tuple[bytes, str]] = {}
        self.image_names: dict[int, dict[str, Any]] = {}
        self.materials: dict[Any, tuple[str, dict, int | None]] = {}
        self.material_names: set[str] = set()
        self.object_names: set[str] = set()

    def image_name(self, index: int) -> dict[str, Any]:
        """How the scene names image ``index``: its own file (relative to base_dir), or the glTF file's image."""
        if index not in self.image_names:
            data, suffix, name = self.g.image(index)  # an external one is read to check that it is there
            if name is not None:
                rel = os.path.relpath(self.g.path.parent / name, self.base_dir)
                self.image_names[index] = {"texture": Path(rel).as_posix()}
            else:
                self.images[image_key(self.name, index)] = (data, suffix)
                self.image_names[index] = {"texture": self.name, "image": index}
        return self.image_names[index]

    def material(self, index: int | None) -> tuple[str, int | None]:
        """(name, texture coordinate set) of glTF material ``index`` (None: the default material)."""
        if index not in self.materials:
            gname = "default" if index is None else self.g.doc["materials"][index].get("name", f"material{index}")
            name = _ident(gname, self.material_names, f"material{index}")
            table, texcoord = lecture_material(self.g, index, name, self.image_name, self.options.emission_scale,
                                               self.warnings)
            self.materials[index] = (name, table, texcoord)
        name, _, texcoord = self.materials[index]
        return name, texcoord

    def objects(self, placed: Placed) -> list[dict[str, Any]]:
        """The objects of a node's mesh, one per triangle primitive."""
        node = self.g.doc["nodes"][placed.index]
        if "skin" in node:
            self.warnings.append(SceneIssue(self.g.file, pointer("nodes", placed.index, "skin"),
                                            "skins are not applied (the mesh is drawn in its bind pose)"))
        mesh = node["mesh"]
        prims = self.g.doc["meshes"][mesh]["primitives"]
        out = []
        for k, p in enumerate(prims):
            mname, texcoord = self.material(p.get("material"))
            primitive = pointer("meshes", mesh, "primitives", k)
            key = mesh_key(self.name, primitive, texcoord)
            if key not in self.meshes:
                arrays = read_primitive(self.g, mesh, k, texcoord, self.warnings)
                if arrays is None:
                    continue
                self.meshes[key] = arrays
            label = placed.name if len(prims) == 1 else f"{placed.name}-{k}"
            obj = {"name": _ident(label, self.object_names, f"node{placed.index}"), "shape": "mesh",
                   "file": self.name, "primitive": primitive, "material": mname,
                   "smooth": self.meshes[key].normals is not None, "transform": {"matrix": placed.world.tolist()}}
            if texcoord is not None:
                obj["texcoord"] = texcoord
            out.append(obj)
        return out

    def bounds(self, objects: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
        """A world-space box around every object: its object-space box's corners, transformed."""
        lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
        boxes: dict[str, np.ndarray] = {}
        for o in objects:
            key = mesh_key(o["file"], o["primitive"], o.get("texcoord"))
            if key not in boxes:
                a, b = _box(self.meshes[key].positions)
                boxes[key] = np.array([[(a, b)[(k >> i) & 1][i] for i in range(3)] for k in range(8)])
            m = np.asarray(o["transform"]["matrix"])
            c = boxes[key] @ m[:3, :3].T + m[:3, 3]
            lo, hi = np.minimum(lo, c.min(axis=0)), np.maximum(hi, c.max(axis=0))
        if not np.isfinite(lo).all():
            lo, hi = np.full(3, -1.0), np.full(3, 1.0)
        return lo, hi


def _camera(b: _Builder, placed: list[Placed], bounds: tuple[np.ndarray, np.ndarray]) -> dict[str, Any]:
    g, options = b.g, b.options
    cams = [p for p in placed if "camera" in g.doc["nodes"][p.index]]
    if options.camera is not None:
        return camera_table(g, _named_camera(g, cams, options.camera), options.width, options.height)
    perspective = [p for p in cams if g.doc["cameras"][g.doc["nodes"][p.index]["camera"]]["type"] == "perspective"]
    if perspective:
        return camera_table(g, perspective[0], options.width, options.height)
    if cams:  # orthographic ones only: refused with their name
        return camera_table(g, cams[0], options.width, options.height)
    b.warnings.append(SceneIssue(g.file, "/cameras", "the scene has no camera: a default camera frames its "
                                                     "bounding box from the front (+z)"))
    return default_camera(*bounds, options.width, options.height)


def _named_camera(g: GltfFile, cams: list[Placed], name: str) -> Placed:
    """The first of ``cams`` whose node or camera is called ``name``; GltfOptionError if none is."""
    for p in cams:
        node = g.doc["nodes"][p.index]
        if name in (node.get("name"), g.doc["cameras"][node["camera"]].get("name")):
            return p
    names = [g.doc["nodes"][p.index].get("name") or f"node{p.index}" for p in cams]
    raise GltfOptionError.single(g.file, "/cameras", f"--camera {name!r}: no camera of that name in the scene; "
                                                     f"its cameras: {', '.join(names) or 'none'}")


def option_problem(path: str | os.PathLike[str], options: GltfOptions) -> GltfOptionError | None:
    """Why ``options`` do not fit the file (``--gltf-scene``, ``--camera``), or None.

    Only the file, its JSON and its node graph are read (no mesh is decoded),
    so a batch can refuse a camera that a file lacks before it renders
    anything. A file that does not read is None here: its problems are
    reported where it is loaded.
    """
    if options.scene is None and options.camera is None:
        return None
    try:
        g = read_gltf_file(path)
        index = _scene_index(g, options)
        placed = placed_nodes(g, index)
        if options.camera is not None:
            _named_camera(g, [p for p in placed if "camera" in g.doc["nodes"][p.index]], options.camera)
    except GltfOptionError as e:
        return e
    except SceneError:
        return None
    return None


def convert(path: str | os.PathLike[str], options: GltfOptions | None = None, *,
            base_dir: Path | None = None) -> Converted:
    """Convert a ``.gltf`` / ``.glb`` file (module notes).

    Parameters
    ----------
    path : path-like
    options : GltfOptions, optional
    base_dir : Path, optional
        The directory the table's file names are relative to (default: the file's).

    Raises
    ------
    SceneError
        Every problem at its JSON pointer: the file, its JSON, its buffers,
        accessors, nodes, materials, cameras and lights.
    """
    options = options or GltfOptions()
    g = read_gltf_file(path)
    base_dir = Path(base_dir) if base_dir is not None else g.path.parent
    b = _Builder(g, options, base_dir)
    _extensions(g, b.warnings)
    placed = placed_nodes(g, _scene_index(g, options))
    _check_memory(g, placed)
    objects = [o for p in placed if "mesh" in g.doc["nodes"][p.index] for o in b.objects(p)]
    bounds = b.bounds(objects)
    light_names: set[str] = set()
    lights: list[dict[str, Any]] = []
    for p in placed:
        ext = g.doc["nodes"][p.index].get("extensions", {}).get("KHR_lights_punctual")
        if ext is not None:
            light = g.doc["extensions"]["KHR_lights_punctual"]["lights"][ext["light"]]
            name = _ident(light.get("name") or p.name, light_names, f"light{len(lights)}")
            lights.append(light_table(g, p, name, options.light_scale, bounds, b.warnings))
    camera = _camera(b, placed, bounds)
    if not lights:
        lights = _no_lights(b, camera, bounds)
    index = _scene_index(g, options)
    ours = g.doc["scenes"][index].get("extras", {})
    ours = ours.get("lightgap", {}) if isinstance(ours, dict) else {}
    data = {"name": scene_name(g.path),
            "description": ours.get("description", f"{g.path.name} (glTF 2.0, scene {index}), imported by lightgap"),
            "camera": camera, "materials": {name: table for name, table, _ in b.materials.values()},
            "objects": objects, "lights": lights}
    if "render" in ours:
        data["render"] = ours["render"]
    return Converted(data, Resources(b.meshes, b.images, g.geometry_sha256()), b.warnings)


def _no_lights(b: _Builder, camera: dict[str, Any], bounds: tuple[np.ndarray, np.ndarray]) -> list[dict[str, Any]]:
    """A scene without lights: a warning, and the default light if asked for (a point light above the camera)."""
    if not b.options.default_light:
        b.warnings.append(SceneIssue(b.g.file, "/extensions/KHR_lights_punctual", "the scene has no "
                                     "KHR_lights_punctual lights: every image is black (--default-light adds one)"))
        return []
    origin = np.asarray(camera["origin"])
    radius = float(np.linalg.norm(bounds[1] - bounds[0])) / 2
    position = origin + np.asarray(camera["up"]) * 0.25 * radius
    d2 = float(np.sum((position - (bounds[0] + bounds[1]) / 2) ** 2))
    b.warnings.append(SceneIssue(b.g.file, "/extensions/KHR_lights_punctual", "the scene has no lights: a default "
                                 "point light near the camera gives 1 W/m² at the scene's centre"))
    return [{"type": "point", "name": "default-light", "position": position.tolist(), "intensity": [d2] * 3}]

