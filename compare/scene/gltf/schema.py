"""The part of the glTF 2.0 JSON schema lightgap reads, checked before anything is decoded.

Every property the importer reads is checked here for its JSON type, its
range and, for references (``"mesh": 3``), that the array it indexes has
that element; a problem is a :class:`~compare.errors.SceneIssue` at the
value's JSON pointer (``/meshes/0/primitives/0/indices: expected an integer
index, found 'x' (str)``). Only a checked document is handed to pygltflib's
object model: pygltflib converts values to the types it expects without a
word (``1.5`` becomes mesh 1), so the checks must come first.

A spec is one of:

=========================  ===================================================
``("int", lo, hi)``        an integer (not a boolean) in [lo, hi] (None: open)
``("num", lo, hi)``        a finite number in [lo, hi]
``"bool"``, ``"str"``      a boolean, a string
``("enum", values)``       one of the values
``("ref", "meshes")``      an integer index of the top-level array ``meshes``
                           (``"extensions/KHR_lights_punctual/lights"`` for the
                           lights)
``("nums", n)``            an array of n finite numbers
``("list", spec, min)``    an array of at least ``min`` items, each ``spec``
``("map", spec)``          an object whose every value is ``spec`` (attributes)
``("obj", name)``          an object of the kind ``name`` of :data:`KINDS`
=========================  ===================================================
"""

from __future__ import annotations

import math
from typing import Any

from ...errors import SceneIssue
from ..messages import describe

__all__ = ["KINDS", "check_document", "pointer"]

_U = (0, None)  # an unsigned integer

_TEXTURE_INFO = {"index": ("ref", "textures"), "texCoord": ("int", *_U), "extensions": ("obj", "any"),
                 "scale": ("num", None, None), "strength": ("num", None, None)}

