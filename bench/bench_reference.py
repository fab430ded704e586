"""Benchmark of the global-illumination reference (compare.reference); prints a table.

Run:  .venv/bin/python bench/bench_reference.py [--resolution 256] [--spp 32] [--passes 4] [--small 32]

1. Throughput on the Cornell box (path tracing, unbounded depth): the lightgap
   reference with every material forced through the ``lightgap_phong`` plugin,
   relative to plain ``mi.render`` of the same scene with Mitsuba's built-in
   ``diffuse`` (same process, same machine, interleaved). Target: ≥ 0.9.
   Throughput = samples / second of one pass's global image, median and best
   over the passes after the first (the first includes kernel compilation and
   is reported separately); the configurations are interleaved, a pass or two
   at a time, so that other processes on the machine slow them down alike.
2. Time to reach 1 % relative standard error of the image mean with the
   automatic variant versus ``scalar_rgb``, at a small resolution (``--small``,
   scalar is slow), 4 spp per pass, global + direct per pass.

The Cornell box is scenes/cornell.toml when present, else Mitsuba's
``cornell_box()`` data rebuilt here through ``compare.scene.scene_from_dict``.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from compare.mitsuba import bridge, variants  # noqa: E402
from compare.reference import ReferenceRenderer  # noqa: E402
from compare.scene import read_scene_file, scene_from_dict  # noqa: E402

WHITE = [0.885809, 0.698859, 0.666422]


def cornell_dict() -> dict:
    """Mitsuba's ``cornell_box()`` as a lightgap scene dict (same geometry, albedos, light and camera)."""
    path = ROOT / "scenes" / "cornell.toml"
    if path.is_file():
        return read_scene_file(path)
    rx = lambda a: {"axis": [1, 0, 0], "angle": a}  # noqa: E731
    ry = lambda a: {"axis": [0, 1, 0], "angle": a}  # noqa: E731
    return {
        "name": "cornell",
        "description": "Mitsuba's cornell_box(), rebuilt for the benchmark",
        "camera": {"origin": [0, 0, 3.9], "target": [0, 0, 0], "up": [0, 1, 0], "fov": 39.3077, "fov_axis": "x",
                   "resolution": [256, 256], "near_clip": 0.001, "far_clip": 100.0},
        "materials": {
            "white": {"color_diffuse": WHITE},
            "red": {"color_diffuse": [0.570068, 0.0430135, 0.0443706]},
            "green": {"color_diffuse": [0.105421, 0.37798, 0.076425]},
            "lamp": {"color_diffuse": WHITE, "emission": [18.387, 13.9873, 6.75357]},
        },
        "objects": [
            {"name": "floor", "shape": "rectangle", "material": "white",
             "transform": {"rotate": rx(-90), "translate": [0, -1, 0]}},
            {"name": "ceiling", "shape": "rectangle", "material": "white",
             "transform": {"rotate": rx(90), "translate": [0, 1, 0]}},
            {"name": "back", "shape": "rectangle", "material": "white", "transform": {"translate": [0, 0, -1]}},
            {"name": "green-wall", "shape": "rectangle", "material": "green",
             "transform": {"rotate": ry(-90), "translate": [1, 0, 0]}},
            {"name": "red-wall", "shape": "rectangle", "material": "red",
             "transform": {"rotate": ry(90), "translate": [-1, 0, 0]}},
            {"name": "small-box", "shape": "cube", "material": "white",
             "transform": {"scale": 0.3, "rotate": ry(-17), "translate": [0.335, -0.7, 0.38]}},
            {"name": "large-box", "shape": "cube", "material": "white",
             "transform": {"scale": [0.3, 0.61, 0.3], "rotate": ry(18.25), "translate": [-0.33, -0.4, -0.28]}},
            {"name": "light", "shape": "rectangle", "material": "lamp",
             "transform": {"scale": [0.23, 0.19, 1], "rotate": rx(90), "translate": [0, 0.99, 0.01]}},
        ],
        "render": {"spp": 64, "passes": 4, "max_depth": -1, "bounces": 4},
    }


def cornell(resolution: int, *, glossy: float = 0.0):
    d = copy.deepcopy(cornell_dict())
    d["camera"]["resolution"] = [resolution, resolution]
    if glossy > 0:  # a (negligible) specular term, so the plugin traces its glossy lobe too
        for m in d["materials"].values():
            m["k_specular"] = glossy
            m["exponent"] = 20.0
    return scene_from_dict(d, source="<bench cornell>")


def plain_mitsuba(mscene, mi, spp: int, passes: int, seed0: int = 1000) -> list[float]:
    """Seconds per ``mi.render`` of a loaded Mitsuba scene (built-in ``diffuse`` materials), per pass."""
    import drjit as dr

    out = []
    for p in range(passes):
        t = time.perf_counter()
        np.array(mi.render(mscene, seed=dr.opaque(mi.UInt32, seed0 + p), spp=spp))
        out.append(time.perf_counter() - t)
    return out


def lightgap_global(renderer: ReferenceRenderer, spp: int, passes: int) -> list[float]:
    """Seconds of each pass's global image in the reference (``ReferenceResult.pass_seconds``)."""
    res = renderer.render(spp=spp, passes=passes, bounces=1, seed=7)
    return [g for g, _ in res.pass_seconds]


