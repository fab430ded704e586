"""glTF 2.0 files written from arrays with pygltflib: the scenes of ``tools/make_gltf_scenes.py``, the tests' files.

:class:`GltfBuilder` collects meshes (one buffer view per attribute),
materials, textures (PNG bytes embedded in the buffer, or an external file),
nodes with their transforms, cameras and ``KHR_lights_punctual`` lights, and
writes a ``.glb`` (one BIN chunk) or a ``.gltf`` with its buffer as a ``.bin``
file beside it. It writes what the importer reads; it checks nothing (the
tests write broken files with it too).
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["GltfBuilder", "pack_glb", "png_bytes"]

_FLOAT, _UINT = 5126, 5125


def png_bytes(rgb: npt.ArrayLike) -> bytes:
    """An 8-bit RGB PNG of an (H, W, 3) uint8 array (Pillow)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb, dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


class GltfBuilder:
    """A glTF document being built (its JSON as a dict, ``doc``, and its binary buffer)."""

    def __init__(self) -> None:
        self.doc: dict[str, Any] = {"asset": {"version": "2.0", "generator": "lightgap GltfBuilder"},
                                    "scenes": [{"nodes": []}], "scene": 0, "nodes": [], "meshes": [],
                                    "accessors": [], "bufferViews": [], "buffers": [], "materials": []}
        self.blob = bytearray()

    def _view(self, data: bytes, target: int | None = None) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        view: dict[str, Any] = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.blob.extend(data)
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, values: npt.ArrayLike, kind: str, component: int = _FLOAT, target: int | None = None,
                 **extra: Any) -> int:
        """An accessor of ``values`` (float32 or uint32 by ``component``), with min/max for floats."""
        dtype = np.float32 if component == _FLOAT else np.uint32
        a = np.ascontiguousarray(np.asarray(values, dtype=dtype))
        acc: dict[str, Any] = {"bufferView": self._view(a.tobytes(), target), "componentType": component,
                               "count": int(a.shape[0]), "type": kind, **extra}
        if component == _FLOAT and a.size:
            flat = a.reshape(a.shape[0], -1)
            acc["min"], acc["max"] = flat.min(axis=0).tolist(), flat.max(axis=0).tolist()
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    def mesh(self, positions: npt.ArrayLike, faces: npt.ArrayLike | None = None, *,
             normals: npt.ArrayLike | None = None, uvs: npt.ArrayLike | None = None, material: int | None = None,
             mode: int = 4, name: str = "") -> int:
        """A mesh of one primitive (add more with :meth:`primitive`); returns its index."""
        self.doc["meshes"].append({"primitives": [], **({"name": name} if name else {})})
        index = len(self.doc["meshes"]) - 1
        self.primitive(index, positions, faces, normals=normals, uvs=uvs, material=material, mode=mode)
        return index

    def primitive(self, mesh: int, positions: npt.ArrayLike, faces: npt.ArrayLike | None = None, *,
                  normals: npt.ArrayLike | None = None, uvs: npt.ArrayLike | None = None, material: int | None = None,
                  mode: int = 4) -> None:
        attrs = {"POSITION": self.accessor(positions, "VEC3", target=34962)}
        if normals is not None:
            attrs["NORMAL"] = self.accessor(normals, "VEC3", target=34962)
        if uvs is not None:
            attrs["TEXCOORD_0"] = self.accessor(uvs, "VEC2", target=34962)
        prim: dict[str, Any] = {"attributes": attrs, "mode": mode}
        if faces is not None:
            prim["indices"] = self.accessor(np.asarray(faces).reshape(-1), "SCALAR", _UINT, target=34963)
        if material is not None:
            prim["material"] = material
        self.doc["meshes"][mesh]["primitives"].append(prim)

    def image(self, png: bytes | None = None, *, uri: str | None = None) -> int:
        """An image embedded (PNG bytes in the buffer) or external (``uri``); returns its index."""
        self.doc.setdefault("images", []).append(
            {"uri": uri} if uri is not None else {"bufferView": self._view(png or b""), "mimeType": "image/png"})
        return len(self.doc["images"]) - 1

    def texture(self, image: int, *, wrap: tuple[int, int] = (10497, 10497), mag_filter: int = 9729) -> int:
        self.doc.setdefault("samplers", []).append({"wrapS": wrap[0], "wrapT": wrap[1], "magFilter": mag_filter})
        self.doc.setdefault("textures", []).append({"source": image, "sampler": len(self.doc["samplers"]) - 1})
        return len(self.doc["textures"]) - 1

    def material(self, name: str, base: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0), *, metallic: float = 0.0,
                 roughness: float = 0.5, texture: int | None = None, **extra: Any) -> int:
        pbr: dict[str, Any] = {"baseColorFactor": list(base), "metallicFactor": metallic, "roughnessFactor": roughness}
        if texture is not None:
            pbr["baseColorTexture"] = {"index": texture}
        self.doc["materials"].append({"name": name, "pbrMetallicRoughness": pbr, **extra})
        return len(self.doc["materials"]) - 1

    def node(self, *, parent: int | None = None, **props: Any) -> int:
        """A node (``mesh``, ``camera``, ``matrix``, ``translation``, ``rotation``, ``scale``, ``name``, ...)."""
        self.doc["nodes"].append({k: v for k, v in props.items() if v is not None})
        index = len(self.doc["nodes"]) - 1
        if parent is None:
            self.doc["scenes"][0]["nodes"].append(index)
        else:
            self.doc["nodes"][parent].setdefault("children", []).append(index)
        return index

    def camera(self, yfov: float, *, aspect: float | None = None, znear: float = 0.05, zfar: float | None = None,
               name: str = "camera") -> int:
        p: dict[str, Any] = {"yfov": yfov, "znear": znear}
        if aspect is not None:
            p["aspectRatio"] = aspect
        if zfar is not None:
            p["zfar"] = zfar
        self.doc.setdefault("cameras", []).append({"type": "perspective", "perspective": p, "name": name})
        return len(self.doc["cameras"]) - 1

    def light(self, kind: str, intensity: float, *, color: tuple[float, float, float] = (1.0, 1.0, 1.0),
              name: str = "", **spot: float) -> int:
        """A KHR_lights_punctual light (put it on a node with ``node(extensions=...)``); returns its index."""
        ext = self.doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})
        light: dict[str, Any] = {"type": kind, "intensity": intensity, "color": list(color)}
        if name:
            light["name"] = name
        if spot:
            light["spot"] = dict(spot)
        ext["lights"].append(light)
        used = self.doc.setdefault("extensionsUsed", [])
        if "KHR_lights_punctual" not in used:
            used.append("KHR_lights_punctual")
        return len(ext["lights"]) - 1

    @staticmethod
    def light_on(light: int) -> dict[str, Any]:
        """A node's ``extensions`` that put light ``light`` on it."""
        return {"KHR_lights_punctual": {"light": light}}

    def write(self, path: str | Path, *, exact: bool = False) -> Path:
        """Write a ``.glb`` (the buffer in its BIN chunk) or a ``.gltf`` (the buffer in NAME.bin beside it).

        A ``.glb`` goes through pygltflib's writer unless ``exact``: then the
        JSON is written as it is, values pygltflib would convert included (the
        tests' broken files).
        """
        import json

        from pygltflib import GLTF2

        path = Path(path)
        doc = json.loads(json.dumps(self.doc))
        blob = bytes(self.blob)
        if path.suffix.lower() == ".glb":
            if blob and not doc["buffers"]:  # a test may have set its own
                doc["buffers"] = [{"byteLength": len(blob)}]
            if exact:
                path.write_bytes(pack_glb(json.dumps(doc).encode("utf-8"), blob))
            else:
                gltf = GLTF2.from_json(json.dumps(doc), infer_missing=True)
                gltf.set_binary_blob(blob)
                gltf.save_binary(str(path))
        else:
            bin_name = path.with_suffix(".bin").name
            if blob:
                if not doc["buffers"]:
                    doc["buffers"] = [{"byteLength": len(blob), "uri": bin_name}]
                (path.parent / bin_name).write_bytes(blob)
            path.write_text(json.dumps(doc, indent=1))
        return path


def pack_glb(json_bytes: bytes, blob: bytes | None) -> bytes:
    """A GLB container: the 12-byte header, the JSON chunk (padded with spaces), the BIN chunk (with zeros)."""
    import struct

    j = json_bytes + b" " * (-len(json_bytes) % 4)
    chunks = struct.pack("<II", len(j), 0x4E4F534A) + j
    if blob:
        b = blob + b"\0" * (-len(blob) % 4)
        chunks += struct.pack("<II", len(b), 0x004E4942) + b
    return b"glTF" + struct.pack("<II", 2, 12 + len(chunks)) + chunks
