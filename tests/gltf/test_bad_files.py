"""Bad glTF files: each problem is ``FILE: /json/pointer: message``; the command line exits 2, no traceback."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from compare import cli
from compare.scene.gltf.builder import GltfBuilder, pack_glb

from .helpers import QUAD, QUAD_FACES, expect_error, textured_room, write


def _quad(**kwargs) -> GltfBuilder:
    b = GltfBuilder()
    m = b.mesh(QUAD, QUAD_FACES, **kwargs)
    b.node(mesh=m, name="quad")
    return b


def test_an_index_out_of_range(tmp_path):
    b = _quad()
    b.doc["meshes"][0]["primitives"][0]["indices"] = b.accessor(np.array([0, 1, 4]), "SCALAR", 5125)
    expect_error(write(b, tmp_path), "/meshes/0/primitives/0/indices", "index 4 out of range for 4 vertices")


@pytest.mark.parametrize("edit, pointer, message", [
    (lambda d: d["nodes"][0].update(mesh=0.5), "/nodes/0/mesh", "expected an integer index into /meshes"),
    (lambda d: d["nodes"][0].update(mesh=3), "/nodes/0/mesh", "index 3 out of range: /meshes has 1 element"),
    (lambda d: d["nodes"][0].update(translation=[0, "1", 0]), "/nodes/0/translation/1", "expected a finite number"),
    (lambda d: d["accessors"][0].update(componentType=5124), "/accessors/0/componentType", "is not one of"),
    (lambda d: d["meshes"][0].update(primitives={}), "/meshes/0/primitives", "expected an array"),
    (lambda d: d.update(nodes={"0": {}}), "/nodes", "expected an array"),
    (lambda d: d["asset"].pop("version"), "/asset", "required property 'version' is missing"),
    (lambda d: d["materials"].append({"doubleSided": "yes"}), "/materials/0/doubleSided", "expected true or false"),
])
def test_wrong_json_types_and_references(tmp_path, edit, pointer, message):
    b = _quad()
    edit(b.doc)
    expect_error(write(b, tmp_path), pointer, message)


def test_a_missing_bin_and_a_missing_image(tmp_path):
    b = _quad()
    path = b.write(tmp_path / "q.gltf")
    (tmp_path / "q.bin").unlink()
    expect_error(path, "/buffers/0/uri", "buffer file 'q.bin': file not found")
    b = textured_room()
    b.doc["images"][0] = {"uri": "textures/wood.png"}
    expect_error(write(b, tmp_path), "/images/0/uri", "image file 'textures/wood.png': file not found")


def test_non_finite_accessor_values(tmp_path):
    b = _quad()
    bad = QUAD.copy()
    bad[2, 1] = np.nan
    b.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = b.accessor(bad, "VEC3")
    for key in ("min", "max"):  # the bounds would hold NaN too (and JSON has no NaN): the data alone does
        b.doc["accessors"][-1].pop(key)
    expect_error(write(b, tmp_path), "/accessors/2", "element 2 is [1.0, nan, 1.0]: accessor values must be finite")


def test_no_scene(tmp_path):
    b = _quad()
    b.doc.pop("scenes")
    b.doc.pop("scene")
    expect_error(write(b, tmp_path), "/scenes", "the file has no scene to render")


def test_recursive_node_graphs(tmp_path):
    b = _quad()
    b.node(parent=0, name="child")
    b.doc["nodes"][1]["children"] = [0]  # 0 → 1 → 0
    expect_error(write(b, tmp_path), "/nodes/1/children/0", "node 0 is its own ancestor: the node graph has a cycle")
    b = _quad()
    b.doc["nodes"][0]["children"] = [0]
    expect_error(write(b, tmp_path), "/nodes/0/children/0", "node 0 is its own child")
    b = _quad()
    b.node(name="a")
    b.node(name="b")
    b.doc["nodes"][1]["children"] = [0]
    b.doc["nodes"][2]["children"] = [0]
    expect_error(write(b, tmp_path), "/nodes/2/children/0", "node 0 is already a child of node 1")


def test_accessor_and_buffer_view_bounds_overrun(tmp_path):
    b = _quad()
    b.doc["accessors"][0]["count"] = 5  # 5 positions in a view of 4
    expect_error(write(b, tmp_path), "/accessors/0", "5 elements of 12 bytes every 12 from byte 0 end at byte 60, "
                                                     "past the 48 bytes of buffer view 0")
    b = _quad()
    b.doc["bufferViews"][1]["byteLength"] = 1000
    expect_error(write(b, tmp_path), "/bufferViews/1", "overrun buffer 0")
    b = _quad()
    b.doc["buffers"] = [{"byteLength": 1 << 20}]
    expect_error(write(b, tmp_path), "/buffers/0/byteLength", "byteLength 1048576 but the buffer holds")


@pytest.mark.parametrize("damage, message", [
    (lambda g: b"glTX" + g[4:], "the header's magic is b'glTX'"),
    (lambda g: g[:8] + struct.pack("<I", len(g) + 8) + g[12:], "the header declares"),
    (lambda g: g[:-10], "the header declares"),
    (lambda g: g[:4] + struct.pack("<I", 1) + g[8:], "container version 1"),
    (lambda g: g[:12] + struct.pack("<I", 1 << 30) + g[16:], "declares 1073741824 bytes, past the end"),
    (lambda g: g[:6], "shorter than the 12-byte header"),
])
def test_a_broken_glb_header(tmp_path, damage, message):
    good = pack_glb(json.dumps(_quad().doc).encode(), bytes(_quad().blob))
    path = tmp_path / "broken.glb"
    path.write_bytes(damage(good))
    expect_error(path, "", message)


def test_a_required_extension_lightgap_does_not_read(tmp_path):
    b = _quad()
    b.doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    expect_error(write(b, tmp_path), "/extensionsRequired/0", "requires extension 'KHR_draco_mesh_compression'")


def test_an_orthographic_camera_is_refused(tmp_path):
    b = _quad()
    b.doc["cameras"] = [{"type": "orthographic", "orthographic": {"xmag": 1, "ymag": 1, "znear": 0.1, "zfar": 10}}]
    b.node(camera=0, name="ortho")
    expect_error(write(b, tmp_path), "/cameras/0/type", "orthographic; lightgap's camera is perspective")


def test_a_light_range_that_would_change_the_scene_is_refused(tmp_path):
    b = textured_room()
    b.doc["extensions"]["KHR_lights_punctual"]["lights"][0]["range"] = 3.0
    expect_error(write(b, tmp_path), "/extensions/KHR_lights_punctual/lights/0/range",
                 "would dim the light by up to")


@pytest.mark.parametrize("command", ["validate", "render", "import"])
def test_the_command_line_says_file_pointer_message_and_exits_2(tmp_path, capsys, command):
    b = _quad()
    b.doc["nodes"][0]["mesh"] = 7
    path = write(b, tmp_path)
    args = [command, str(path)] + (["--out", str(tmp_path / "x.exr")] if command == "render" else [])
    assert cli.main(args) == 2
    out = capsys.readouterr()
    text = out.out + out.err
    assert f"{path}: /nodes/0/mesh: index 7 out of range: /meshes has 1 element" in text
    assert "Traceback" not in text