#: kind → property → spec (module notes); ``required`` lists what must be there.
KINDS: dict[str, dict[str, Any]] = {
    "any": {},
    "root": {
        "asset": ("obj", "asset"), "scene": ("ref", "scenes"), "scenes": ("list", ("obj", "scene"), 0),
        "nodes": ("list", ("obj", "node"), 0), "meshes": ("list", ("obj", "mesh"), 0),
        "accessors": ("list", ("obj", "accessor"), 0), "bufferViews": ("list", ("obj", "bufferView"), 0),
        "buffers": ("list", ("obj", "buffer"), 0), "materials": ("list", ("obj", "material"), 0),
        "textures": ("list", ("obj", "texture"), 0), "images": ("list", ("obj", "image"), 0),
        "samplers": ("list", ("obj", "sampler"), 0), "cameras": ("list", ("obj", "camera"), 0),
        "extensionsUsed": ("list", "str", 0), "extensionsRequired": ("list", "str", 0),
        "extensions": ("obj", "root_extensions"), "skins": ("list", ("obj", "any"), 0),
        "animations": ("list", ("obj", "any"), 0),
        "required": ("asset",),
    },
    "asset": {"version": "str", "minVersion": "str", "required": ("version",)},
    "root_extensions": {"KHR_lights_punctual": ("obj", "lights_ext")},
    "lights_ext": {"lights": ("list", ("obj", "light"), 0), "required": ("lights",)},
    "light": {"type": ("enum", ("point", "spot", "directional")), "color": ("nums", 3),
              "intensity": ("num", 0.0, None), "range": ("num", 0.0, None), "spot": ("obj", "spot"),
              "name": "str", "required": ("type",)},
    "spot": {"innerConeAngle": ("num", 0.0, math.pi / 2), "outerConeAngle": ("num", 0.0, math.pi / 2)},
    "scene": {"nodes": ("list", ("ref", "nodes"), 0), "name": "str"},
    "node": {"children": ("list", ("ref", "nodes"), 0), "mesh": ("ref", "meshes"), "camera": ("ref", "cameras"),
             "matrix": ("nums", 16), "translation": ("nums", 3), "rotation": ("nums", 4), "scale": ("nums", 3),
             "name": "str", "skin": ("int", *_U), "weights": ("list", ("num", None, None), 0),
             "extensions": ("obj", "node_extensions")},
    "node_extensions": {"KHR_lights_punctual": ("obj", "node_light")},
    "node_light": {"light": ("ref", "extensions/KHR_lights_punctual/lights"), "required": ("light",)},
    "mesh": {"primitives": ("list", ("obj", "primitive"), 1), "name": "str", "required": ("primitives",)},
    "primitive": {"attributes": ("map", ("ref", "accessors")), "indices": ("ref", "accessors"),
                  "material": ("ref", "materials"), "mode": ("int", 0, 6), "targets": ("list", ("obj", "any"), 0),
                  "extensions": ("obj", "any"), "required": ("attributes",)},
    "accessor": {"bufferView": ("ref", "bufferViews"), "byteOffset": ("int", *_U),
                 "componentType": ("enum", (5120, 5121, 5122, 5123, 5125, 5126)), "normalized": "bool",
                 "count": ("int", 1, None), "type": ("enum", ("SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3",
                                                              "MAT4")),
                 "sparse": ("obj", "sparse"), "max": ("list", ("num", None, None), 1),
                 "min": ("list", ("num", None, None), 1), "name": "str",
                 "required": ("componentType", "count", "type")},
    "sparse": {"count": ("int", 1, None), "indices": ("obj", "sparse_indices"), "values": ("obj", "sparse_values"),
               "required": ("count", "indices", "values")},
    "sparse_indices": {"bufferView": ("ref", "bufferViews"), "byteOffset": ("int", *_U),
                       "componentType": ("enum", (5121, 5123, 5125)), "required": ("bufferView", "componentType")},
    "sparse_values": {"bufferView": ("ref", "bufferViews"), "byteOffset": ("int", *_U), "required": ("bufferView",)},
    "bufferView": {"buffer": ("ref", "buffers"), "byteOffset": ("int", *_U), "byteLength": ("int", 1, None),
                   "byteStride": ("int", 4, 252), "target": ("int", *_U), "name": "str",
                   "required": ("buffer", "byteLength")},
    "buffer": {"uri": "str", "byteLength": ("int", 1, None), "name": "str", "required": ("byteLength",)},
    "material": {"pbrMetallicRoughness": ("obj", "pbr"), "normalTexture": ("obj", "texture_info"),
                 "occlusionTexture": ("obj", "texture_info"), "emissiveTexture": ("obj", "texture_info"),
                 "emissiveFactor": ("nums", 3), "alphaMode": ("enum", ("OPAQUE", "MASK", "BLEND")),
                 "alphaCutoff": ("num", 0.0, None), "doubleSided": "bool", "name": "str",
                 "extensions": ("obj", "material_extensions")},
    "material_extensions": {"KHR_materials_emissive_strength": ("obj", "emissive_strength")},
    "emissive_strength": {"emissiveStrength": ("num", 0.0, None)},
    "pbr": {"baseColorFactor": ("nums", 4), "baseColorTexture": ("obj", "texture_info"),
            "metallicFactor": ("num", 0.0, 1.0), "roughnessFactor": ("num", 0.0, 1.0),
            "metallicRoughnessTexture": ("obj", "texture_info")},
    "texture_info": {**_TEXTURE_INFO, "required": ("index",)},
    "texture": {"sampler": ("ref", "samplers"), "source": ("ref", "images"), "name": "str",
                "extensions": ("obj", "any")},
    "image": {"uri": "str", "mimeType": "str", "bufferView": ("ref", "bufferViews"), "name": "str"},
    "sampler": {"magFilter": ("enum", (9728, 9729)), "minFilter": ("enum", (9728, 9729, 9984, 9985, 9986, 9987)),
                "wrapS": ("enum", (33071, 33648, 10497)), "wrapT": ("enum", (33071, 33648, 10497)), "name": "str"},
    "camera": {"type": ("enum", ("perspective", "orthographic")), "perspective": ("obj", "perspective"),
               "orthographic": ("obj", "orthographic"), "name": "str", "required": ("type",)},
    "perspective": {"yfov": ("num", 0.0, math.pi), "aspectRatio": ("num", 0.0, None), "znear": ("num", 0.0, None),
                    "zfar": ("num", 0.0, None), "required": ("yfov", "znear")},
    "orthographic": {"xmag": ("num", None, None), "ymag": ("num", None, None), "znear": ("num", 0.0, None),
                     "zfar": ("num", 0.0, None)},
    # a scene's extras.lightgap (the only extras read; module notes of .convert): every key known
    "lightgap_extras": {"description": "str", "render": ("obj", "any")},
}


def pointer(*parts: str | int) -> str:
    """A JSON pointer (RFC 6901) from its reference tokens: ``pointer("meshes", 0)`` → ``/meshes/0``."""
    return "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in parts)


def _array_at(root: dict, path: str) -> list | None:
    node: Any = root
    for key in path.split("/"):
        node = node.get(key) if isinstance(node, dict) else None
    return node if isinstance(node, list) else None


