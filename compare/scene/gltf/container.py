"""A glTF file as bytes: the ``.gltf`` JSON or the ``.glb`` container, its buffers and its images.

The GLB header and chunks are checked here, with the byte offsets in the
messages (the magic, the version, the declared length against the file's,
chunk lengths within the file, a JSON chunk first, at most one BIN chunk);
the JSON is parsed by Python and checked (:mod:`~compare.scene.gltf.schema`);
pygltflib decodes the data URIs of buffers and images, and gives the same
document as its object model (:class:`pygltflib.GLTF2`) on demand. External
buffers and images are read as regular files with a size cap, relative to the
glTF file. The file's SHA-256 is computed in a thread while the file is
decoded (hashlib releases the GIL): a 28 MB file's hash takes as long as
Mitsuba takes to load the same mesh from PLY.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
import threading
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ... import limits
from ...errors import InputFileError, SceneError, SceneIssue
from ..bounds import SCENE_FILE_MAX_BYTES
from .schema import check_document, pointer

__all__ = ["GltfFile", "read_gltf_file"]

_GLB_MAGIC, _JSON, _BIN = b"glTF", 0x4E4F534A, 0x004E4942
#: The image types glTF 2.0 defines, and the suffix an image of each gets when written out.
_MIME = {"image/png": ".png", "image/jpeg": ".jpg"}


def _max_bytes() -> int:
    """Largest .gltf, .glb, buffer or image file: the mesh files' cap (a GLB holds its buffers)."""
    return max(limits.mesh_file_max_bytes(), SCENE_FILE_MAX_BYTES)


@dataclass
class GltfFile:
    """One glTF file, its JSON checked.

    Attributes
    ----------
    path : Path
        The file as given.
    doc : dict
        The JSON, checked against :mod:`~compare.scene.gltf.schema`.
    binary : bytes or memoryview or None
        A GLB's BIN chunk (a view of the file's bytes).
    sha256 : _Sha256
        SHA-256 of the file's own bytes (:attr:`file_sha256`).
    """

    path: Path
    doc: dict
    binary: bytes | memoryview | None
    sha256: _Sha256
    _buffers: dict[int, bytes | memoryview] = field(default_factory=dict)

    @property
    def file_sha256(self) -> str:
        """SHA-256 of the file's own bytes (waits for the hashing thread)."""
        return self.sha256.hexdigest()

    @property
    def gltf(self) -> Any:
        """The document as pygltflib's :class:`~pygltflib.GLTF2` (made on demand; the JSON checked first)."""
        from pygltflib import GLTF2

        return GLTF2.from_json(json.dumps(self.doc), infer_missing=True)

    def geometry_sha256(self) -> str:
        """SHA-256 of the file and of every external buffer in order: what its meshes are made of."""
        h = hashlib.sha256(self.file_sha256.encode())
        for i, spec in enumerate(self.doc.get("buffers", [])):
            if spec.get("uri") is not None and not spec["uri"].startswith("data:"):
                h.update(hashlib.sha256(self.buffer(i)).hexdigest().encode())
        return h.hexdigest()

    @property
    def file(self) -> str:
        return os.fsdecode(self.path)

    def error(self, ptr: str, message: str) -> SceneError:
        return SceneError.single(self.file, ptr, message)

    def _external(self, ptr: str, uri: str, what: str) -> bytes:
        """An external file named by a URI (a relative path, percent-encoded), read as a regular file."""
        parsed = urllib.parse.urlsplit(uri)
        if parsed.scheme or parsed.netloc:
            raise self.error(ptr, f"{what} URI {uri!r}: only relative file paths and data URIs are read")
        name = urllib.parse.unquote(parsed.path)
        where = self.path.parent / name
        try:
            data = limits.read_regular_file(where, _max_bytes(), what=what)
        except InputFileError as e:
            raise self.error(ptr, f"{what} {name!r}: {e.reason}"
                                  f"{f' (looked for {where})' if e.reason == 'file not found' else ''}") from None
        return data

    def _data_uri(self, ptr: str, uri: str) -> bytes:
        from pygltflib import GLTF2

        if ";base64," not in uri[:200]:
            raise self.error(ptr, "a data URI must be base64-encoded (data:...;base64,...)")
        try:
            return GLTF2.decode_data_uri(uri.replace(uri[:uri.index(";base64,") + 8], "data:application/"
                                                     "octet-stream;base64,", 1))
        except ValueError as e:
            raise self.error(ptr, f"the data URI is not valid base64 ({e})") from None

    def buffer(self, index: int) -> bytes | memoryview:
        """The bytes of buffer ``index`` (at least its ``byteLength``, checked)."""
        if index in self._buffers:
            return self._buffers[index]
        spec = self.doc["buffers"][index]
        ptr = pointer("buffers", index)
        uri = spec.get("uri")
        if uri is None:
            if index != 0 or self.binary is None:
                raise self.error(ptr, "a buffer without a uri must be the first buffer of a .glb file "
                                      "(its BIN chunk)")
            data = self.binary
        elif uri.startswith("data:"):
            data = self._data_uri(ptr + "/uri", uri)
        else:
            data = self._external(ptr + "/uri", uri, "buffer file")
        if len(data) < spec["byteLength"]:
            raise self.error(ptr + "/byteLength", f"byteLength {spec['byteLength']} but the buffer holds "
                                                  f"{len(data)} bytes")
        self._buffers[index] = data
        return data

    def buffer_view(self, index: int) -> tuple[bytes | memoryview, int, int, int | None]:
        """(buffer bytes, byte offset, byte length, byte stride) of buffer view ``index``, its bounds checked."""
        bv = self.doc["bufferViews"][index]
        data = self.buffer(bv["buffer"])
        offset, length = bv.get("byteOffset", 0), bv["byteLength"]
        limit = self.doc["buffers"][bv["buffer"]]["byteLength"]
        if offset + length > limit:
            raise self.error(pointer("bufferViews", index), f"bytes {offset}..{offset + length} overrun buffer "
                                                            f"{bv['buffer']} of {limit} bytes")
        return data, offset, length, bv.get("byteStride")

    def image(self, index: int) -> tuple[bytes, str, str | None]:
        """(bytes, suffix, external path relative to the glTF file or None) of image ``index``."""
        spec = self.doc["images"][index]
        ptr = pointer("images", index)
        uri = spec.get("uri")
        if uri is not None and not uri.startswith("data:"):
            data = self._external(ptr + "/uri", uri, "image file")
            name = urllib.parse.unquote(urllib.parse.urlsplit(uri).path)
            return data, Path(name).suffix.lower(), name
        if uri is not None:
            mime = uri[5:uri.find(";")] if ";" in uri else ""
            data = self._data_uri(ptr + "/uri", uri)
        elif "bufferView" in spec:
            buf, offset, length, _ = self.buffer_view(spec["bufferView"])
            data, mime = bytes(buf[offset:offset + length]), spec.get("mimeType", "")
        else:
            raise self.error(ptr, "an image needs a uri or a bufferView")
        if mime not in _MIME:
            raise self.error(ptr + ("/mimeType" if uri is None else "/uri"),
                             f"image type {mime!r} is not supported; expected image/png or image/jpeg")
        return data, _MIME[mime], None


