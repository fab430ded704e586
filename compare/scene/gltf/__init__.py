"""glTF 2.0 files as lightgap scenes: read directly, or imported into an editable TOML scene (docs/design.md §8).

``lightgap run scene.glb`` reads the file through :func:`load_gltf` (what
:func:`compare.scene.load_scene` does for a ``.gltf`` or ``.glb`` file, with
the options of ``--gltf-scene``, ``--camera``, ``--light-scale``,
``--emission-scale`` and ``--default-light``: :mod:`.arguments`);
``lightgap import scene.glb --out scene.toml`` writes, through
:func:`import_gltf`, the same scene as a TOML file with its meshes (binary PLY)
and embedded images beside it: it renders identically, and its materials and
lights can be edited in the format the README describes.

The file is read with pygltflib (its GLB container and object model), after
every property lightgap reads has been checked (:mod:`.schema`); every
problem is ``FILE: /json/pointer: message``.

==================  ===========================================================
module              what it is for
==================  ===========================================================
``schema``          the JSON types, ranges and references, checked first
``container``       the ``.gltf`` / ``.glb`` file, its buffers and images
``accessors``       accessors decoded into arrays, byte ranges checked
``graph``           the scene's nodes and their world matrices
``meshes``          primitives as triangles (strips, fans), normals, UVs
``materials``       pbrMetallicRoughness → the lecture's Blinn-Phong
``views``           cameras and KHR_lights_punctual lights
``convert``         the whole file as a scene table and its resources
``writing``         the TOML, PLY and image files ``lightgap import`` writes
``arguments``       the glTF flags of ``import``, ``run``, ``render``, ``validate``
==================  ===========================================================
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from ..model import Scene
from ..validate import scene_from_dict
from .convert import SUPPORTED_EXTENSIONS, Converted, GltfOptionError, GltfOptions, convert, option_problem
from .views import PHOTOMETRIC_SCALE

__all__ = ["GLTF_SUFFIXES", "PHOTOMETRIC_SCALE", "SUPPORTED_EXTENSIONS", "Converted", "GltfOptionError",
           "GltfOptions", "convert", "import_gltf", "is_gltf", "load_gltf", "option_problem"]

#: File suffixes read as glTF 2.0.
GLTF_SUFFIXES = (".gltf", ".glb")


def is_gltf(path: str | os.PathLike[str]) -> bool:
    """Whether the file name is a glTF file's (``.gltf``, ``.glb``)."""
    return Path(os.fsdecode(path)).suffix.lower() in GLTF_SUFFIXES


def load_gltf(path: str | os.PathLike[str], options: GltfOptions | None = None) -> Scene:
    """A glTF file as a validated :class:`Scene`; its meshes and embedded images are held in ``scene.resources``.

    The conversion's warnings (ignored extensions, unmodelled material
    properties, a default camera) come first in ``scene.warnings``.

    Raises
    ------
    SceneError
        ``FILE: /json/pointer: message`` for each problem.
    """
    path = Path(os.fsdecode(path))
    conv = convert(path, options)
    scene = scene_from_dict(conv.data, source=path, base_dir=path.parent, resources=conv.resources)
    return dataclasses.replace(scene, warnings=tuple(conv.warnings) + scene.warnings)


def import_gltf(path: str | os.PathLike[str], out: str | os.PathLike[str],
                options: GltfOptions | None = None) -> tuple[Scene, list[Path]]:
    """Write the glTF file as a TOML scene ``out`` (meshes and embedded images beside it); returns the scene
    as the written TOML reads, and the files written. See :mod:`.writing`.
    """
    from .writing import write_scene

    return write_scene(Path(os.fsdecode(path)), Path(os.fsdecode(out)), options)
