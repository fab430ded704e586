"""The probes' cube maps: texel directions and face coordinates invert each other; the bilinear look-up is
exact on a constant map and, across the faces' seams too, within the first-order bound of a smooth one."""

from __future__ import annotations

import numpy as np
import pytest

from compare.probes import cubemap

EPS32 = float(np.finfo(np.float32).eps)


def _vectors(mi, d: np.ndarray):
    return mi.Vector3f(*(mi.Float(np.ascontiguousarray(d[:, k], dtype=np.float32)) for k in range(3)))


def _numpy(v) -> np.ndarray:
    return np.stack([np.asarray(v[k].numpy(), dtype=np.float64) for k in range(3)], -1)


def _directions(n: int, seed: int = 1) -> np.ndarray:
    """Unit directions, uniform on the sphere."""
    q = np.random.default_rng(seed).normal(size=(n, 3))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize("size", [1, 4, 7])
def test_each_texel_centre_lies_on_its_own_face_at_its_own_coordinates(jit, size):
    d = _numpy(cubemap.texel_directions(jit, size))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=0, atol=4 * EPS32)
    face, u, v = cubemap.face_coordinates(jit, _vectors(jit, d))
    index = np.arange(6 * size * size)
    np.testing.assert_array_equal(face.numpy(), index // (size * size))
    i, j = index % size, (index // size) % size
    # u = d_b/|d_a| of a unit vector rounded to float32: a few units of roundoff of a value ≤ 1
    np.testing.assert_allclose(u.numpy(), (2 * i + 1) / size - 1, rtol=0, atol=4 * EPS32)
    np.testing.assert_allclose(v.numpy(), (2 * j + 1) / size - 1, rtol=0, atol=4 * EPS32)
    major = np.abs(d).argmax(axis=1)  # the face is the axis and side the direction points along
    np.testing.assert_array_equal(2 * major + (d[index, major] < 0), index // (size * size))


def test_a_constant_map_looks_up_to_its_value_exactly_everywhere_seams_and_corners_included(jit):
    size = 5
    value = np.float32(0.7)
    tex = jit.Color3f(*(jit.Float(np.full(6 * size * size, value, np.float32)) for _ in range(3)))
    d = np.concatenate([_directions(4000), [[1, 1, 1], [-1, 1, -1], [1, 0, 0], [1, 1e-7, -1]]])
    out = cubemap.lookup(jit, tex, jit.UInt32(np.zeros(len(d), np.uint32)), _vectors(jit, d), size)
    assert (_numpy(out) == value).all()  # a + t·(b − a) with a = b is a


def test_bilinear_within_faces_and_seamless_across_them(jit):
    """A map of f(d) = a·d + 2 sampled at the texel centres: the look-up is a convex combination of four texels
    whose centres lie within √2 texel widths (2/size in face coordinates, no more in angle) of the direction,
    so |error| ≤ |a|·2√2/size everywhere, the seams' re-projected neighbours included; inside a face, away
    from the seams, the interpolation is second order (the error falls fourfold as the size doubles)."""
    a = np.array([0.3, -0.5, 0.8])
    q = _directions(20000)
    interior = {}
    for size in (8, 16, 32):
        centres = _numpy(cubemap.texel_directions(jit, size))
        values = (centres @ a + 2.0).astype(np.float32)
        tex = jit.Color3f(*(jit.Float(values) for _ in range(3)))
        probe = jit.UInt32(np.zeros(len(q), np.uint32))
        out = _numpy(cubemap.lookup(jit, tex, probe, _vectors(jit, q), size))
        err = np.abs(out - (q @ a + 2.0)[:, None]).max(axis=1)
        assert err.max() <= np.linalg.norm(a) * 2 * np.sqrt(2) / size
        _, u, v = cubemap.face_coordinates(jit, _vectors(jit, q))
        inside = np.maximum(np.abs(u.numpy()), np.abs(v.numpy())) < 1 - 2.0 / size
        interior[size] = err[inside].max()
    assert interior[16] < interior[8] / 3 and interior[32] < interior[16] / 3


def test_each_probe_looks_into_its_own_texels(jit):
    size = 3
    texels = np.repeat(np.array([1.0, 2.0], np.float32), 6 * size * size)
    tex = jit.Color3f(*(jit.Float(texels) for _ in range(3)))
    d = _directions(64)
    out = cubemap.lookup(jit, tex, jit.UInt32(np.arange(64, dtype=np.uint32) % 2), _vectors(jit, d), size)
    np.testing.assert_array_equal(_numpy(out)[:, 0], 1.0 + np.arange(64) % 2)
