"""Benchmark of compare.metrics: all metrics and the full gap decomposition, relative to HDR-FLIP.

Run as ``python bench/bench_metrics.py [--size 512] [--passes 8] [--repeat 5] [--emitter both]``.
One synthetic 512² scene (a sphere with a specular highlight above a floor lit
by a point light: a shadow, an inverse-square falloff, indirect light that
fills the shadow, background pixels), 8 passes of D, G and 3 bounce counts G_k,
with multiplicative noise.  Every timing is the best of ``--repeat`` runs in
the same process, and every ratio is against HDR-FLIP on the same pair
(local vs. the mean of the global passes) in the same run.  "All 13 metrics +
decomposition" is HDR-FLIP alone + ``compute_all`` of the 12 other metrics +
``decompose``: the work of ``compute_all`` of all 13 and ``decompose``, with
FLIP timed once.  The metric threads (``LIGHTGAP_THREADS``, default: the CPUs
available) are printed; FLIP runs its own OpenMP threads in every case.

Why two scenes: HDR-FLIP runs one LDR-FLIP evaluation per exposure, and the
number of exposures N follows the reference's dynamic range (7 with the light
source in view, 5 without).  LDR-FLIP alone is one more evaluation, so the
target (all 13 + decomposition ≤ 1.5 × HDR-FLIP) leaves everything else
0.5·N − 1 FLIP evaluations: 2.5 at N = 7, 1.5 at N = 5 (and 1 at N = 4).
Each scene's summary prints what everything else used, in FLIP evaluations
(HDR-FLIP's time / N).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from compare import metrics  # noqa: E402
from compare.threads import thread_count  # noqa: E402


def synthetic_scene(size: int, passes: int, bounces: int = 3, seed: int = 0, emitter: bool = True) -> dict:
    """A sphere above a floor under a light, as the renderers would give it (float32).

    With ``emitter`` a small area light of radiance 15 is in view (as in a
    Cornell box): both renderers show its emission, and it sets the dynamic
    range, hence the number of exposures HDR-FLIP evaluates.
    """
    rng = np.random.default_rng(seed)
    v, u = np.meshgrid(np.linspace(1.0, -1.0, size), np.linspace(-1.0, 1.0, size), indexing="ij")
    ids = np.zeros((size, size), np.int32)
    floor = v < 0.35
    ids[floor] = 1
    # Floor: point light above-left; irradiance ∝ cosθ / r² on a plane (x = u, z = depth from v).
    z = 1.0 / np.maximum(0.35 - v, 0.05)
    px, pz = u * z * 0.5, z
    lx, ly, lz = -0.5, 1.5, 2.5
    r2 = (px - lx) ** 2 + ly ** 2 + (pz - lz) ** 2
    E_floor = 6.0 * ly / r2 ** 1.5
    albedo_floor = np.array([0.6, 0.55, 0.5])
    L = np.where(floor[..., None], albedo_floor / np.pi * E_floor[..., None], 0.0)
    # Sphere: disc in the image, Lambert + Blinn-Phong highlight (HDR peak).
    cx, cy, rad = 0.1, 0.2, 0.3
    du, dv = (u - cx) / rad, (v - cy) / rad
    on_sphere = du * du + dv * dv < 1.0
    nz = np.sqrt(np.clip(1.0 - du * du - dv * dv, 0.0, 1.0))
    n = np.stack([du, dv, nz], axis=-1)
    l_dir = np.array([-0.5, 0.7, 0.5]) / np.linalg.norm([-0.5, 0.7, 0.5])
    h = (l_dir + np.array([0.0, 0.0, 1.0])) / np.linalg.norm(l_dir + np.array([0.0, 0.0, 1.0]))
    cos_l = np.clip(n @ l_dir, 0.0, None)
    spec = np.clip(n @ h, 0.0, None) ** 60 * (60 + 8) / (8 * np.pi) * 0.4
    albedo_sphere = np.array([0.2, 0.4, 0.8])
    L_sphere = (albedo_sphere / np.pi + spec[..., None]) * cos_l[..., None] * 2.0
    L = np.where(on_sphere[..., None], L_sphere, L)
    ids[on_sphere] = 2
    # Shadow of the sphere on the floor: an ellipse below-right of it.
    shadow = floor & (((u - 0.3) / 0.35) ** 2 + ((v + 0.2) / 0.12) ** 2 < 1.0)
    Lv = np.where(shadow[..., None], 0.0, L)
    D = Lv
    # Indirect: a smooth fill, stronger near the sphere (colour bleeding), and sky for the background.
    near = np.exp(-(((u - 0.2) / 0.5) ** 2 + ((v + 0.1) / 0.3) ** 2))
    indirect = (0.03 + 0.05 * near)[..., None] * np.where(floor[..., None], albedo_floor + 0.3 * albedo_sphere,
                                                          albedo_sphere)
    indirect = np.where(((ids > 0))[..., None], indirect, 0.02)
    G = D + indirect
    rho_a = np.where(floor[..., None], albedo_floor, np.where(on_sphere[..., None], albedo_sphere + 0.4, 0.0))

    def noisy(image, sigma, count):
        noise = rng.standard_normal((count,) + image.shape) * sigma
        return (image[None] * np.abs(1.0 + noise)).astype(np.float32)

    if emitter:
        lamp = ((u + 0.6) / 0.12) ** 2 + ((v - 0.8) / 0.06) ** 2 < 1.0
        for image in (L, Lv, D, G):
            image[lamp] = 15.0
        ids[lamp] = 3
    G_k = [np.where(ids[..., None] == 3, G, D + f * indirect) for f in np.linspace(0.0, 0.95, bounces)]
    return {
        "local": L.astype(np.float32),
        "local_shadowed": Lv.astype(np.float32),
        "direct_passes": noisy(D, 0.05, passes),
        "global_passes": noisy(G, 0.15, passes),
        "bounce_passes": np.stack([noisy(g, 0.15, passes) for g in G_k]),
        "object_id": ids,
        "object_names": ["background", "floor", "sphere", "light"],
        "ambient_reflectance": rho_a.astype(np.float32),
    }


def timed(function, *args, **kwargs) -> tuple[float, float, object]:
    """(wall seconds, CPU seconds of this process, all threads, result) of one call."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = function(*args, **kwargs)
    return time.perf_counter() - wall, time.process_time() - cpu, result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--passes", type=int, default=8)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--emitter", choices=("both", "in-view", "none"), default="both",
                        help="a light source in view (as in a Cornell box: high dynamic range, more HDR-FLIP "
                             "exposures), none (fewer exposures: a faster HDR-FLIP), or both, one after the other")
    args = parser.parse_args(argv)
    cases = {"both": (True, False), "in-view": (True,), "none": (False,)}[args.emitter]
    summary = [run_case(args, emitter) for emitter in cases]
    print()
    for line in summary:
        print(line)
    return 0


