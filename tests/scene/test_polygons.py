"""Polygons of mesh files (compare/polygons.py): the triangles cover the polygon, once, wound as it is.

A fan (0, k, k + 1) is exact for a convex polygon only; a concave one must be ear-clipped, else its
triangles overlap and cover area outside it.  The area of the triangles against the polygon's own
(the shoelace formula in its plane) is the test: both are sums of float64 cross products of
coordinates of size ~1, so they agree to ~1e-15 relative; 1e-12 leaves room for the accumulation
over ~60 terms.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.errors import MeshError
from compare.geometry import load_mesh
from compare.polygons import PLANAR_TOLERANCE, triangulate
from compare.scene import load_scene
from tests.scene.helpers import mesh_scene

RTOL = 1e-12


def _c_shape(corners: int = 33) -> np.ndarray:
    """A C-shaped (concave) polygon in z = 0, counter-clockwise seen from +z: an annulus sector of 300°."""
    t = np.radians(np.linspace(30.0, 330.0, corners))
    outer = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], -1)
    inner = 0.6 * outer[::-1]
    return np.concatenate([outer, inner])


def _shoelace(p: np.ndarray) -> float:
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _areas(p: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Signed areas seen from +z of the triangles."""
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    return 0.5 * np.cross(b - a, c - a)[:, 2]


def _obj(path, p: np.ndarray, faces: list[list[int]]) -> None:
    lines = [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in p] + ["f " + " ".join(str(i + 1) for i in f) for f in faces]
    path.write_text("\n".join(lines) + "\n")


def test_a_concave_polygon_is_covered_exactly_once_with_its_winding(tmp_path):
    p = _c_shape()
    ring = list(range(len(p)))
    fan = np.array([(0, k, k + 1) for k in range(1, len(p) - 1)])
    area = _shoelace(p)
    assert area == pytest.approx((300 / 360) * math.pi * (1 - 0.36), rel=0.01)  # the sector, to its polygon
    assert abs(np.abs(_areas(p, fan)).sum() - area) > 0.1 * area  # a fan would overlap: the test can fail
    _obj(tmp_path / "c.obj", p, [ring])
    mesh = load_mesh(tmp_path / "c.obj", smooth=False)
    assert mesh.face_count == len(p) - 2
    signed = _areas(mesh.positions, mesh.faces)
    assert (signed > 0).all()  # every triangle wound as the polygon (counter-clockwise from +z)
    assert signed.sum() == pytest.approx(area, rel=RTOL)


def test_convex_polygons_keep_their_fan_and_the_file_order():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0], [3, 0, 0], [3, 1, 0]], float)
    t = triangulate(square, [[4, 5, 6], [0, 1, 2, 3]])
    np.testing.assert_array_equal(t.triangles, [[4, 5, 6], [0, 1, 2], [0, 2, 3]])
    assert t.clipped == 0 and t.non_planar == 0


def test_a_concave_polygon_of_a_ply_file_is_ear_clipped_too(tmp_path):
    p = _c_shape(9)
    header = ["ply", "format ascii 1.0", "comment made by a test", f"element vertex {len(p)}", "property float x",
              "property float y", "property float z", "element face 1", "property list uchar int vertex_indices",
              "end_header"]
    body = [f"{float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in p] + [f"{len(p)} " + " ".join(map(str, range(len(p))))]
    (tmp_path / "c.ply").write_text("\n".join(header + body) + "\n")
    mesh = load_mesh(tmp_path / "c.ply", smooth=False)
    signed = _areas(mesh.positions, mesh.faces)
    assert (signed > 0).all()
    # the PLY reader keeps float32 coordinates: the polygon's area from the same rounded corners
    assert signed.sum() == pytest.approx(_shoelace(mesh.positions), rel=RTOL)


def test_a_bare_comment_line_in_a_ply_header_is_accepted(tmp_path):
    header = ["ply", "format ascii 1.0", "comment", "element vertex 3", "comment", "property float x",
              "property float y", "property float z", "element face 1", "property list uchar int vertex_indices",
              "comment", "end_header"]
    (tmp_path / "t.ply").write_text("\n".join(header + ["0 0 0", "1 0 0", "0 1 0", "3 0 1 2"]) + "\n")
    assert load_mesh(tmp_path / "t.ply", smooth=False).face_count == 1


def test_a_non_planar_polygon_is_a_scene_warning_naming_the_object(tmp_path):
    lift = 0.05  # a corner 0.05 off the plane of a unit quad: far beyond PLANAR_TOLERANCE of its size
    assert lift > 10 * PLANAR_TOLERANCE
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 1, lift], [0, 1, 0]], float)
    _obj(tmp_path / "bent.obj", p, [[0, 1, 2, 3]])
    scene = load_scene(mesh_scene(tmp_path, "bent.obj", index=0))
    found = [w for w in scene.warnings if w.path == "objects[0].file"]
    assert len(found) == 1 and "bent.obj: 1 polygon not planar" in found[0].message


def test_a_planar_mesh_gives_no_warning(tmp_path):
    _obj(tmp_path / "flat.obj", _c_shape(7), [list(range(14))])
    scene = load_scene(mesh_scene(tmp_path, "flat.obj", index=0))
    assert not [w for w in scene.warnings if w.path.startswith("objects[")]


def test_utf16_obj_files_read_as_their_utf8_twin_and_nul_bytes_are_named(tmp_path):
    text = "# ünïcode comment\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
    (tmp_path / "a.obj").write_text(text, encoding="utf-8")
    (tmp_path / "b.obj").write_text(text, encoding="utf-16")  # with its byte-order mark
    (tmp_path / "c.obj").write_bytes("\ufeff".encode() + text.encode())  # UTF-8 with a byte-order mark
    a, b, c = (load_mesh(tmp_path / f"{n}.obj", smooth=False) for n in "abc")
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.positions, c.positions)
    (tmp_path / "d.obj").write_bytes(text.encode("utf-16-le"))  # no byte-order mark
    with pytest.raises(MeshError, match=r"d\.obj holds NUL bytes"):
        load_mesh(tmp_path / "d.obj", smooth=False)
