"""The glTF options of the command line, defined once for ``lightgap import``, ``run``, ``render`` and ``validate``.

``--gltf-scene``, ``--camera``, ``--light-scale``, ``--emission-scale`` and
``--default-light`` say how a ``.gltf`` / ``.glb`` file becomes a scene
(:class:`~compare.scene.gltf.GltfOptions`); a TOML scene is not affected by
them. :func:`add_gltf_arguments` adds them to a parser (as a group of its
help), :func:`gltf_options` makes the options of parsed arguments, checked.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from collections.abc import Iterable

from . import is_gltf
from .convert import GltfOptions
from .views import PHOTOMETRIC_SCALE

__all__ = ["GLTF_FLAGS", "add_gltf_arguments", "given_gltf_flags", "gltf_options"]

#: Each glTF flag → the argparse destination of its value.
GLTF_FLAGS = {"--gltf-scene": "gltf_scene", "--camera": "camera", "--light-scale": "light_scale",
              "--emission-scale": "emission_scale", "--default-light": "default_light"}
#: Largest ``--light-scale`` / ``--emission-scale`` (watts per lumen).
SCALE_MAX = 1e15


def add_gltf_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the glTF flags to ``parser`` (unset, each is :class:`GltfOptions`' default)."""
    group = parser.add_argument_group("glTF input", "how a glTF 2.0 file (.gltf, .glb) becomes a scene; TOML "
                                                    "scenes are not affected")
    group.add_argument("--gltf-scene", type=int, default=None, metavar="N",
                       help="the glTF scene, by its index (default: the file's own scene, else the first)")
    group.add_argument("--camera", default=None, metavar="NAME",
                       help="the camera, by its node's or its own name (default: the first perspective camera; "
                            "none in the file: one framing the scene, announced)")
    group.add_argument("--light-scale", type=float, default=None, metavar="W_PER_LM",
                       help="watts per lumen for the lights' candela and lux (default 1/683); "
                            "the lights' radiance scales with it")
    group.add_argument("--emission-scale", type=float, default=None, metavar="W_PER_LM",
                       help="watts per lumen for emissive materials' nits (default 1/683)")
    group.add_argument("--default-light", action="store_true", default=False,
                       help="add a point light near the camera when the file has no lights")


def given_gltf_flags(args: argparse.Namespace) -> list[str]:
    """The glTF flags set on the command line (in :data:`GLTF_FLAGS` order)."""
    return [flag for flag, dest in GLTF_FLAGS.items() if getattr(args, dest, None) not in (None, False)]


def gltf_options(args: argparse.Namespace, files: Iterable[str | os.PathLike[str]] | None = None, *,
                 width: int | None = None, height: int | None = None) -> GltfOptions:
    """The :class:`GltfOptions` of parsed arguments (``width``, ``height``: where the command has them; None: the
    defaults, 320 pixels wide and the camera's aspect ratio).

    ``files``, where given, are the scene files the command reads: a glTF flag
    set when none of them is a glTF file is an error (it would change nothing).

    Raises
    ------
    ValueError
        ``--light-scale: -1 is out of range; expected a number >= 0`` (likewise
        ``--emission-scale``; ``--gltf-scene`` must be >= 0), or
        ``--camera: ... no glTF file`` (above).
    """
    given = given_gltf_flags(args)
    if files is not None and given and not any(is_gltf(f) for f in files):
        raise ValueError(f"{', '.join(given)}: {'this option is' if len(given) == 1 else 'these options are'} "
                         "for glTF files (.gltf, .glb), and no scene given is one (TOML scenes do not take them)")
    scene = getattr(args, "gltf_scene", None)
    if scene is not None and scene < 0:
        raise ValueError(f"--gltf-scene: {scene} is out of range; expected an index >= 0")
    light_scale, emission_scale = (_scale(args, flag) for flag in ("--light-scale", "--emission-scale"))
    options = GltfOptions(scene=scene, camera=getattr(args, "camera", None), height=height,
                          light_scale=light_scale, emission_scale=emission_scale,
                          default_light=bool(getattr(args, "default_light", False)))
    return options if width is None else dataclasses.replace(options, width=width)


def _scale(args: argparse.Namespace, flag: str) -> float:
    """The watts per lumen of ``--light-scale`` or ``--emission-scale`` (unset: 1/683), checked."""
    value = getattr(args, GLTF_FLAGS[flag], None)
    value = PHOTOMETRIC_SCALE if value is None else float(value)
    if not (math.isfinite(value) and 0 <= value < SCALE_MAX):
        raise ValueError(f"{flag}: {value} is out of range; expected a number >= 0")
    return value
