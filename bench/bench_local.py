"""Speed of the local renderer against Mitsuba's own primary-ray pass, on one machine, in one run.

A 512 × 512 view of a ~100k-triangle sphere (Blinn-Phong material, a point light, a directional
light and an ambient sky), ``--spp`` sub-pixel samples per pixel on both sides. For each shading
frequency it times

* ``frame``: a whole local frame from a prepared renderer (vertex stage and BVH built once):
  primary rays, interpolation, shading and the box filter, nothing reused from earlier frames;
* ``shared``: a frame that reuses the primary visibility of an earlier one (as
  :func:`compare.local.render_local_set` does for its 4–6 frames per scene);
* ``mitsuba aov``: ``mi.render`` of the same scene with the ``aov`` integrator
  (``dd.y:depth,nn:sh_normal``), the same sample positions (stratified, no jitter), i.e.
  Mitsuba casting the same primary rays and filtering two AOVs;

interleaved, after warm-up runs (kernels compiled and cached), reporting the median of
``--repeat`` runs. ``ratio`` = frame / Mitsuba aov (the target is ≤ 1.5). Peak memory is the
peak of Dr.Jit's allocations during one whole frame above what was allocated before it (its
allocator's watermark), plus the NumPy images the frame returns.

Usage::

    .venv/bin/python bench/bench_local.py [--spp 4] [--repeat 9] [--size 512] [--variant auto]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from compare.mitsuba import bridge, variants  # noqa: E402
from compare.scene import scene_from_dict  # noqa: E402


def bench_scene(size: int, spp: int, specular: bool = True) -> dict:
    mat = {"model": "blinn-phong", "k_diffuse": 0.6, "color_diffuse": [0.9, 0.5, 0.3]}
    if specular:
        mat.update(k_specular=0.3, exponent=40.0)
    return {
        "name": "bench-sphere",
        "camera": {"origin": [0.4, 0.9, 3.0], "target": [0.0, 0.0, 0.0], "fov": 45.0, "resolution": [size, size]},
        "materials": {"m": mat},
        # 2·316·158 = 99 856 triangles
        "objects": [{"name": "ball", "shape": "sphere", "material": "m", "segments": 316, "rings": 159,
                     "transform": {"rotate": [{"axis": [1.0, 0.0, 0.0], "angle": -60.0}]}}],
        "lights": [{"type": "point", "position": [2.0, 2.5, 3.0], "intensity": 20.0},
                   {"type": "directional", "direction": [-0.5, -0.2, -1.0], "irradiance": 0.6},
                   {"type": "ambient", "radiance": 0.05}],
        "render": {"local_spp": spp},
    }


def _rss_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--variant", default="auto")
    args = ap.parse_args(argv)

    choice = variants.activate(args.variant)
    import drjit as dr
    import mitsuba as mi

    from compare.local import LocalRenderer
    from compare.local.cameras import matching_sampler

    scene = scene_from_dict(bench_scene(args.size, args.spp))
    faces = sum(o.mesh.face_count for o in scene.objects)
    mi.load_dict({"type": "scene"})  # start Mitsuba and Dr.Jit before measuring what the renderer holds
    rss0 = _rss_kib("VmRSS")
    t0 = time.perf_counter()
    renderer = LocalRenderer(scene, mi=mi)
    dr.sync_thread()
    setup_local = time.perf_counter() - t0
    held_local = _rss_kib("VmRSS") - rss0

    # Mitsuba's primary-ray pass: the same geometry and samples (a diffuse copy: the aov integrator
    # evaluates no BSDF for depth and normals, and this keeps the benchmark free of the plugin)
    ref_scene = scene_from_dict(bench_scene(args.size, args.spp, specular=False))
    t0 = time.perf_counter()
    d = bridge.to_mitsuba_dict(ref_scene, mi, integrator={"type": "aov", "aovs": "dd.y:depth,nn:sh_normal"},
                               spp=args.spp)
    d["sensor"]["sampler"] = matching_sampler(args.spp)
    ms = mi.load_dict(d, optimize=False)
    setup_mitsuba = time.perf_counter() - t0

    def mitsuba_frame():
        img = mi.render(ms, spp=args.spp)
        return np.asarray(img)  # to the host, like the local frame's NumPy images

    def local_frame(shading):
        renderer.reset()
        return renderer.render(shading=shading)

    def shared_frame(shading):
        return renderer.render(shading=shading)

    shadings = ("flat", "gouraud", "phong")
    for _ in range(2):  # warm-up: compile (or load from the kernel cache) every kernel
        mitsuba_frame()
        for s in shadings:
            local_frame(s)
            shared_frame(s)

    times = {k: [] for k in ["mitsuba"] + [f"{s}:{m}" for s in shadings for m in ("frame", "shared")]}
    for _ in range(args.repeat):
        t = time.perf_counter()
        mitsuba_frame()
        times["mitsuba"].append(time.perf_counter() - t)
        for s in shadings:
            t = time.perf_counter()
            local_frame(s)
            times[f"{s}:frame"].append(time.perf_counter() - t)
            t = time.perf_counter()
            shared_frame(s)
            times[f"{s}:shared"].append(time.perf_counter() - t)

    # memory: Dr.Jit's allocation watermark during one whole frame, above what was allocated before it
    backend = dr.backend_v(mi.Float)

    def frame_memory(fn) -> tuple[int, int]:
        dr.sync_thread()
        dr.flush_malloc_cache()  # freed blocks kept for reuse would hide the frame's allocations
        dr.detail.malloc_clear_statistics()
        before = dr.detail.malloc_watermark(backend)
        out = fn()
        dr.sync_thread()
        host = sum(a.nbytes for a in out.layers().values()) if hasattr(out, "layers") else out.nbytes
        return dr.detail.malloc_watermark(backend) - before, host

    peaks = {s: frame_memory(lambda s=s: local_frame(s)) for s in shadings}
    peaks["mitsuba"] = frame_memory(mitsuba_frame)
    med = {k: statistics.median(v) * 1e3 for k, v in times.items()}
    mit = med["mitsuba"]

    print(f"lightgap local renderer benchmark: {args.size}x{args.size}, {args.spp} spp, {faces} triangles, "
          f"variant {choice.name}, median of {args.repeat}")
    print(f"setup: local renderer {setup_local * 1e3:.0f} ms (vertex stage + BVH; resident memory +{held_local / 1024:.0f} MiB), "
          f"Mitsuba scene {setup_mitsuba * 1e3:.0f} ms")
    print()
    print(f"{'shading':<10}{'frame [ms]':>12}{'shared [ms]':>13}{'mitsuba aov [ms]':>18}{'ratio':>8}"
          f"{'peak mem [MiB]':>18}")
    for s in shadings:
        peak = f"{peaks[s][0] / 2**20:.0f} + {peaks[s][1] / 2**20:.0f}"
        print(f"{s:<10}{med[f'{s}:frame']:>12.1f}{med[f'{s}:shared']:>13.1f}{mit:>18.1f}"
              f"{med[f'{s}:frame'] / mit:>8.2f}{peak:>18}")
    print()
    print("frame: whole frame, nothing reused; shared: reusing the primary visibility; ratio = frame / mitsuba aov")
    print(f"peak mem: Dr.Jit's peak allocation during one whole frame above what it held before + the frame's "
          f"NumPy images; Mitsuba aov frame: {peaks['mitsuba'][0] / 2**20:.0f} + {peaks['mitsuba'][1] / 2**20:.0f} MiB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
