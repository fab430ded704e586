"""What a glTF file becomes: triangles from every primitive mode, materials, lights, cameras (docs/design.md §8)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.errors import SceneError
from compare.lobes import lobe_albedo_max
from compare.scene import DirectionalLight, PointLight, SpotLight, load_scene
from compare.scene.gltf import GltfOptions, load_gltf
from compare.scene.gltf.builder import GltfBuilder
from compare.scene.gltf.materials import exponent_from_roughness

from .helpers import QUAD, QUAD_FACES, QUAD_UV, UP, quaternion, textured_room, write


def _one(b: GltfBuilder, tmp_path, **options):
    b.node(camera=b.camera(0.8), translation=[0, 0, 6])
    return load_gltf(write(b, tmp_path), GltfOptions(**options))


def test_strips_fans_indexed_and_non_indexed_triangles_give_the_same_surface(tmp_path):
    b = GltfBuilder()
    pos = QUAD[[0, 3, 1, 2]]  # a strip 0-1-2, 1-3-2 in this order covers the quad
    m = b.mesh(QUAD, QUAD_FACES, name="indexed")
    b.primitive(m, QUAD[QUAD_FACES.reshape(-1)])  # non-indexed triangles
    b.primitive(m, pos, mode=5)  # a strip
    b.primitive(m, QUAD[[0, 3, 2, 1]], mode=6)  # a fan around vertex 0
    b.primitive(m, QUAD, np.arange(4), mode=1)  # lines: skipped
    b.node(mesh=m, name="quads")
    scene = _one(b, tmp_path)
    assert len(scene.objects) == 4
    for obj in scene.objects:
        w = obj.world_mesh()
        assert w.face_count == 2 and w.face_areas().sum() == pytest.approx(4.0)
        assert np.allclose(w.face_normals(), [0, 1, 0]), obj.name  # every winding counter-clockwise from +y
        assert obj.mesh.normals is None and not obj.smooth  # no NORMAL: flat, as the spec says
    assert any(w.path == "/meshes/0/primitives/4/mode" and "LINES primitives are skipped" in w.message
               for w in scene.warnings)


def test_a_primitive_names_its_material_and_several_materials_make_several_objects(tmp_path):
    scene = load_scene(write(textured_room(), tmp_path))
    names = {o.name: o.material for o in scene.objects}
    assert names == {"floor": "floor", "box-0": "paint", "box-1": "metal"}
    assert scene.materials["floor"].diffuse_texture is not None
    floor = next(o for o in scene.objects if o.name == "floor")
    assert np.allclose(floor.mesh.uvs, QUAD_UV * 3)


@pytest.mark.parametrize("base, metallic, roughness", [((0.8, 0.3, 0.2), 0.0, 0.5), ((0.9, 0.8, 0.5), 1.0, 0.3),
                                                        ((1.0, 1.0, 1.0), 0.5, 1.0), ((0.2, 0.4, 0.9), 0.0, 0.05)])
def test_metallic_roughness_maps_to_the_lecture_within_the_energy_bound(tmp_path, base, metallic, roughness):
    b = GltfBuilder()
    mat = b.material("m", (*base, 1.0), metallic=metallic, roughness=roughness, doubleSided=True)
    b.node(mesh=b.mesh(QUAD, QUAD_FACES, normals=UP, material=mat))
    m = _one(b, tmp_path).materials["m"]
    n = exponent_from_roughness(roughness)
    assert m.exponent == n == pytest.approx(min(max(2 / roughness**4 - 2, 1.0), 1e4))
    f0 = 0.04 * (1 - metallic) + metallic * np.asarray(base)
    diffuse = (1 - metallic) * np.asarray(base)
    # ρ_s ∝ F0 and ρ_d ∝ (1 − m)·b, each scaled by at most 1 to meet ρ_d + A_max·ρ_s ≤ 1
    assert np.allclose(m.rho_s / m.rho_s.max(), f0 / f0.max()) and m.rho_s.max() <= f0.max() + 1e-12
    if diffuse.max() > 0:
        assert np.allclose(m.rho_d / m.rho_d.max(), diffuse / diffuse.max()) and m.rho_d.max() <= diffuse.max()
    total = m.rho_d + lobe_albedo_max("blinn-phong", n) * m.rho_s
    assert total.max() <= 1.0 and m.two_sided and m.model == "blinn-phong"
    if diffuse.max() + lobe_albedo_max("blinn-phong", n) * f0.max() <= 1:  # nothing to scale
        assert np.allclose(m.rho_d, diffuse) and np.allclose(m.rho_s, f0)


def test_emission_with_its_strength_in_nits_becomes_radiance(tmp_path):
    b = GltfBuilder()
    mat = b.material("lamp", emissiveFactor=[1.0, 0.5, 0.25],
                     extensions={"KHR_materials_emissive_strength": {"emissiveStrength": 683.0 * 4}})
    b.doc["extensionsUsed"] = ["KHR_materials_emissive_strength"]
    b.node(mesh=b.mesh(QUAD, QUAD_FACES, normals=UP, material=mat))
    scene = _one(b, tmp_path)
    assert np.allclose(scene.materials["lamp"].emission, [4.0, 2.0, 1.0])  # cd/m² / 683 lm/W
    assert any(light.type == "area" for light in scene.lights)


def test_unmodelled_properties_and_extensions_are_named_in_warnings(tmp_path):
    b = GltfBuilder()
    mat = b.material("glass", alphaMode="BLEND", occlusionTexture={"index": 0})
    b.texture(b.image(b"\x89PNG"))
    b.doc["extensionsUsed"] = ["KHR_materials_transmission", "KHR_lights_punctual"]
    b.node(mesh=b.mesh(QUAD, QUAD_FACES, normals=UP, material=mat))
    text = [f"{w.path}: {w.message}" for w in _one(b, tmp_path).warnings]
    assert any("/extensionsUsed: ignored extensions: KHR_materials_transmission" in t for t in text)
    assert any("/materials/0/alphaMode: material 'glass': alphaMode BLEND is drawn opaque" in t for t in text)
    assert any("/materials/0/occlusionTexture" in t for t in text)
    assert any("no KHR_lights_punctual lights" in t for t in text)


def test_punctual_lights_in_photometric_units_become_radiometric(tmp_path):
    b = GltfBuilder()
    b.node(mesh=b.mesh(QUAD, QUAD_FACES, normals=UP))
    p = b.light("point", 683.0 * 2, color=(1.0, 0.5, 0.0), name="p")
    s = b.light("spot", 683.0, name="s", innerConeAngle=0.25, outerConeAngle=0.5)
    d = b.light("directional", 683.0 * 3, name="sun")
    b.node(extensions=b.light_on(p), translation=[0, 2, 0])
    down = quaternion([1, 0, 0], -90)  # −z turned to −y: pointing down
    b.node(extensions=b.light_on(s), translation=[1, 3, 0], rotation=down)
    b.node(extensions=b.light_on(d), rotation=down)
    lights = {light.name: light for light in _one(b, tmp_path).lights}
    point, spot, sun = lights["p"], lights["s"], lights["sun"]
    assert isinstance(point, PointLight) and np.allclose(point.intensity, [2.0, 1.0, 0.0])
    assert np.allclose(point.position, [0, 2, 0])
    assert isinstance(spot, SpotLight) and np.allclose(spot.axis, [0, -1, 0], atol=1e-12)
    assert spot.cutoff_angle == pytest.approx(math.degrees(0.5)) and spot.beam_width == pytest.approx(
        math.degrees(0.25))
    assert isinstance(sun, DirectionalLight) and np.allclose(sun.direction, [0, -1, 0], atol=1e-12)
    assert np.allclose(sun.irradiance, 3.0)
    scaled = load_gltf(tmp_path / "room.glb", GltfOptions(light_scale=1.0))
    assert np.allclose({li.name: li for li in scaled.lights}["p"].intensity, [683.0 * 2, 683.0, 0.0])


def test_a_short_range_is_ignored_with_a_warning_when_it_changes_nothing(tmp_path):
    b = textured_room()
    b.doc["extensions"]["KHR_lights_punctual"]["lights"][0]["range"] = 200.0
    scene = load_scene(write(b, tmp_path))
    assert any("range 200 is ignored" in w.message for w in scene.warnings)


def test_cameras_their_choice_and_the_default_one(tmp_path):
    b = textured_room()
    b.node(camera=b.camera(0.4, name="close"), name="close-node", translation=[0.0, 1.0, 2.0])
    path = write(b, tmp_path)
    main = load_gltf(path, GltfOptions(width=200))
    assert main.camera.fov == pytest.approx(math.degrees(0.7)) and main.camera.fov_axis == "y"
    assert main.camera.resolution == (200, 150) and main.camera.near_clip == pytest.approx(0.05)
    fwd = np.subtract(main.camera.target, main.camera.origin)
    assert np.allclose(fwd / np.linalg.norm(fwd), [0, -math.sin(math.radians(20)), -math.cos(math.radians(20))])
    assert load_gltf(path, GltfOptions(camera="close")).camera.fov == pytest.approx(math.degrees(0.4))
    with pytest.raises(SceneError, match="/cameras: --camera 'nope': no camera of that name in the scene; its cameras: "
                                         "cam, close-node"):
        load_gltf(path, GltfOptions(camera="nope"))
    b.doc["nodes"] = [n for n in b.doc["nodes"] if "camera" not in n]
    b.doc["scenes"][0]["nodes"] = list(range(len(b.doc["nodes"])))
    for node in b.doc["nodes"]:
        node.pop("children", None)
    scene = load_scene(write(b, tmp_path, "nocam.glb"))
    assert any("no camera: a default camera frames its bounding box" in w.message for w in scene.warnings)
    # the default camera sees the whole scene: every vertex projects inside the image
    cam = scene.camera
    m = np.linalg.inv(cam.world_from_camera)
    for obj in scene.objects:
        p = obj.world_mesh().positions @ m[:3, :3].T + m[:3, 3]
        assert (p[:, 2] > cam.near_clip).all()
        assert (np.abs(p[:, 1] / p[:, 2]) <= math.tan(math.radians(cam.fov) / 2)).all()


def test_no_lights_gets_a_default_light_only_when_asked(tmp_path):
    b = GltfBuilder()
    b.node(mesh=b.mesh(QUAD, QUAD_FACES, normals=UP))
    assert _one(b, tmp_path).lights == ()
    lit = _one(b, tmp_path, default_light=True)
    assert len(lit.lights) == 1 and isinstance(lit.lights[0], PointLight)


def test_a_scenes_extras_lightgap_give_its_description_and_render_table_and_are_checked(tmp_path):
    b = GltfBuilder()
    b.node(mesh=b.mesh(QUAD, QUAD_FACES, normals=UP))
    b.doc["scenes"][0]["extras"] = {"lightgap": {"description": "a quad", "render": {"spp": 8, "passes": 3}},
                                    "other-tool": {"anything": [1, 2]}}
    scene = _one(b, tmp_path)
    assert scene.description == "a quad" and (scene.render.spp, scene.render.passes) == (8, 3)
    b.doc["scenes"][0]["extras"] = "not an object: another application's, ignored"
    assert _one(b, tmp_path).description.endswith("imported by lightgap")
    for ours, pointer, message in [({"description": 3}, "/description", "expected a string"),
                                   ({"descripton": "x"}, "/descripton", "unknown key 'descripton'")]:
        b.doc["scenes"][0]["extras"] = {"lightgap": ours}
        with pytest.raises(SceneError) as e:
            _one(b, tmp_path)
        assert [(i.path, message in i.message) for i in e.value.issues] == \
            [("/scenes/0/extras/lightgap" + pointer, True)]
    b.doc["scenes"][0]["extras"] = {"lightgap": {"render": {"spp": 0}}}
    with pytest.raises(SceneError, match="render.spp"):  # checked as a TOML scene's [render] is
        _one(b, tmp_path)
