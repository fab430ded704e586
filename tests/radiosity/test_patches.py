"""Patches: the subdivision of the scene's own triangles, the patch lookup, elements and display vertices.

Every expected value follows from the construction (docs/design.md §6): a
triangle of longest edge ℓ is cut into n² congruent sub-triangles, n = ⌈ℓ/h⌉.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compare.radiosity import RadiosityError, patch_count, patch_size_for
from compare.radiosity.patches import MAX_PATCHES, Patches, locate
from tests.rounding import gamma

from .helpers import CAMERA, closed_box_scene, load, open_room_scene


def quad(**obj) -> dict:
    return {"name": "quad", "camera": CAMERA, "materials": {"m": {"color_diffuse": [0.5, 0.5, 0.5]}},
            "objects": [{"name": "q", "shape": "rectangle", "material": "m", **obj}], "lights": []}


@pytest.mark.parametrize("h, n", [(None, 1), (3.0, 1), (2 * math.sqrt(2), 1), (1.0, 3), (0.5, 6), (0.1, 29)])
def test_a_triangle_is_cut_into_n_squared_patches_of_equal_area(h, n):
    """The unit rectangle's two triangles (legs 2, hypotenuse 2√2): n = ⌈2√2/h⌉, each patch 2/n² m²."""
    patches = Patches.from_scene(load(quad()), h)
    assert patches.patch_count == 2 * n * n
    assert np.all(patches.face_subdivision == n)
    # the float32 corners ±1 are exact in float64: a face's area is |cross|/2 (its norm: 3 roundings), a
    # patch's that over n² (one more); the expected 2/n² is one rounding; the sum of 2n² of them, γ_{2n²}
    assert np.allclose(patches.area, 2.0 / n**2, rtol=gamma(5), atol=0)
    assert patches.area.sum() == pytest.approx(4.0, rel=gamma(5) + gamma(2 * n * n), abs=0)
    assert patch_count(load(quad()), h) == patches.patch_count


def test_patches_tile_their_triangle_with_its_orientation():
    """Corners lie in their triangle's plane, the patch normals equal the face normal, areas sum per triangle."""
    scene = load(open_room_scene())
    patches = Patches.from_scene(scene, 0.3)
    c = patches.corners
    e1, e2 = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
    n = np.cross(e1, e2)
    area = 0.5 * np.linalg.norm(n, axis=1)
    # a corner is its triangle's corners weighted by barycentrics (3 products, 2 sums): off by γ_3·X at most,
    # X the largest coordinate; an edge then by 2γ_3·X, the cross product (and so the area and the normal)
    # relative to itself by 2γ_3·X·(|e1| + |e2|)/|e1 × e2| and its own few roundings (γ_8)
    x = float(np.abs(patches.triangles).max())
    rel = 2 * gamma(3) * x * (np.linalg.norm(e1, axis=1) + np.linalg.norm(e2, axis=1)) / (2 * area) + gamma(8)
    assert np.all(np.abs(area - patches.area) <= (rel + gamma(5)) * patches.area)  # the patch's: face area/n²
    face_n = patches.face_normal[patches.patch_face]
    assert np.all(np.abs(n / (2 * area[:, None]) - face_n) <= 2 * (rel + gamma(8))[:, None])
    tri = patches.triangles[patches.patch_face]
    # a corner's distance from its triangle's plane: its own error and that of the difference (2γ_3·X), the
    # unit normal's (γ_8) over the difference's length (≤ 2X), and the dot product's (γ_3)
    offset = np.einsum("pkx,px->pk", c - tri[:, :1], face_n)
    assert np.abs(offset).max() <= 2 * gamma(3) * x + (gamma(8) + gamma(3)) * 2 * x
    per_face = np.bincount(patches.patch_face, weights=patches.area)
    t = patches.triangles
    face_area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    # n² patches of face area/n² each (γ_5 with the face's own area), summed in float64 (γ_{n²})
    subdivision = int(patches.face_subdivision.max())
    assert np.allclose(per_face, face_area, rtol=gamma(5) + gamma(subdivision**2), atol=0)


