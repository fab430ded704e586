"""An object's transform table (compare.scene.transforms): every bad value named by its key path."""

from __future__ import annotations

import numpy as np
import pytest

from compare.scene import scene_from_dict

from .helpers import assert_rejected, base_scene, malformed_ids

# (key path to change, new value, key path the error must name, words the message must contain)
MALFORMED = [
    ("objects[0].transform.scale", 0.0, "objects[0].transform.scale", "degenerate"),
    ("objects[0].transform.scale", [1.0, 0.0, 1.0], "objects[0].transform.scale", "degenerate"),
    ("objects[0].transform.scale", [1.0, 2.0], "objects[0].transform.scale", "3 numbers"),
    ("objects[0].transform.scale", -1e300, "objects[0].transform.scale", "32-bit floats"),
    ("objects[0].transform.rotate", [{"axis": [0.0, 0.0, 0.0], "angle": 10.0}],
     "objects[0].transform.rotate[0].axis", "zero length"),
    ("objects[0].transform.rotate", [{"axis": [0.0, 1.0, 0.0]}], "objects[0].transform.rotate[0].angle", "missing"),
    ("objects[0].transform.shear", 1.0, "objects[0].transform.shear", "unknown key"),
]


@pytest.mark.parametrize("path, value, where, words", MALFORMED, ids=malformed_ids(MALFORMED))
def test_malformed_transform_names_key_path(path, value, where, words):
    assert_rejected(path, value, where, words)


def test_a_mirroring_transform_keeps_face_normals_outward():
    d = base_scene()
    d["objects"][0]["transform"] = {"scale": [-1.0, 1.0, 1.0]}
    mirrored = scene_from_dict(d).objects[0]
    plain = scene_from_dict(base_scene()).objects[0]
    assert np.array_equal(mirrored.mesh.faces, plain.mesh.with_flipped_winding().faces)
