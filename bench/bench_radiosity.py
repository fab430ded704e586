"""Radiosity's cost on the Cornell box (issue 19): form factors + solve against the patch count, and the gathered image.

Prints two tables:

- form factors + solve (patches, rays, reciprocity, first shot, Gauss–Seidel)
  for 2 500, 10 000 and 40 000 patches (the largest patch size giving at least
  that many), with ``--rays`` rays per element and the rung's tolerance, and
  the growth exponent b of time ∝ patches^b (least squares on the logs);
  target: ≤ 10 s at 10 000 patches on 2 cores;
- the gathered layer at 512² (``--resolution``) and ``--spp`` samples per
  pixel (one frame at a reference pass's samples, the specular term not
  needed: the box is diffuse) against one pass of Mitsuba's direct
  illumination of the same scene at the same spp (the reference's own
  ``path`` integrator, max_depth 2); target ratio ≤ 2.

Each timing is the best of ``--repeat`` runs after a warm-up (Dr.Jit compiles
each kernel once; the kernel cache makes later runs the steady state).
``--threads`` sets Dr.Jit's worker threads (default: every core).

Usage::

    .venv/bin/python bench/bench_radiosity.py [--counts 2500 10000 40000] [--threads 2] [--repeat 2]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _best(fn, repeat: int) -> tuple[float, object]:
    """The fastest of ``repeat`` calls of ``fn``, and what that call returned."""
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        if (seconds := time.perf_counter() - t) < best:
            best, out = seconds, result
    return best, out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--counts", type=int, nargs="+", default=[2500, 10000, 40000])
    p.add_argument("--rays", type=int, default=256)
    p.add_argument("--resolution", type=int, default=512)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--repeat", type=int, default=2)
    a = p.parse_args(argv)

    from compare.mitsuba import variants

    choice = variants.activate("auto")
    import drjit as dr
    import mitsuba as mi

    if a.threads:
        dr.set_thread_count(a.threads)
    from compare.mitsuba.samples import PassSamples, sampler_seed
    from compare.radiosity import RadiosityRenderer, RadiositySettings, patch_size_for
    from compare.radiosity.rung import LIGHT_SAMPLES, TOLERANCE
    from compare.reference.render import ReferenceRenderer
    from compare.scene import load_scene, with_value

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"variant {choice.name}; Dr.Jit threads {dr.thread_count()}; {cores} cores; "
          f"load average {os.getloadavg()[0]:.1f}")
    scene = load_scene(ROOT / "scenes" / "cornell.toml")

    def solve(count: int):
        s = RadiositySettings(patch_size=patch_size_for(scene, count), rays=a.rays, light_samples=LIGHT_SAMPLES,
                              tolerance=TOLERANCE)
        return RadiosityRenderer(scene, s, mi=mi)

    solve(min(a.counts))  # warm-up: compile the kernels
    print(f"\nform factors + solve ({a.rays} rays per element, Gauss–Seidel to {TOLERANCE:g} unshot)")
    print(f"{'patches':>8} {'rays':>7} {'recipr.':>7} {'1st shot':>8} {'solve':>6} {'sweeps':>6} {'total s':>8}")
    sizes, times = [], []
    for count in a.counts:
        seconds, r = _best(lambda c=count: solve(c), a.repeat)
        st = r.stats  # type: ignore[attr-defined]
        part = st.seconds
        work = sum(part[k] for k in ("patches", "form_factor_rays", "reciprocity", "first_shot", "solve"))
        print(f"{st.patches:>8} {part['form_factor_rays']:>7.2f} {part['reciprocity']:>7.2f} "
              f"{part['first_shot']:>8.2f} {part['solve']:>6.2f} {st.solution.iterations:>6} {work:>8.2f}"
              f"   (with the display's set-up {seconds:.2f})")
        sizes.append(st.patches)
        times.append(work)
    if len(sizes) >= 2:
        b = np.polyfit(np.log(sizes), np.log(times), 1)[0]
        print(f"growth: time ∝ patches^{b:.2f}")

    print(f"\nthe gathered layer at {a.resolution}² and {a.spp} spp against one Mitsuba direct pass")
    big = with_value(with_value(scene, "camera.resolution", [a.resolution, a.resolution]), "render.spp", a.spp)
    r = RadiosityRenderer(big, RadiositySettings(patch_size=patch_size_for(big, 2500), rays=a.rays,
                                                 light_samples=LIGHT_SAMPLES, tolerance=TOLERANCE), mi=mi)
    ref = ReferenceRenderer(big)
    samples = PassSamples(sampler_seed(7, 0), a.spp)
    direct = ref._integrator(2)  # the reference's direct light: path, max_depth 2
    with mi.variant_context(ref.variant):
        ref._render_image(direct, 7, a.spp)  # warm-up
        t_mi, _ = _best(lambda: ref._render_image(direct, 7, a.spp), a.repeat)
    r.render(samples, specular=np.zeros((a.resolution, a.resolution, 3), np.float32))  # warm-up
    t_r, _ = _best(lambda: r.render(samples, specular=np.zeros((a.resolution, a.resolution, 3), np.float32)),
                   a.repeat)
    print(f"radiosity frame (Gouraud + gathered, one kernel) {t_r:.2f} s; Mitsuba direct {t_mi:.2f} s; "
          f"ratio {t_r / t_mi:.2f} (target ≤ 2)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
