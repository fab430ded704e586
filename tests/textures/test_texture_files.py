"""Texture files: decoding (sRGB, 16-bit, EXR), the ``color_diffuse = { texture = ... }`` table's checks, the digest."""

from __future__ import annotations

import numpy as np
import pytest

from compare import textures
from compare.errors import SceneError
from compare.exr import write_exr

from .helpers import checker, quad_scene, write_png


def test_srgb_decoding_follows_iec_61966_2_1():
    """Published values of the sRGB curve: 0.5 → 0.214041, 0.04045 → 0.04045/12.92 (the linear segment's end)."""
    assert textures.srgb_to_linear(0.5) == pytest.approx(0.21404114, abs=1e-8)
    assert textures.srgb_to_linear(0.04045) == pytest.approx(0.04045 / 12.92, rel=1e-12)
    assert textures.srgb_to_linear(1.0) == pytest.approx(1.0, rel=1e-12)


def test_an_8_bit_png_decodes_to_the_srgb_curve_of_its_values_and_linear_leaves_them(tmp_path):
    rgb = np.array([[[0, 128, 255], [10, 20, 30]]], dtype=np.uint8)
    data = write_png(tmp_path, "a.png", rgb).read_bytes()
    srgb = textures.decode_image(data, "png", "srgb")
    linear = textures.decode_image(data, "png", "linear")
    assert srgb.dtype == np.float32 and srgb.shape == (1, 2, 3)
    assert np.array_equal(srgb, textures.srgb_to_linear(rgb / 255.0).astype(np.float32))
    assert np.array_equal(linear, (rgb / 255.0).astype(np.float32))


def test_a_16_bit_grey_png_keeps_its_16_bits(tmp_path):
    from PIL import Image

    grey = np.array([[0, 1, 65535]], dtype=np.uint16)
    Image.fromarray(grey).save(tmp_path / "g.png")
    out = textures.decode_image((tmp_path / "g.png").read_bytes(), "png", "linear")
    assert np.array_equal(out[0, :, 0], (grey[0] / 65535.0).astype(np.float32)) and np.array_equal(out[..., 0],
                                                                                                     out[..., 2])


def test_an_exr_texture_is_linear_and_a_reflectance_above_one_is_refused(tmp_path):
    img = np.full((2, 3, 3), 0.25, dtype=np.float32)
    img[0, 0] = [0.9, 0.1, 0.5]
    write_exr(tmp_path / "t.exr", {"": img}, {})
    scene = quad_scene(tmp_path, {"color_diffuse": {"texture": "t.exr"}})
    assert np.array_equal(scene.materials["m"].diffuse_texture.image, img)
    img[1, 2] = [1.5, 0.2, 0.2]
    write_exr(tmp_path / "t.exr", {"": img}, {})
    with pytest.raises(SceneError, match=r"materials\.m\.color_diffuse\.texture: texture 't\.exr': values up to 1\.5"):
        quad_scene(tmp_path, {"color_diffuse": {"texture": "t.exr"}})


@pytest.mark.parametrize("table, where, message", [
    ({"texture": "missing.png"}, "color_diffuse.texture", "file not found"),
    ({"texture": "t.gif"}, "color_diffuse.texture", "unsupported image format"),
    ({"texture": "bad.png"}, "color_diffuse.texture", "not a readable PNG or JPEG image"),
    ({"texture": "t.png", "wrap": "wrapped"}, "color_diffuse.wrap", "is not one of: repeat, mirror, clamp"),
    ({"texture": "t.png", "wrap": ["repeat"]}, "color_diffuse.wrap", "an array [u, v]"),
    ({"texture": "t.png", "filter": "trilinear"}, "color_diffuse.filter", "is not one of: bilinear, nearest"),
    ({"texture": "t.png", "factor": -1}, "color_diffuse.factor", "negative"),
    ({"texture": "t.png", "image": 2}, "color_diffuse.image", "only a glTF file"),
    ({"texture": "t.png", "colour": 1}, "color_diffuse.colour", "unknown key"),
])
def test_a_bad_texture_table_names_its_key(tmp_path, table, where, message):
    write_png(tmp_path, "t.png", checker(2))
    (tmp_path / "bad.png").write_bytes(b"\x89PNG not really")
    (tmp_path / "t.gif").write_bytes(b"GIF89a")
    with pytest.raises(SceneError) as e:
        quad_scene(tmp_path, {"color_diffuse": table})
    assert any(i.path == f"materials.m.{where}" and message in i.message for i in e.value.issues), e.value


def test_color_ambient_is_no_texture_and_the_energy_check_takes_the_largest_texel(tmp_path):
    write_png(tmp_path, "t.png", checker(2, lo=0, hi=255))
    with pytest.raises(SceneError, match="color_ambient cannot be a texture"):
        quad_scene(tmp_path, {"color_diffuse": [0.5] * 3, "color_ambient": {"texture": "t.png"}})
    # texels up to 1 (255) with k_s = 0.2: ρ_d + A·ρ_s > 1 at the white texels, though the mean is under
    with pytest.raises(SceneError, match=r"materials\.m\.k_specular: reflects more than it receives"):
        quad_scene(tmp_path, {"color_diffuse": {"texture": "t.png"}, "k_specular": 0.2, "exponent": 10.0})
    ok = quad_scene(tmp_path, {"color_diffuse": {"texture": "t.png"}, "k_diffuse": 0.7, "k_specular": 0.2})
    m = ok.materials["m"]
    assert np.allclose(m.rho_d, 0.7 * m.diffuse_texture.mean) and np.allclose(m.rho_d_max, 0.7)


def test_a_changed_image_changes_the_digest_of_the_scenes_that_use_it_only(tmp_path):
    write_png(tmp_path, "a.png", checker(4))
    write_png(tmp_path, "b.png", checker(4))
    uses_a = quad_scene(tmp_path, {"color_diffuse": {"texture": "a.png"}})
    uses_b = quad_scene(tmp_path, {"color_diffuse": {"texture": "b.png"}})
    write_png(tmp_path, "a.png", checker(4, lo=40))
    assert quad_scene(tmp_path, {"color_diffuse": {"texture": "a.png"}}).digest != uses_a.digest
    assert quad_scene(tmp_path, {"color_diffuse": {"texture": "b.png"}}).digest == uses_b.digest


def test_a_textured_material_needs_texture_coordinates(tmp_path):
    write_png(tmp_path, "t.png", checker(2))
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    obj = {"name": "tri", "shape": "mesh", "file": "m.obj", "material": "m"}
    with pytest.raises(SceneError, match=r"objects\[1\]\.material: material 'm' is textured, but the object's mesh"):
        quad_scene(tmp_path, {"color_diffuse": {"texture": "t.png"}}, extra_objects=[obj])


def test_obj_texture_coordinates_are_flipped_to_the_top_left_origin_and_ply_ones_kept(tmp_path):
    from compare import geometry

    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 0.25\nf 1/1 2/2 3/3\n")
    obj = geometry.load_mesh(tmp_path / "m.obj", False)
    assert np.array_equal(obj.uvs, [[0.0, 1.0], [1.0, 1.0], [0.0, 0.75]])
    geometry.write_ply(tmp_path / "m.ply", obj)
    assert np.array_equal(geometry.load_mesh(tmp_path / "m.ply", False).uvs, obj.uvs)
