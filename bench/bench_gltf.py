"""glTF import speed: a 1-million-triangle glTF file read into a lightgap scene vs Mitsuba's own PLY loader.

The same mesh (a 708 × 708 grid: 1,002,528 triangles, 502,681 vertices with normals and texture coordinates) is written
once as a ``.glb`` (compare.scene.gltf.builder, pygltflib) and once as a binary PLY (what Mitsuba reads fastest).
Each round times, in one process and interleaved (so both see the same machine load):

- ``gltf``: :func:`compare.scene.load_scene` of the ``.glb``: the file read and checked, the accessors decoded,
  the primitive checked and made a mesh (normals normalised), the scene validated (its digest included);
- ``mitsuba ply``: ``mi.load_dict({"type": "ply", ...})`` of the PLY file (Mitsuba's C++ loader, which also
  builds its vertex buffers);

and prints each round's wall-clock times and the median ratio gltf / mitsuba (the target: ≤ 2; the exit status is
1 above it), and the same ratio of CPU time (every thread of the process: the file's SHA-256 is hashed in a thread
of its own while the file is decoded, so the wall-clock time is less than the CPU time where a second core is
free). A ``lightgap import`` of the same file (TOML + PLY written) and a ``load_scene`` of the TOML it writes are
timed once, for the record.

Usage::

    .venv/bin/python bench/bench_gltf.py [--triangles N] [--rounds R]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from compare import geometry  # noqa: E402
from compare.scene import load_scene  # noqa: E402
from compare.scene.gltf import import_gltf  # noqa: E402
from compare.scene.gltf.builder import GltfBuilder  # noqa: E402


def grid(triangles: int) -> geometry.TriangleMesh:
    """A wavy n×n grid of at least ``triangles`` triangles with normals and texture coordinates (float32 values)."""
    n = math.ceil((triangles / 2) ** 0.5)
    u = np.linspace(0.0, 1.0, n + 1, dtype=np.float32)
    x, z = np.meshgrid(u, u, indexing="xy")
    y = 0.05 * np.sin(12 * x) * np.cos(9 * z)
    positions = np.stack([x, y, z], -1).reshape(-1, 3).astype(np.float32)
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="xy")
    v00 = (j * (n + 1) + i).ravel()
    faces = np.concatenate([np.stack([v00, v00 + n + 1, v00 + 1], -1),
                            np.stack([v00 + 1, v00 + n + 1, v00 + n + 2], -1)])
    normals = geometry.vertex_normals_from_faces(positions.astype(np.float64), faces).astype(np.float32)
    return geometry.TriangleMesh(positions, faces, normals, np.stack([x, z], -1).reshape(-1, 2))


def write_files(folder: Path, mesh: geometry.TriangleMesh) -> tuple[Path, Path]:
    b = GltfBuilder()
    m = b.mesh(mesh.positions, mesh.faces, normals=mesh.normals, uvs=mesh.uvs)
    b.node(mesh=m, name="grid")
    b.node(camera=b.camera(0.8), translation=[0.5, 1.5, 2.0])
    glb = b.write(folder / "grid.glb")
    ply = folder / "grid.ply"
    geometry.write_ply(ply, mesh)
    return glb, ply


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--triangles", type=int, default=1_000_000)
    p.add_argument("--rounds", type=int, default=5)
    a = p.parse_args(argv)
    import mitsuba as mi

    from compare.mitsuba import variants

    choice = variants.activate("auto")
    with tempfile.TemporaryDirectory(prefix="lightgap-bench-gltf-") as tmp:
        return _run(Path(tmp), a, mi, choice.name)


def _run(folder: Path, a: argparse.Namespace, mi, variant: str) -> int:
    mesh = grid(a.triangles)
    glb, ply = write_files(folder, mesh)
    print(f"{mesh.face_count:,} triangles, {mesh.vertex_count:,} vertices; {glb.stat().st_size / 1e6:.1f} MB .glb, "
          f"{ply.stat().st_size / 1e6:.1f} MB .ply; Mitsuba {mi.__version__} ({variant})")
    load_scene(glb), mi.load_dict({"type": "ply", "filename": str(ply)})  # warm both up (imports, first allocations)
    rows, cpu = [], []
    for r in range(a.rounds):
        t, c = time.perf_counter(), time.process_time()
        scene = load_scene(glb)
        t_gltf, c_gltf = time.perf_counter() - t, time.process_time() - c
        t, c = time.perf_counter(), time.process_time()
        shape = mi.load_dict({"type": "ply", "filename": str(ply)})
        t_ply, c_ply = time.perf_counter() - t, time.process_time() - c
        assert scene.objects[0].mesh.face_count == shape.face_count() == mesh.face_count
        rows.append((t_gltf, t_ply))
        cpu.append((c_gltf, c_ply))
        print(f"round {r + 1}: gltf {t_gltf * 1e3:8.1f} ms   mitsuba ply {t_ply * 1e3:8.1f} ms   "
              f"ratio {t_gltf / t_ply:5.2f}   (CPU {c_gltf * 1e3:6.1f} / {c_ply * 1e3:6.1f} ms)")
    ratio = statistics.median(g / m for g, m in rows)
    print(f"median ratio gltf / mitsuba ply: {ratio:.2f} (target <= 2); of CPU time: "
          f"{statistics.median(g / m for g, m in cpu):.2f}")
    t = time.perf_counter()
    import_gltf(glb, folder / "imported" / "grid.toml")
    t_import = time.perf_counter() - t
    t = time.perf_counter()
    load_scene(folder / "imported" / "grid.toml")
    t_toml = time.perf_counter() - t
    print(f"lightgap import (TOML + PLY written): {t_import * 1e3:.0f} ms; "
          f"load_scene of that TOML: {t_toml * 1e3:.0f} ms")
    return 0 if ratio <= 2 else 1


if __name__ == "__main__":
    sys.exit(main())