def _check(issues: list[SceneIssue], file: str, root: dict, value: Any, spec: Any, ptr: str) -> bool:
    """Whether ``value`` (at ``ptr``) is what ``spec`` says; an issue for each problem found in it."""
    def bad(message: str) -> bool:
        issues.append(SceneIssue(file, ptr, message))
        return False

    kind = spec if isinstance(spec, str) else spec[0]
    is_int = isinstance(value, int) and not isinstance(value, bool)
    is_num = (is_int or isinstance(value, float)) and not isinstance(value, bool)
    if kind == "bool":
        return isinstance(value, bool) or bad(f"expected true or false, found {describe(value)}")
    if kind == "str":
        return isinstance(value, str) or bad(f"expected a string, found {describe(value)}")
    if kind == "enum":
        return value in spec[1] and type(value) is type(spec[1][0]) or \
            bad(f"{describe(value)} is not one of: {', '.join(map(str, spec[1]))}")
    if kind in ("int", "num"):
        if not (is_int if kind == "int" else is_num) or (kind == "num" and not math.isfinite(value)):
            return bad(f"expected {'an integer' if kind == 'int' else 'a finite number'}, found {describe(value)}")
        lo, hi = spec[1], spec[2]
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            return bad(f"{value} is out of range; expected [{'-inf' if lo is None else lo}, "
                       f"{'inf' if hi is None else hi}]")
        return True
    if kind == "ref":
        target = _array_at(root, spec[1])
        if not is_int:
            return bad(f"expected an integer index into /{spec[1]}, found {describe(value)}")
        size = 0 if target is None else len(target)
        return 0 <= value < size or bad(f"index {value} out of range: /{spec[1]} has {size} "
                                        f"element{'' if size == 1 else 's'}")
    if kind == "nums":
        if not isinstance(value, list) or len(value) != spec[1]:
            return bad(f"expected an array of {spec[1]} numbers, found {describe(value)}")
        return all([_check(issues, file, root, x, ("num", None, None), f"{ptr}/{i}") for i, x in enumerate(value)])
    if kind == "list":
        if not isinstance(value, list):
            return bad(f"expected an array, found {describe(value)}")
        if len(value) < spec[2]:
            return bad(f"expected at least {spec[2]} element{'' if spec[2] == 1 else 's'}, found none")
        return all([_check(issues, file, root, x, spec[1], f"{ptr}/{i}") for i, x in enumerate(value)])
    if kind == "map":
        if not isinstance(value, dict):
            return bad(f"expected an object, found {describe(value)}")
        return all([_check(issues, file, root, x, spec[1], ptr + pointer(k)) for k, x in value.items()])
    # an object of a kind
    if not isinstance(value, dict):
        return bad(f"expected an object, found {describe(value)}")
    props = KINDS[spec[1]]
    ok = True
    for key in props.get("required", ()):
        if key not in value:
            ok = bad(f"required property {key!r} is missing")
    for key, sub in props.items():
        if key != "required" and key in value:
            ok = _check(issues, file, root, value[key], sub, ptr + pointer(key)) and ok
    return ok


def check_document(file: str, doc: Any) -> list[SceneIssue]:
    """Every problem of a parsed glTF JSON document with the properties lightgap reads (module notes)."""
    issues: list[SceneIssue] = []
    if not isinstance(doc, dict):
        return [SceneIssue(file, "", f"the glTF JSON is not an object but {describe(doc)}")]
    _check(issues, file, doc, doc, ("obj", "root"), "")
    scenes = doc.get("scenes")
    for i, scene in enumerate(scenes if isinstance(scenes, list) else []):
        extras = scene.get("extras") if isinstance(scene, dict) else None
        if isinstance(extras, dict) and "lightgap" in extras:  # other applications' extras are theirs
            ptr = pointer("scenes", i, "extras", "lightgap")
            if _check(issues, file, doc, extras["lightgap"], ("obj", "lightgap_extras"), ptr):
                known = KINDS["lightgap_extras"]
                issues += [SceneIssue(file, ptr + pointer(k), f"unknown key {k!r}; known: {', '.join(known)}")
                           for k in extras["lightgap"] if k not in known]
    version = doc.get("asset", {}).get("version") if isinstance(doc.get("asset"), dict) else None
    if isinstance(version, str) and not version.startswith("2."):
        issues.append(SceneIssue(file, "/asset/version", f"glTF {version!r} is not glTF 2.x"))
    return issues
