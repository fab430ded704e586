"""The mirror and dielectric materials: what a scene file may say, and the errors that name its file and key."""

from __future__ import annotations

import pytest

from compare.errors import SceneError
from compare.mitsuba.mapping import bsdf_dict
from compare.scene import scene_from_dict
from tests.scene.helpers import base_scene


def _with(material: dict) -> dict:
    s = base_scene()
    s["materials"]["special"] = material
    s["objects"][0]["material"] = "special"
    return s


def test_a_mirror_and_a_dielectric_read_with_their_defaults_and_no_phong_terms():
    mirror = scene_from_dict(_with({"model": "mirror", "reflectance": [0.9, 0.8, 0.7]})).materials["special"]
    assert mirror.is_delta and mirror.reflectance == (0.9, 0.8, 0.7)
    assert not mirror.rho_d.any() and not mirror.rho_s.any() and not mirror.rho_a.any()
    glass = scene_from_dict(_with({"model": "dielectric", "two_sided": True})).materials["special"]
    assert glass.is_delta and glass.ior == 1.5 and glass.transmittance == (1.0, 1.0, 1.0) and glass.two_sided
    assert scene_from_dict(_with({"model": "mirror"})).materials["special"].reflectance == (1.0, 1.0, 1.0)


@pytest.mark.parametrize("material, path, message", [
    ({"model": "mirror", "k_diffuse": 0.5}, "materials.special.k_diffuse", "a mirror material has no Phong terms"),
    ({"model": "dielectric", "exponent": 10.0}, "materials.special.exponent",
     "a dielectric material has no Phong terms"),
    ({"model": "mirror", "reflectance": 1.2}, "materials.special.reflectance", "reflectance 1.2 is above 1"),
    ({"model": "dielectric", "ior": 0.9}, "materials.special.ior", "out of range"),
    ({"model": "dielectric", "transmittance": [1.0, -0.1, 1.0]}, "materials.special.transmittance[1]",
     "negative"),
    ({"model": "mirror", "ior": 1.5}, "materials.special.ior", "unknown key"),
])
def test_bad_keys_are_named_with_the_file(material, path, message):
    with pytest.raises(SceneError) as e:
        scene_from_dict(_with(material), source="scene.toml")
    assert any(i.file == "scene.toml" and i.path == path and message in i.message for i in e.value.issues), \
        e.value.issues


def test_the_reference_takes_mitsubas_own_delta_bsdfs():
    mirror = scene_from_dict(_with({"model": "mirror", "reflectance": 0.5})).materials["special"]
    assert bsdf_dict(mirror, force_plugin=True) == {
        "type": "conductor", "material": "none", "specular_reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}
    two = scene_from_dict(_with({"model": "mirror", "two_sided": True})).materials["special"]
    assert bsdf_dict(two)["type"] == "twosided" and bsdf_dict(two)["bsdf"]["type"] == "conductor"
    glass = scene_from_dict(_with({"model": "dielectric", "ior": 1.33, "transmittance": 0.9})).materials["special"]
    assert bsdf_dict(glass) == {"type": "dielectric", "int_ior": 1.33, "ext_ior": 1.0,
                                "specular_transmittance": {"type": "rgb", "value": [0.9, 0.9, 0.9]}}