def throughput(args, auto) -> list[tuple[str, str]]:
    import mitsuba as mi

    rows = []
    scene = cornell(args.resolution)
    samples = args.resolution**2 * args.spp
    with mi.variant_context(auto.name):
        forced = ReferenceRenderer(scene, variant_choice=auto, force_plugin=True)
        glossy = ReferenceRenderer(cornell(args.resolution, glossy=1e-6), variant_choice=auto, force_plugin=True)
        plain = bridge.load(scene, mi, integrator={"type": "path", "max_depth": -1})  # loaded once, like ours
        first = {"plain": plain_mitsuba(plain, mi, args.spp, 1)[0],
                 "forced": lightgap_global(forced, args.spp, 2)[0],
                 "glossy": lightgap_global(glossy, args.spp, 2)[0]}
        timings: dict[str, list[float]] = {"plain": [], "forced": [], "glossy": []}
        # interleaved, a few passes at a time, so that load from other processes hits every configuration alike
        for rep in range(args.repeats):
            timings["plain"] += plain_mitsuba(plain, mi, args.spp, args.passes, 2000 + 100 * rep)
            timings["forced"] += lightgap_global(forced, args.spp, args.passes)
            timings["glossy"] += lightgap_global(glossy, args.spp, args.passes)
        full = forced.render(spp=args.spp, passes=2, bounces=4, seed=9)
    med = {k: samples / statistics.median(v) for k, v in timings.items()}
    best = {k: samples / min(v) for k, v in timings.items()}
    n = len(timings["plain"])
    rows.append((f"Cornell {args.resolution}², path tracing (max_depth -1), {args.spp} spp per pass, {n} passes "
                 f"each (interleaved), variant {auto.name}", ""))
    rows.append(("plain mi.render, built-in diffuse",
                 f"{med['plain'] / 1e6:.2f} M samples/s median, {best['plain'] / 1e6:.2f} best "
                 f"(first pass {first['plain']:.2f} s)"))
    rows.append(("lightgap reference, every material via lightgap_phong",
                 f"{med['forced'] / 1e6:.2f} M samples/s median, {best['forced'] / 1e6:.2f} best "
                 f"(first pass {first['forced']:.2f} s)"))
    rows.append(("  ratio to plain mi.render (target >= 0.9)",
                 f"{med['forced'] / med['plain']:.3f} (medians), {best['forced'] / best['plain']:.3f} (best)"))
    rows.append(("lightgap_phong with its glossy lobe traced (rho_s = 1e-6)",
                 f"{med['glossy'] / 1e6:.2f} M samples/s median, {best['glossy'] / 1e6:.2f} best"))
    rows.append(("  ratio to plain mi.render",
                 f"{med['glossy'] / med['plain']:.3f} (medians), {best['glossy'] / best['plain']:.3f} (best)"))
    per_pass = full.timings["render"] / full.passes
    rows.append(("full reference pass (global + G_1..G_4), every material via the plugin",
                 f"{per_pass:.2f} s per pass ({per_pass * med['plain'] / samples:.1f}× one plain render)"))
    return rows


def time_to_target(args, auto) -> list[tuple[str, str]]:
    rows = [(f"Time to 1 % relative standard error of the image mean, Cornell {args.small}² "
             f"(small: scalar_rgb is slow), 4 spp per pass, global + direct", "")]
    scene = cornell(args.small)
    for force in (False, True):
        label = "all via lightgap_phong" if force else "built-in diffuse"
        results = {}
        for name, choice in (("auto", auto), ("scalar_rgb", "scalar_rgb")):
            if name == "scalar_rgb" and args.skip_scalar:
                continue
            r = ReferenceRenderer(scene, variant_choice=choice, force_plugin=force)
            res = r.render(spp=4, target_error=0.01, time_budget=args.scalar_budget, bounces=1, seed=3)
            results[name] = res
            rows.append((f"{label}: {res.variant}",
                         f"{res.timings['render']:.2f} s, {res.passes} passes, {res.spp_total} spp, "
                         f"reached {res.reached_error:.4f} ({res.stop_reason})"))
        if len(results) == 2:
            a, s = results["auto"], results["scalar_rgb"]
            speed_a = a.spp_total / a.timings["render"]
            speed_s = s.spp_total / s.timings["render"]
            rows.append((f"  {label}: automatic variant faster by", f"{speed_a / speed_s:.1f}× (samples per second)"))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--spp", type=int, default=32, help="samples per pixel per pass")
    parser.add_argument("--passes", type=int, default=2, help="passes per configuration per repeat")
    parser.add_argument("--repeats", type=int, default=6)
    parser.add_argument("--small", type=int, default=32, help="resolution of the auto-vs-scalar comparison")
    parser.add_argument("--scalar-budget", type=float, default=300.0, help="seconds per scalar run at most")
    parser.add_argument("--skip-scalar", action="store_true")
    args = parser.parse_args(argv)
    auto = variants.choose_variant("auto")
    variants.activate(auto.name)
    rows = throughput(args, auto) + [("", "")] + time_to_target(args, auto)
    width = max(len(a) for a, _ in rows)
    print(f"lightgap reference benchmark — {variants.versions(auto)['platform']}")
    for a, b in rows:
        print(f"{a:<{width}}  {b}" if b or not a else f"\n{a}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
