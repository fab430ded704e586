"""``lightgap import``: the TOML it writes renders exactly as the glTF file read directly.

The TOML's meshes are PLY files of the glTF file's float32 values and its images the glTF file's own bytes, so
the two scenes hold the same triangles, texels, materials, lights and camera: every EXR layer of the comparison
(local frames, the reference's passes, gaps, metric maps) must be bit for bit the same.
"""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from compare import cli
from compare.exr import read_exr, write_exr
from compare.local import render_local_set
from compare.mitsuba import bridge
from compare.pipeline import render_scene
from compare.presets import RenderOptions
from compare.scene import load_scene, with_value

from .helpers import textured_room, write


def _small(scene):
    scene = with_value(scene, "camera.resolution", [24, 18])
    return with_value(scene, "render", {"spp": 4, "passes": 2, "bounces": 2, "local_spp": 4})


def _imported(tmp_path):
    gltf = write(textured_room(), tmp_path)
    out = tmp_path / "imported" / "room.toml"
    assert cli.main(["import", str(gltf), "--out", str(out), "--width", "24"]) == 0
    data = tomllib.loads(out.read_text())
    assert data["objects"][0]["file"].endswith(".ply") and data["materials"]["floor"]["color_diffuse"]["texture"] \
        .endswith(".png")
    return _small(load_scene(gltf)), _small(load_scene(out))


def test_import_then_toml_renders_as_the_gltf_file_in_both_renderers(mi, tmp_path):
    """Both renderers' images of the two scenes, bit for bit: Mitsuba's path tracing and every local frame."""
    direct, imported = _imported(tmp_path)
    images = []
    for scene in (direct, imported):
        ms = bridge.load(scene, mi, spp=4)
        reference = np.asarray(mi.render(ms, spp=4, seed=3))
        local = render_local_set(scene, mi=mi, spp=4)
        images.append((reference, {k: v.total for k, v in local.items()}))
    assert np.array_equal(images[0][0], images[1][0]) and images[0][0].max() > 0
    assert all(np.array_equal(images[0][1][k], images[1][1][k]) for k in images[0][1])


@pytest.mark.slow
def test_import_then_toml_gives_bit_identical_exr_layers(mi, tmp_path):
    """The whole comparison (reference passes, local frames, gaps, metric maps) through its EXR file."""
    direct, imported = _imported(tmp_path)
    a = render_scene(direct, RenderOptions(quality="final"))
    b = render_scene(imported, RenderOptions(quality="final"))
    assert a.layers.keys() == b.layers.keys() and len(a.layers) > 10
    # through the EXR files each is written to
    write_exr(tmp_path / "a.exr", a.layers, {})
    write_exr(tmp_path / "b.exr", b.layers, {})
    la, _ = read_exr(tmp_path / "a.exr")
    lb, _ = read_exr(tmp_path / "b.exr")
    different = [k for k in la if not np.array_equal(la[k], lb[k], equal_nan=True)]
    assert different == []
    assert float(np.asarray(la["local"]).max()) > 0  # the scene is lit


def test_import_is_validated_before_anything_is_written(tmp_path):
    b = textured_room()
    b.doc["nodes"][0]["mesh"] = 9
    gltf = write(b, tmp_path)
    out = tmp_path / "out" / "room.toml"
    assert cli.main(["import", str(gltf), "--out", str(out)]) == 2
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_a_scene_without_lights_imports_too(tmp_path):
    """Valid and black: the TOML keeps its empty list of lights, and reads back as the glTF file does."""
    b = textured_room()
    b.doc.pop("extensions")
    b.doc["extensionsUsed"].remove("KHR_lights_punctual")
    for node in b.doc["nodes"]:
        node.pop("extensions", None)
    gltf = write(b, tmp_path)
    out = tmp_path / "dark.toml"
    assert cli.main(["import", str(gltf), "--out", str(out)]) == 0
    assert tomllib.loads(out.read_text())["lights"] == []
    direct, imported = load_scene(gltf), load_scene(out)
    assert direct.lights == imported.lights == () and len(imported.objects) == len(direct.objects) == 3
