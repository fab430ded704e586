"""Writes the glTF scenes of scenes/: gltf-room.glb and gltf-normal-matrix.glb (glTF 2.0, binary).

- ``gltf-room``: a closed room as a real-time engine would export it: a floor of wooden planks and a painting
  (both textures, embedded PNGs), plain walls (one red, one green), a table, a metal ball on it, a ceiling bulb
  (a KHR_lights_punctual point light) and a spot light on the painting, photometric units (candela).
- ``gltf-normal-matrix``: a tilted ellipsoid made by a node hierarchy: a node rotated (25° about z after 20°
  about x) whose child scales by (1, 0.3, 1) (a ``matrix``) and holds a unit sphere with its vertex normals.
  Its normals must be carried by the normal matrix (M⁻¹)ᵀ of M = R·S, not by M.

Everything is computed here (meshes, textures, the document), so the files are the same bytes on every run
(the PNGs are stored uncompressed); tests/gltf/test_scene_files.py checks that the committed files are what this
script writes. Usage: python tools/make_gltf_scenes.py [OUT_DIR]   (default: scenes/)
"""

from __future__ import annotations

import io
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from compare.scene.gltf.builder import GltfBuilder  # noqa: E402

#: Candela per W/sr (and lux per W/m²) in lightgap's conversion: 683 lm/W (compare.scene.gltf.views).
LUMENS_PER_WATT = 683.0


#: What each scene shows (its extras.lightgap.description, the report's text).
ROOM = (
    "A textured interior exported as a real-time engine would (glTF 2.0: pbrMetallicRoughness materials, a "
    "ceiling bulb and a picture spot light from KHR_lights_punctual in candela, wooden planks and a painting as "
    "embedded textures). The room is closed and its walls are bright: much of the light reaching the walls, the "
    "ceiling and the table's underside arrives after a bounce, and the red and green walls tint what faces them, "
    "so the indirect component should dominate the gap; the table and the ball cast hard shadows (shadowing), and "
    "the brass ball reflects the room (indirect specular).")
NORMAL_MATRIX = (
    "The normal matrix under a glTF node hierarchy: a unit sphere below a node that scales it by (1, 0.3, 1) (a "
    "matrix), below a node that tilts it (a rotation). The world matrix M = R·S makes a tilted ellipsoid; its "
    "vertex normals are carried by (M⁻¹)ᵀ, which keeps them perpendicular to the surface (carried by M they would "
    "lean up to ~57° off and move the highlight). One convex object, unoccluded, under one point light: local "
    "illumination is exact here, so local with shadow rays equals the reference's direct light and the gap is "
    "within noise.")


def png(rgb: np.ndarray) -> bytes:
    """An 8-bit RGB PNG, stored without compression (the same bytes with every zlib)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(rgb, dtype=np.uint8)).save(buf, format="PNG", compress_level=0)
    return buf.getvalue()


def quaternion(axis: tuple[float, float, float], degrees: float) -> list[float]:
    """The unit quaternion (x, y, z, w) of a rotation by ``degrees`` about ``axis``."""
    a = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    h = math.radians(degrees) / 2
    return [*(a * math.sin(h)).tolist(), math.cos(h)]


def quad(corner: tuple[float, ...], u: tuple[float, ...], v: tuple[float, ...], uv_scale: tuple[float, float] = (1, 1)):
    """A parallelogram corner + [0, 1]·u + [0, 1]·v facing u × v (counter-clockwise seen from its front)."""
    c, u_, v_ = (np.asarray(x, dtype=np.float64) for x in (corner, u, v))
    positions = np.array([c, c + u_, c + u_ + v_, c + v_])
    n = np.cross(u_, v_)
    normals = np.tile(n / np.linalg.norm(n), (4, 1))
    uvs = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], dtype=np.float64) * uv_scale  # glTF: v down the image
    return positions, np.array([[0, 1, 2], [0, 2, 3]]), normals, uvs


def box(lo: tuple[float, float, float], hi: tuple[float, float, float]):
    """An axis-aligned box, its faces outward, 4 vertices a face (flat normals)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    faces = [quad((x0, y0, z1), (dx, 0, 0), (0, dy, 0)), quad((x1, y0, z0), (-dx, 0, 0), (0, dy, 0)),
             quad((x1, y0, z1), (0, 0, -dz), (0, dy, 0)), quad((x0, y0, z0), (0, 0, dz), (0, dy, 0)),
             quad((x0, y1, z1), (dx, 0, 0), (0, 0, -dz)), quad((x0, y0, z0), (dx, 0, 0), (0, 0, dz))]
    return merge(faces)


def merge(parts):
    """One mesh of several (positions, triangles, normals, uvs)."""
    offsets = np.cumsum([0] + [len(p[0]) for p in parts[:-1]])
    triangles = [p[1] + o for p, o in zip(parts, offsets, strict=True)]
    return (np.concatenate([p[0] for p in parts]), np.concatenate(triangles),
            np.concatenate([p[2] for p in parts]), np.concatenate([p[3] for p in parts]))