@pytest.mark.parametrize("n", [1, 2, 5, 17])
def test_locate_finds_the_patch_holding_a_point_and_its_barycentrics(n):
    """For random points of a triangle, the located patch's corners with the returned weights give the point back."""
    scene = load(quad(transform={"scale": [1.3, 0.7, 1.0], "rotate": {"axis": [1, 1, 0], "angle": 30}}))
    # the longest edge is the diagonal 2·√(1.3² + 0.7²): a size just above ℓ/n gives n
    patches = Patches.from_scene(scene, None if n == 1 else 2 * np.sqrt(1.3**2 + 0.7**2) / n * (1 + 1e-9))
    assert np.all(patches.face_subdivision == n)
    rng = np.random.default_rng(7)
    uv = rng.random((5000, 2))
    uv[uv.sum(1) > 1] = 1 - uv[uv.sum(1) > 1]
    uv[:8] = [[0, 0], [1, 0], [0, 1], [0.5, 0.5], [1 / n, 0], [0, 1 - 1e-17], [0.5, 0.25], [1e-300, 1e-300]]
    for t in range(2):
        tri = patches.triangles[t]
        index, w = locate(np.full(len(uv), n), uv[:, 0], uv[:, 1])
        assert index.min() >= 0 and index.max() < n * n
        p = tri[0] * (1 - uv.sum(1))[:, None] + tri[1] * uv[:, :1] + tri[2] * uv[:, 1:]
        c = patches.corners[patches.first_patch[t] + index]
        # p and the corners: barycentric combinations of the triangle's corners (γ_3·X each), the weights
        # from u·n, v·n and their floors (within γ_4·n each, over the 3 corners); the combination itself γ_3
        x = float(np.abs(tri).max())
        bound = (gamma(3) + gamma(3) + 3 * n * gamma(4) + gamma(3)) * x
        assert np.abs(np.einsum("nk,nkx->nx", w, c) - p).max() <= bound
        assert w.min() >= -3 * n * gamma(4) and np.allclose(w.sum(1), 1.0, rtol=0, atol=3 * n * gamma(4))


def test_elements_are_fronts_and_the_backs_of_two_sided_materials():
    scene = load(open_room_scene())
    patches = Patches.from_scene(scene, 0.4)
    two = np.array([scene.material_of(o).two_sided for o in scene.objects])
    backs = two[patches.face_object[patches.patch_face]]
    assert patches.element_count == patches.patch_count + int(backs.sum())
    assert np.array_equal(patches.element_of[:, 0], np.arange(patches.patch_count))
    assert np.array_equal(patches.element_of[:, 1] >= 0, backs)
    e = patches.element_of[backs, 1]
    assert np.array_equal(patches.element_patch[e], np.flatnonzero(backs))
    assert np.all(patches.element_side[e] == 1)
    assert np.allclose(patches.element_normal[e], -patches.face_normal[patches.patch_face[backs]])
    lamp = scene.object_index("lamp")
    glows = patches.element_object == lamp
    assert np.allclose(patches.emission[glows & (patches.element_side == 0)], [6.0, 5.0, 4.0])
    assert not patches.emission[~glows].any()
    assert np.allclose(patches.rho, [np.asarray(scene.material_of(scene.objects[o]).rho_d)
                                     for o in patches.element_object])


def test_display_vertices_are_shared_on_a_surface_and_split_at_creases():
    """A rectangle cut n × n: (n+1)(n+2)/2·2 − (n+1) grid points; a cube's 6 faces keep their own."""
    n = 4
    patches = Patches.from_scene(load(quad()), 2 * math.sqrt(2) / n * (1 + 1e-9))
    assert patches.vertex_count == (n + 1) ** 2  # the two triangles share their diagonal's points
    cube = Patches.from_scene(load(quad(shape="cube")), 2 * math.sqrt(2) / n * (1 + 1e-9))
    assert cube.vertex_count == 6 * (n + 1) ** 2  # faceted: no vertex shared across a crease
    sphere = Patches.from_scene(load(quad(shape="sphere", segments=12, rings=6)), None)
    assert sphere.vertex_count == 12 * 5 + 2  # smooth: every vertex shared, the seam welded
    assert cube.object_closed.tolist() == [True] and sphere.object_closed.tolist() == [True]
    assert patches.object_closed.tolist() == [False]


def test_patch_size_for_gives_the_largest_size_reaching_the_count():
    """At least ``count`` patches, and a 1 % larger size gives fewer (unless no size can give fewer: uncut)."""
    scene = load(closed_box_scene())
    uncut = patch_count(scene, None)
    for count in (12, 100, 1000, 5000):
        h = patch_size_for(scene, count)
        assert patch_count(scene, h) >= count
        assert patch_count(scene, h * 1.01) < patch_count(scene, h) or patch_count(scene, h) == uncut


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "0.1", True, 1e16])
def test_a_bad_patch_size_is_refused_naming_it(bad):
    with pytest.raises(RadiosityError, match="patch_size"):
        Patches.from_scene(load(quad()), bad)


def test_too_many_patches_are_refused_before_anything_is_built():
    h = 2 * math.sqrt(2) / math.isqrt(MAX_PATCHES)
    with pytest.raises(RadiosityError, match="patches"):
        Patches.from_scene(load(quad()), h)


def test_a_scene_without_objects_has_nothing_to_cut():
    d = quad()
    d["objects"] = []
    with pytest.raises(RadiosityError, match="no objects"):
        Patches.from_scene(load(d), 0.1)