class _Sha256:
    """The SHA-256 of a file's bytes, hashed in a thread of its own (hashlib releases the GIL)."""

    def __init__(self, data: bytes) -> None:
        self._hash = hashlib.sha256()
        self._thread = threading.Thread(target=self._hash.update, args=(data,), name="lightgap-gltf-sha256",
                                        daemon=True)
        self._thread.start()
        self._digest: str | None = None

    def hexdigest(self) -> str:
        if self._digest is None:
            self._thread.join()
            self._digest = self._hash.hexdigest()
        return self._digest


def _glb_chunks(file: str, data: bytes) -> tuple[memoryview, memoryview | None]:
    """The JSON and BIN chunks of a GLB file (views of ``data``), its header and chunk layout checked."""
    def bad(message: str) -> SceneError:
        return SceneError.single(file, "", f"not a valid GLB file: {message}")

    if len(data) < 12:
        raise bad(f"{len(data)} bytes, shorter than the 12-byte header")
    magic, version, length = data[:4], *struct.unpack_from("<II", data, 4)
    if magic != _GLB_MAGIC:
        raise bad(f"the header's magic is {magic!r}, not b'glTF'")
    if version != 2:
        raise bad(f"container version {version}; only version 2 is read")
    if length != len(data):
        raise bad(f"the header declares {length} bytes but the file has {len(data)}")
    chunks: list[tuple[int, memoryview]] = []
    view = memoryview(data)
    at = 12
    while at < length:
        if at + 8 > length:
            raise bad(f"a chunk header at byte {at} runs past the end of the file")
        size, kind = struct.unpack_from("<II", data, at)
        if at + 8 + size > length:
            raise bad(f"the chunk at byte {at} declares {size} bytes, past the end of the file ({length} bytes)")
        chunks.append((kind, view[at + 8:at + 8 + size]))
        at += 8 + size  # chunk lengths include their padding
    if not chunks or chunks[0][0] != _JSON:
        raise bad("the first chunk is not the JSON chunk")
    bins = [c for k, c in chunks[1:] if k == _BIN]
    if len(bins) > 1 or any(k == _JSON for k, _ in chunks[1:]):
        raise bad("more than one JSON or BIN chunk")
    return chunks[0][1], bins[0] if bins else None


def read_gltf_file(path: str | os.PathLike[str]) -> GltfFile:
    """Read and check a ``.gltf`` or ``.glb`` file (its buffers and images are read when asked for).

    Raises
    ------
    SceneError
        With the file and a JSON pointer (``""`` for the file as a whole).
    """
    path = Path(os.fsdecode(path))
    file = os.fsdecode(path)
    try:
        data = limits.read_regular_file(path, _max_bytes(), what="a glTF file")
    except InputFileError as e:
        raise SceneError.single(file, "", e.reason) from None
    sha256 = _Sha256(data)
    binary = None
    text_bytes: bytes | memoryview = data
    if path.suffix.lower() == ".glb" or data[:4] == _GLB_MAGIC:
        text_bytes, binary = _glb_chunks(file, data)
    try:
        doc = json.loads(bytes(text_bytes).decode("utf-8"))
    except UnicodeDecodeError as e:
        raise SceneError.single(file, "", f"the glTF JSON is not UTF-8 (byte {e.start})") from None
    except (json.JSONDecodeError, RecursionError) as e:
        raise SceneError.single(file, "", f"the glTF JSON does not parse: {e}") from None
    issues = check_document(file, doc)
    if issues:
        raise SceneError(issues)
    return GltfFile(path, doc, binary, sha256)


def issue(file: str, ptr: str, message: str) -> SceneIssue:
    """A problem at a JSON pointer of a glTF file (or a warning about it)."""
    return SceneIssue(file, ptr, message)