def sphere(segments: int, rings: int):
    """A unit UV sphere: positions, triangles (outward), unit normals, texture coordinates."""
    theta = np.linspace(0.0, math.pi, rings + 1)
    phi = np.linspace(0.0, 2 * math.pi, segments + 1)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    positions = np.stack([np.sin(t) * np.cos(p), np.cos(t), -np.sin(t) * np.sin(p)], -1).reshape(-1, 3)
    uvs = np.stack([p / (2 * math.pi), t / math.pi], -1).reshape(-1, 2)
    i, j = np.meshgrid(np.arange(rings), np.arange(segments), indexing="ij")
    a = i * (segments + 1) + j
    b, c, d = a + segments + 1, a + segments + 2, a + 1
    tris = np.concatenate([np.stack([a, b, c], -1)[i < rings - 1], np.stack([a, c, d], -1)[i > 0]])
    return positions, tris.reshape(-1, 3), positions.copy(), uvs


def planks(size: int = 64) -> np.ndarray:
    """Wooden planks: 4 boards across, their grain a smooth function of position, dark seams between them."""
    y, x = np.mgrid[0:size, 0:size] / size
    board = np.floor(x * 4)
    shift = (board * 0.37) % 1.0
    grain = 0.5 + 0.5 * np.sin(2 * math.pi * (9 * (y + shift) + 1.5 * np.sin(2 * math.pi * (x * 4 + y))))
    tone = 0.75 + 0.25 * ((board * 0.61) % 1.0)
    rgb = np.stack([0.62 + 0.18 * grain, 0.42 + 0.12 * grain, 0.22 + 0.06 * grain], -1) * tone[..., None]
    rgb[(x * 4 % 1.0) < 1.5 / size * 4] *= 0.35  # the seams
    return np.round(np.clip(rgb, 0, 1) * 255)


def painting(size: int = 32) -> np.ndarray:
    """A small abstract painting: a sun over hills, in flat colours."""
    y, x = np.mgrid[0:size, 0:size] / size
    rgb = np.zeros((size, size, 3))
    rgb[:] = [0.35, 0.55, 0.85]
    rgb[(x - 0.7) ** 2 + (y - 0.3) ** 2 < 0.02] = [0.95, 0.8, 0.2]
    rgb[y > 0.62 + 0.12 * np.sin(2 * math.pi * x * 1.3)] = [0.25, 0.55, 0.25]
    rgb[y > 0.82 + 0.05 * np.cos(2 * math.pi * x * 2.1)] = [0.45, 0.35, 0.2]
    return np.round(rgb * 255)


def room() -> GltfBuilder:
    """The textured interior (module notes). y is up; the room spans x, z in [−2, 2], y in [0, 2.6]."""
    b = GltfBuilder()
    wood = b.material("planks", texture=b.texture(b.image(png(planks()))), roughness=0.55)
    art = b.material("painting", texture=b.texture(b.image(png(painting())), wrap=(33071, 33071)), roughness=0.8)
    white = b.material("plaster", (0.75, 0.75, 0.72, 1.0), roughness=0.95)
    red = b.material("red-paint", (0.7, 0.12, 0.1, 1.0), roughness=0.8)
    green = b.material("green-paint", (0.15, 0.55, 0.2, 1.0), roughness=0.8)
    table = b.material("table", (0.45, 0.3, 0.18, 1.0), roughness=0.6)
    metal = b.material("brass", (0.9, 0.75, 0.4, 1.0), metallic=1.0, roughness=0.35)
    w, h = 2.0, 2.6
    walls = [  # each facing into the room
        (quad((-w, 0, w), (2 * w, 0, 0), (0, 0, -2 * w), (3, 3)), wood, "floor"),
        (quad((-w, h, -w), (2 * w, 0, 0), (0, 0, 2 * w)), white, "ceiling"),
        (quad((-w, 0, -w), (2 * w, 0, 0), (0, h, 0)), white, "back-wall"),
        (quad((w, 0, w), (-2 * w, 0, 0), (0, h, 0)), white, "front-wall"),
        (quad((-w, 0, w), (0, 0, -2 * w), (0, h, 0)), green, "left-wall"),
        (quad((w, 0, -w), (0, 0, 2 * w), (0, h, 0)), red, "right-wall"),
        (quad((-0.8, 0.9, -w + 0.01), (1.6, 0, 0), (0, 1.0, 0)), art, "painting"),
    ]
    for (p, f, n, uv), material, name in walls:
        b.node(mesh=b.mesh(p, f, normals=n, uvs=uv, material=material, name=name), name=name)
    top = box((-0.6, 0.7, -0.4), (0.6, 0.78, 0.4))
    legs = [box((x, 0.0, z), (x + 0.08, 0.7, z + 0.08)) for x in (-0.55, 0.47) for z in (-0.35, 0.27)]
    p, f, n, _ = merge([top, *legs])
    b.node(mesh=b.mesh(p, f, normals=n, material=table, name="table"), name="table", translation=[0.3, 0.0, -0.6])
    p, f, n, _ = sphere(32, 16)
    b.node(mesh=b.mesh(p, f, normals=n, material=metal, name="ball"), name="ball", translation=[0.45, 0.98, -0.5],
           scale=[0.2, 0.2, 0.2])
    cam = b.camera(math.radians(55), aspect=4 / 3, znear=0.05, name="doorway")
    b.node(camera=cam, name="doorway", translation=[1.4, 1.55, 1.85],
           rotation=_look_rotation((1.4, 1.55, 1.85), (-0.3, 0.9, -1.2)))
    bulb = b.light("point", LUMENS_PER_WATT * 6.0, color=(1.0, 0.92, 0.8), name="bulb")
    b.node(extensions=b.light_on(bulb), name="bulb", translation=[0.0, 2.35, 0.0])
    spot = b.light("spot", LUMENS_PER_WATT * 10.0, name="picture-light", innerConeAngle=math.radians(12),
                   outerConeAngle=math.radians(22))
    b.node(extensions=b.light_on(spot), name="picture-light", translation=[0.0, 2.4, -0.9],
           rotation=_look_rotation((0.0, 2.4, -0.9), (0.0, 1.4, -w)))
    return named(b, "gltf-room", ROOM, render={"spp": 16, "passes": 4, "bounces": 3, "local_spp": 4})


