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

from ladder_frames import prepare, print_medians, timed_medians  # bench/ itself is on the path of a script run from it


def main() -> int:
    args, variant, scene, local_frame = prepare(__doc__.splitlines()[0], "Whitted ray tracing", depth=8)
    from compare.whitted import WhittedRenderer

    whitted = WhittedRenderer(scene, spp=1, depth=args.depth)

    def whitted_frame() -> None:
        whitted.render()

    med = timed_medians((("local shadowed", local_frame), ("whitted", whitted_frame)), args.repeat)
    print_medians(f"smallpt {args.size}x{args.size}, 1 spp, depth {args.depth}, variant {variant}, "
                  f"median of {args.repeat}", med,
                  [("ratio", f"{med['whitted'] / med['local shadowed']:9.2f}  (target <= 3)"),
                   ("rays per level", f"{whitted.rays_per_level}")])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
