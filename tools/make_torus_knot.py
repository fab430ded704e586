"""Writes scenes/meshes/torus-knot.obj: a (p, q) torus knot tube with smooth vertex normals.

The knot's centre line is c(t) = ((R + r cos qt) cos pt, (R + r cos qt) sin pt, r sin qt); the tube is swept
along it with a rotation-minimising (parallel-transport) frame, and each vertex normal is the unit vector from
the centre line to the vertex, the analytic normal of a tube.
Usage: python tools/make_torus_knot.py [OUT.obj]
"""

import sys
from pathlib import Path

import numpy as np


def torus_knot(p=2, q=3, R=1.0, r=0.4, tube=0.16, n_along=256, n_around=16):
    t = np.linspace(0.0, 2 * np.pi, n_along, endpoint=False)
    c = np.stack([(R + r * np.cos(q * t)) * np.cos(p * t), (R + r * np.cos(q * t)) * np.sin(p * t), r * np.sin(q * t)], -1)
    tangent = np.roll(c, -1, 0) - np.roll(c, 1, 0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    # parallel transport of a normal along the closed curve, then spread the closing twist evenly
    normal = np.zeros_like(c)
    n0 = np.cross(tangent[0], [0.0, 0.0, 1.0])
    normal[0] = n0 / np.linalg.norm(n0)
    for i in range(1, n_along):
        v = normal[i - 1] - np.dot(normal[i - 1], tangent[i]) * tangent[i]
        normal[i] = v / np.linalg.norm(v)
    closing = normal[-1] - np.dot(normal[-1], tangent[0]) * tangent[0]
    closing /= np.linalg.norm(closing)
    twist = np.arctan2(np.dot(np.cross(closing, normal[0]), tangent[0]), np.dot(closing, normal[0]))
    binormal = np.cross(tangent, normal)
    angle = twist * np.arange(n_along) / n_along
    normal, binormal = (np.cos(angle)[:, None] * normal + np.sin(angle)[:, None] * binormal,
                        -np.sin(angle)[:, None] * normal + np.cos(angle)[:, None] * binormal)
    phi = 2 * np.pi * np.arange(n_around) / n_around
    radial = np.cos(phi)[None, :, None] * normal[:, None] + np.sin(phi)[None, :, None] * binormal[:, None]
    positions = (c[:, None] + tube * radial).reshape(-1, 3)
    normals = radial.reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_along), np.arange(n_around), indexing="ij")
    a = i * n_around + j
    b = ((i + 1) % n_along) * n_around + j
    cc = ((i + 1) % n_along) * n_around + (j + 1) % n_around
    d = i * n_around + (j + 1) % n_around
    faces = np.concatenate([np.stack([a, b, cc], -1).reshape(-1, 3), np.stack([a, cc, d], -1).reshape(-1, 3)])
    # orient faces so that (v2 - v1) x (v3 - v1) points along the outward normal
    v = positions[faces]
    fn = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    flip = np.einsum("ij,ij->i", fn, normals[faces].mean(axis=1)) < 0
    faces[flip] = faces[flip][:, ::-1]
    return positions, normals, faces


def main(out: Path) -> None:
    positions, normals, faces = torus_knot()
    lines = ["# (2, 3) torus knot tube, written by tools/make_torus_knot.py", f"# {len(faces)} triangles"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in positions]
    lines += [f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in normals]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in faces + 1]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "scenes/meshes/torus-knot.obj")