def named(b: GltfBuilder, name: str, description: str, *, render: dict) -> GltfBuilder:
    """The builder's scene named, with lightgap's description and render settings in its ``extras.lightgap``."""
    b.doc["scenes"][0]["name"] = name
    b.doc["scenes"][0]["extras"] = {"lightgap": {"description": description, "render": render}}
    return b


def _look_rotation(eye: tuple[float, float, float], target: tuple[float, float, float]) -> list[float]:
    """The quaternion turning a glTF node's −z toward ``target`` from ``eye``, its +y kept upward."""
    fwd = np.asarray(target, dtype=np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    m = np.stack([right, up, -fwd], axis=1)  # columns: the node's x, y, z in the world
    w = math.sqrt(max(0.0, 1 + m[0, 0] + m[1, 1] + m[2, 2])) / 2
    if w > 1e-6:
        q = [(m[2, 1] - m[1, 2]) / (4 * w), (m[0, 2] - m[2, 0]) / (4 * w), (m[1, 0] - m[0, 1]) / (4 * w), w]
    else:  # a half turn: the axis from the largest diagonal entry
        k = int(np.argmax(np.diag(m)))
        axis = np.zeros(3)
        axis[k] = 1.0
        q = [*axis.tolist(), 0.0]
    return [float(x) for x in np.asarray(q) / np.linalg.norm(q)]


def normal_matrix_scene() -> GltfBuilder:
    """The tilted ellipsoid (module notes): tilt (rotation) → squash (a non-uniform scale, as a matrix) → sphere."""
    b = GltfBuilder()
    glossy = b.material("glossy", (0.85, 0.7, 0.2, 1.0), roughness=0.3)
    p, f, n, _ = sphere(96, 48)
    tilt = b.node(name="tilt", rotation=_multiply(quaternion((0, 0, 1), 25.0), quaternion((1, 0, 0), 20.0)))
    squash = b.node(parent=tilt, name="squash", matrix=np.diag([1.0, 0.3, 1.0, 1.0]).T.reshape(-1).tolist())
    b.node(parent=squash, mesh=b.mesh(p, f, normals=n, material=glossy, name="sphere"), name="sphere")
    cam = b.camera(math.radians(31), aspect=4 / 3, znear=0.1, name="front")
    b.node(camera=cam, name="front", translation=[0.0, 1.2, 4.0], rotation=_look_rotation((0.0, 1.2, 4.0), (0, 0, 0)))
    key = b.light("point", LUMENS_PER_WATT * 25.0, name="key")
    b.node(extensions=b.light_on(key), name="key", translation=[2.0, 3.0, 3.0])
    return named(b, "gltf-normal-matrix", NORMAL_MATRIX, render={"spp": 16, "passes": 4, "bounces": 1,
                                                                "local_spp": 4})


def _multiply(q1: list[float], q2: list[float]) -> list[float]:
    """The quaternion product q1·q2 (x, y, z, w): rotate by q2, then by q1."""
    x1, y1, z1, w1 = q1
    x2, y2, z2, w2 = q2
    return [w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2]


#: file name → the builder of its scene.
SCENES = {"gltf-room.glb": room, "gltf-normal-matrix.glb": normal_matrix_scene}


def write_all(folder: Path) -> list[Path]:
    """Write every scene of :data:`SCENES` into ``folder``; returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    return [make().write(folder / name, exact=True) for name, make in SCENES.items()]


def main(argv: list[str]) -> int:
    out = Path(argv[1]) if len(argv) > 1 else ROOT / "scenes"
    for path in write_all(out):
        print(f"wrote {path} ({path.stat().st_size:,} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
