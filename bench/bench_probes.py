"""Speed of local illumination with reflection probes (Le) against a local shadowed frame of the same scene.

Beason's smallpt box (``scenes/smallpt.toml``: a mirror ball and a glass ball, so two probes) at ``--size`` ×
``--size`` (512² by default, the camera's aspect kept square here), one stratified sample per pixel, probes of
6 × ``--probe``² texels (256² by default, a real-time engine's size). It times, interleaved after warm-up
runs (kernels compiled and cached), the median of ``--repeat`` runs of

* ``local shadowed``: a whole local frame with shadow rays from a prepared renderer (primary rays, shadow
  rays, shading, the box filter; nothing reused from an earlier frame);
* ``probes``: every probe's cube map rendered anew by the local renderer of the scene without the probe's
  object, prepared as the local frame's is (its BVH built once): the texels' rays, shading and shadow rays;
* ``le frame``: a whole Le frame from those probes (the same first hit, shading and shadow rays as the local
  frame, plus the mirror and glass look-ups);

and reports ``ratio`` = (probes + le frame) / local shadowed (the target is ≤ 2) and the texels per probe.

Usage::

    .venv/bin/python bench/bench_probes.py [--size 512] [--probe 256] [--repeat 7] [--variant auto]
"""

from __future__ import annotations

from ladder_frames import prepare, print_medians, timed_medians  # bench/ itself is on the path of a script run from it


def main() -> int:
    args, variant, scene, local_frame = prepare(__doc__.splitlines()[0], "reflection probes", probe=256)
    from compare.probes import ProbeRenderer

    probes = ProbeRenderer(scene, spp=1, size=args.probe)

    def probe_maps() -> None:  # rendered anew each run, as a frame of a moving scene needs
        probes.reset()
        probes.probes()

    def le_frame() -> None:  # the probes of probe_maps reused
        probes.local.reset()
        probes.render()

    runs = (("local shadowed", local_frame), ("probes", probe_maps), ("le frame", le_frame))
    med = timed_medians(runs, args.repeat)
    le = med["probes"] + med["le frame"]
    print_medians(f"smallpt {args.size}x{args.size}, 1 spp, {len(probes.objects)} probes of 6 x {args.probe}^2 "
                  f"texels, variant {variant}, median of {args.repeat}", med,
                  [("le (all)", f"{le * 1e3:9.1f} ms"),
                   ("ratio", f"{le / med['local shadowed']:9.2f}  (target <= 2)"),
                   ("frame ratio", f"{med['le frame'] / med['local shadowed']:9.2f}  (the probes reused)")])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