def run_case(args, emitter: bool) -> str:
    """Print the table of one scene; return its one-line summary."""
    scene = synthetic_scene(args.size, args.passes, emitter=emitter)
    reference = scene["global_passes"].mean(axis=0, dtype=np.float64)
    test = scene["local"]
    display = metrics.DisplayModel(exposure=0.0, tone_mapper="aces")

    def options(name):
        if name == "psnr":
            return {"peak": 10.0}
        return {"display": display} if metrics.METRICS[name].domain == "display" else {}

    steps = {"HDR-FLIP alone": lambda: metrics.flip_hdr(reference, test, display=display)}
    for name in metrics.METRICS:
        steps[f"  {name}"] = lambda name=name: metrics.compute(name, reference, test, **options(name))
    others = [n for n in metrics.METRICS if n != "flip_hdr"]
    steps["compute_all, the 12 others (shared conversions)"] = lambda: metrics.compute_all(
        reference, test, names=others, display=display, peak=10.0)
    steps["decompose (D, G, 3 bounce counts, 3 objects, ambient fit)"] = lambda: metrics.decompose(**scene)
    steps["compute_all_with_noise (8 linear metrics, jackknife CIs)"] = lambda: metrics.compute_all_with_noise(
        scene["global_passes"], test, peak=10.0)
    steps["significance_map (t null, Benjamini-Hochberg)"] = lambda: metrics.significance_map(
        scene["global_passes"], test)

    # Interleaved rounds, best of each: a load that comes and goes on a shared machine
    # then hits every step alike instead of one of them.
    wall = {k: float("inf") for k in steps}
    cpu = {k: float("inf") for k in steps}
    flip = None
    for _ in range(args.repeat):
        for label, step in steps.items():
            w, c, result = timed(step)
            wall[label], cpu[label] = min(wall[label], w), min(cpu[label], c)
            if label == "HDR-FLIP alone":
                flip = result
    # HDR-FLIP is timed once, alone: compute_all would run the same call again, and on a shared
    # machine FLIP's own run-to-run spread (its OpenMP threads) would swamp what the others cost.
    main_steps = ("HDR-FLIP alone", "compute_all, the 12 others (shared conversions)",
                  "decompose (D, G, 3 bounce counts, 3 objects, ambient fit)")
    extra_steps = ("compute_all_with_noise (8 linear metrics, jackknife CIs)",
                   "significance_map (t null, Benjamini-Hochberg)")
    for label, parts in (("= all 13 metrics + decomposition", main_steps),
                         ("= all of the above", main_steps + extra_steps)):
        wall[label] = sum(wall[p] for p in parts)
        cpu[label] = sum(cpu[p] for p in parts)

    base_wall, base_cpu = wall["HDR-FLIP alone"], cpu["HDR-FLIP alone"]
    print(f"compare.metrics benchmark: {args.size}x{args.size}, {args.passes} passes, best of {args.repeat} "
          f"interleaved rounds, emitter {'' if emitter else 'not '}in view; HDR-FLIP used "
          f"{flip.parameters['num_exposures']} exposures; {thread_count()} metric threads")
    print(f"{'step':62s} {'wall s':>7s} {'x FLIP':>7s} {'CPU s':>7s} {'x FLIP':>7s}")
    for label in wall:
        print(f"{label:62s} {wall[label]:7.3f} {wall[label] / base_wall:7.2f} "
              f"{cpu[label]:7.3f} {cpu[label] / base_cpu:7.2f}")
    print()
    key = "= all 13 metrics + decomposition"
    n = flip.parameters["num_exposures"]
    evaluation = base_wall / n  # one FLIP evaluation, as HDR-FLIP runs it per exposure
    rest = wall[key] - base_wall - evaluation  # all but HDR-FLIP and LDR-FLIP's own evaluation
    return (f"{n} HDR-FLIP exposures (emitter {'' if emitter else 'not '}in view): "
            f"all 13 metrics + decomposition = {wall[key] / base_wall:.2f}x HDR-FLIP wall, "
            f"{cpu[key] / base_cpu:.2f}x CPU (target <= 1.5x); all but the FLIP evaluations took "
            f"{rest / evaluation:.2f} of them, of the {0.5 * n - 1:g} the target leaves")


if __name__ == "__main__":
    raise SystemExit(main())
