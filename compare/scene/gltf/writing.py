"""``lightgap import``: a glTF file written as an editable TOML scene, with its meshes and images beside it.

The TOML is the table :func:`~compare.scene.gltf.convert.convert` makes, its
references into the glTF file replaced by files of their own beside the TOML:
each primitive a binary PLY file (float32 positions, normals and ``u``/``v``, as
the glTF file holds them, so the same mesh is read back), each embedded image
the PNG or JPEG bytes the glTF file holds; external images stay where they
are. Read back it renders bit for bit as the glTF file read directly does.
The scene is validated before anything is written; every file is written
atomically, the TOML last.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import tomllib
from pathlib import Path
from typing import Any

from ...atomic import write_bytes_atomic, write_text_atomic
from ...geometry import ply_bytes
from ..model import Scene
from ..validate import scene_from_dict
from .convert import Converted, GltfOptions, convert
from .sources import PRIMITIVE_RE, image_key, mesh_key

__all__ = ["file_layout", "toml_text", "write_scene"]


_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k)


def _value(v: Any) -> str:
    """A TOML value on one line: floats exactly (repr), strings as JSON writes them (valid TOML basic strings)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"{v} has no TOML form in a scene (values are finite)")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    return "[" + ", ".join(_value(x) for x in v) + "]"


def toml_text(data: dict[str, Any]) -> str:
    """The scene table as TOML in the README's layout: top keys, ``[camera]``, ``[materials.NAME]``,
    ``[[objects]]``, ``[[lights]]`` (nested tables inline); it reads back as ``data``, exactly."""
    empty = (dict, list)  # top keys: values, and the empty tables and lists (a scene without lights)
    lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, empty) or not v]
    for k, v in data.items():
        if isinstance(v, dict) and v and k != "materials":
            lines += ["", f"[{_key(k)}]", *(f"{_key(a)} = {_value(b)}" for a, b in v.items())]
    for name, table in data.get("materials", {}).items():
        lines += ["", f"[materials.{_key(name)}]", *(f"{_key(a)} = {_value(b)}" for a, b in table.items())]
    for k, v in data.items():
        if isinstance(v, list):
            for item in v:
                lines += ["", f"[[{_key(k)}]]", *(f"{_key(a)} = {_value(b)}" for a, b in item.items())]
    text = "\n".join(lines) + "\n"
    if tomllib.loads(text) != data:
        raise AssertionError("the TOML written does not read back as the scene (a bug in toml_text)")
    return text


def _header(source: Path) -> str:
    return (f"# Imported from {source.name} by `lightgap import` (glTF 2.0 → lightgap; docs/design.md §8).\n"
            "# Edit freely: the materials are the lecture's uniforms, the lights are in W/sr, W/m², W·m⁻²·sr⁻¹.\n\n")


def file_layout(conv: Converted, stem: str) -> tuple[dict[str, Any], dict[str, bytes]]:
    """The table with files of its own instead of references into the glTF file, and those files' bytes.

    Meshes become ``STEM.meshes/meshM-P[-uvT].ply``, embedded images
    ``STEM.textures/imageI.png`` (or ``.jpg``), relative to the TOML.
    """
    data = copy.deepcopy(conv.data)
    files: dict[str, bytes] = {}
    for obj in data["objects"]:
        m = PRIMITIVE_RE.match(obj.pop("primitive"))
        assert m is not None  # convert names primitives by their pointers
        texcoord = obj.pop("texcoord", None)
        key = mesh_key(obj["file"], m.group(0), texcoord)
        name = f"{stem}.meshes/mesh{m.group(1)}-{m.group(2)}" + ("" if texcoord is None else f"-uv{texcoord}") + ".ply"
        if name not in files:
            files[name] = ply_bytes(conv.resources.meshes[key])
        obj["file"] = name
    for table in data["materials"].values():
        for colour in ("color_diffuse", "color_specular"):
            tex = table.get(colour)
            if isinstance(tex, dict) and "image" in tex:
                data_bytes, suffix = conv.resources.images[image_key(tex["texture"], tex["image"])]
                name = f"{stem}.textures/image{tex.pop('image')}{suffix}"
                files[name] = data_bytes
                tex["texture"] = name
    return data, files


def write_scene(source: Path, out: Path, options: GltfOptions | None = None) -> tuple[Scene, list[Path]]:
    """Convert ``source`` and write ``out`` (TOML), its meshes and embedded images beside it.

    Returns the scene as validated (the one the TOML reads) and the paths
    written.

    Raises
    ------
    SceneError
        The glTF file is invalid (nothing is written).
    OSError
        A file could not be written (naming it).
    """
    out = Path(out)
    conv = convert(source, options, base_dir=out.parent)
    scene = scene_from_dict(conv.data, source=out, base_dir=out.parent, resources=conv.resources)
    data, files = file_layout(conv, out.stem)
    written = []
    for name, content in files.items():
        target = out.parent / name
        write_bytes_atomic(target, content)
        written.append(target)
    write_text_atomic(out, _header(source) + toml_text(data))
    written.append(out)
    return dataclasses.replace(scene, warnings=tuple(conv.warnings) + scene.warnings), written
