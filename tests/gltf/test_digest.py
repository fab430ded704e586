"""A glTF scene's digest (the cache key's scene part): its file, its buffers and the images it uses, nothing else."""

from __future__ import annotations

from compare.scene import load_scene
from compare.scene.gltf.builder import GltfBuilder

from .helpers import QUAD, QUAD_FACES, QUAD_UV, UP, checker_png


def _quad(folder, name: str, *, textured: bool):
    b = GltfBuilder()
    material = b.material("m", texture=b.texture(b.image(uri="wood.png"))) if textured else b.material("m")
    b.node(mesh=b.mesh(QUAD, QUAD_FACES, normals=UP, uvs=QUAD_UV, material=material))
    b.node(camera=b.camera(0.8), translation=[0, 0, 6])
    return b.write(folder / name)  # a .gltf with its .bin beside it


def test_a_changed_image_or_buffer_changes_only_the_digests_of_the_scenes_that_use_it(tmp_path):
    (tmp_path / "wood.png").write_bytes(checker_png(4))
    uses, plain = _quad(tmp_path, "uses.gltf", textured=True), _quad(tmp_path, "plain.gltf", textured=False)
    before = load_scene(uses).digest, load_scene(plain).digest
    assert load_scene(uses).digest == before[0]  # the digest is the content's, read again
    (tmp_path / "wood.png").write_bytes(checker_png(8))
    assert load_scene(uses).digest != before[0] and load_scene(plain).digest == before[1]
    bin_file = tmp_path / "plain.bin"
    data = bytearray(bin_file.read_bytes())
    data[0] ^= 1  # a vertex coordinate's lowest bit: the .gltf's JSON is unchanged
    bin_file.write_bytes(bytes(data))
    assert load_scene(plain).digest != before[1]
