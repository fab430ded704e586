"""Speed of Whitted ray tracing against a local shadowed frame of the same scene, on one machine, in one run.

Beason's smallpt box (``scenes/smallpt.toml``: a mirror ball and a glass ball) at ``--size`` × ``--size``
(512² by default, the camera's aspect kept square here), one stratified sample per pixel, W to ``--depth``
specular vertices (8). It times, interleaved after warm-up runs (kernels compiled and cached), the median of
``--repeat`` runs of

* ``local shadowed``: a whole local frame with shadow rays from a prepared renderer (primary rays, shadow
  rays, shading, the box filter; nothing reused from an earlier frame);
* ``whitted``: a whole W frame (the same first hit and shading, plus every level's reflected and refracted
  rays, their shading and shadow rays);

and reports ``ratio`` = whitted / local shadowed (the target is ≤ 3) and the rays W traced per level.

Usage::

    .venv/bin/python bench/bench_whitted.py [--size 512] [--depth 8] [--repeat 7] [--variant auto]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from compare.mitsuba import variants  # noqa: E402
from compare.scene import load_scene, scene_from_dict, set_key_path  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--depth", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--variant", default="auto")
    args = ap.parse_args()
    choice = variants.activate(args.variant)
    if choice.name.startswith("scalar"):
        print(f"Whitted ray tracing runs in a JIT variant; this is {choice.name}")
        return 2
    from compare.local.render import LocalRenderer
    from compare.whitted import WhittedRenderer

    base = load_scene(ROOT / "scenes" / "smallpt.toml")
    data = set_key_path(dict(base.raw), "camera.resolution", [args.size, args.size])
    scene = scene_from_dict(data, source=base.source, base_dir=base.base_dir)
    local = LocalRenderer(scene, spp=1)
    whitted = WhittedRenderer(scene, spp=1, depth=args.depth)

    def local_frame() -> None:
        local.reset()
        local.render(shading="phong", units="physical", shadows=True)

    def whitted_frame() -> None:
        whitted.render()

    for run in (local_frame, whitted_frame, local_frame, whitted_frame):  # warm-up: kernels compiled, cached
        run()
    times: dict[str, list[float]] = {"local shadowed": [], "whitted": []}
    for _ in range(args.repeat):
        for name, run in (("local shadowed", local_frame), ("whitted", whitted_frame)):
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    med = {name: statistics.median(t) for name, t in times.items()}
    print(f"smallpt {args.size}x{args.size}, 1 spp, depth {args.depth}, variant {choice.name}, "
          f"median of {args.repeat}")
    for name, t in med.items():
        print(f"  {name:15s} {t * 1e3:9.1f} ms")
    print(f"  ratio           {med['whitted'] / med['local shadowed']:9.2f}  (target <= 3)")
    print(f"  rays per level  {whitted.rays_per_level}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
