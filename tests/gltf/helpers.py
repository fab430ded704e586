"""glTF files for the tests, written with compare.scene.gltf.builder (pygltflib), and the checks they share."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from compare.errors import SceneError
from compare.scene.gltf.builder import GltfBuilder, png_bytes

QUAD = np.array([[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], np.float32)
QUAD_UV = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
QUAD_FACES = np.array([[0, 2, 1], [0, 3, 2]])
UP = np.tile(np.float32([0, 1, 0]), (4, 1))


def quaternion(axis, degrees) -> list[float]:
    """The unit quaternion (x, y, z, w) of a rotation by ``degrees`` about ``axis``."""
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    h = math.radians(degrees) / 2
    return [*(a * math.sin(h)).tolist(), math.cos(h)]


def checker_png(n: int = 4) -> bytes:
    c = (np.indices((n, n)).sum(axis=0) % 2 * 200 + 30).astype(np.uint8)
    return png_bytes(np.stack([c, c, 255 - c], -1))


def textured_room() -> GltfBuilder:
    """A textured floor (embedded PNG), a box with two primitives, a camera, a point and a spot light."""
    b = GltfBuilder()
    tex = b.texture(b.image(checker_png()))
    floor = b.material("floor", texture=tex, roughness=0.7)
    paint = b.material("paint", (0.8, 0.3, 0.2, 1.0), roughness=0.4)
    metal = b.material("metal", (0.9, 0.8, 0.5, 1.0), metallic=1.0, roughness=0.3)
    m = b.mesh(QUAD * 2, QUAD_FACES, normals=UP, uvs=QUAD_UV * 3, material=floor, name="floor")
    b.node(mesh=m, name="floor")
    box = b.mesh(QUAD * 0.5 + [0, 0.5, 0], QUAD_FACES, normals=UP, material=paint)
    b.primitive(box, (QUAD * 0.5)[:, [0, 2, 1]] + [0, 0.5, 0.5], QUAD_FACES[:, ::-1], material=metal)
    b.node(mesh=box, name="box", translation=[0.3, 0.0, -0.2])
    cam = b.camera(0.7, aspect=4 / 3, name="main")
    b.node(camera=cam, name="cam", translation=[0.0, 2.0, 5.0], rotation=quaternion([1, 0, 0], -20))
    point = b.light("point", 683 * 20.0, name="bulb")
    b.node(extensions=b.light_on(point), name="bulb-node", translation=[0.5, 2.5, 1.0])
    spot = b.light("spot", 683 * 40.0, name="spot", innerConeAngle=0.2, outerConeAngle=0.5)
    b.node(extensions=b.light_on(spot), name="spot-node", translation=[-1.5, 3.0, 1.0],
           rotation=quaternion([1, 0, 0], -70))
    return b


def write(b: GltfBuilder, folder: Path, name: str = "room.glb", *, exact: bool = True) -> Path:
    return b.write(folder / name, exact=exact)


def expect_error(path: Path, pointer: str, message: str, load=None):
    """Reading ``path`` raises a SceneError with an issue at ``pointer`` whose message holds ``message``."""
    from compare.scene import load_scene

    with pytest.raises(SceneError) as e:
        (load or load_scene)(path)
    found = [(i.path, i.message) for i in e.value.issues]
    assert any(p == pointer and message in m for p, m in found), found
    assert all(i.file == str(path) for i in e.value.issues)
