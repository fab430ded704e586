"""The ``lightgap`` command line: the only place that prints and chooses exit codes."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from . import __version__
from .errors import SceneError, VariantError

EXIT_OK, EXIT_FAIL, EXIT_INVALID = 0, 1, 2


def _cmd_validate(args) -> int:
    from .scene import load_scene, scene_files

    files: list[Path] = []
    for f in args.files:
        p = Path(f)
        files.extend(scene_files(p) if p.is_dir() else [p])
    if not files:
        print("lightgap validate: no scene files given", file=sys.stderr)
        return EXIT_INVALID
    bad = 0
    for f in files:
        try:
            scene = load_scene(f)
        except SceneError as e:
            bad += 1
            for issue in e.issues:
                print(issue)
        else:
            if args.verbose:
                print(f"{f}: ok ({len(scene.objects)} objects, {len(scene.lights)} lights, "
                      f"{sum(o.mesh.face_count for o in scene.objects)} triangles)")
    if bad:
        print(f"{bad} of {len(files)} scene files are invalid", file=sys.stderr)
    return EXIT_INVALID if bad else EXIT_OK


def _cmd_render(args) -> int:
    import numpy as np

    from . import bridge, variants
    from .exr import write_exr
    from .scene import load_scene

    try:
        scene = load_scene(args.file)
    except SceneError as e:
        print(e, file=sys.stderr)
        return EXIT_INVALID
    choice = variants.activate(args.variant)
    import mitsuba as mi

    integrator = {"type": "path", "max_depth": int(args.max_depth if args.max_depth is not None else scene.render.max_depth)}
    spp = args.spp or scene.render.spp
    start = time.perf_counter()
    mscene = bridge.load(scene, mi, integrator=integrator, spp=spp)
    image = np.asarray(mi.render(mscene, spp=spp, seed=args.seed), dtype=np.float32)
    seconds = time.perf_counter() - start
    out = Path(args.out) if args.out else Path("reports") / f"{scene.name}.exr"
    attrs = {
        "lightgap.scene": scene.name,
        "lightgap.scene_hash": scene.digest,
        "lightgap.spp": str(spp),
        "lightgap.seed": str(args.seed),
        "lightgap.integrator": repr(integrator),
        "lightgap.seconds": repr(seconds),
    }
    attrs.update({f"lightgap.version.{k}": v for k, v in variants.versions(choice).items()})
    write_exr(out, {"": image}, attrs)
    print(f"{out}: {scene.name}, {image.shape[1]}x{image.shape[0]}, {spp} spp, {choice.name}, {seconds:.2f} s")
    return EXIT_OK


def _cmd_variant(args) -> int:
    from . import variants

    choice = variants.activate(args.variant)
    for k, v in variants.versions(choice).items():
        print(f"{k}: {v}")
    for w in choice.warnings:
        print(f"note: {w}")
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lightgap", description="What local illumination misses, measured against Mitsuba 3.")
    p.add_argument("--version", action="version", version=f"lightgap {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("validate", help="check scene files; one line per problem (FILE: key.path: message)")
    v.add_argument("files", nargs="+", help="scene files or directories of them")
    v.add_argument("-v", "--verbose", action="store_true", help="also report the valid files")
    v.set_defaults(func=_cmd_validate)

    r = sub.add_parser("render", help="render a scene with Mitsuba (path tracing) to an EXR file")
    r.add_argument("file")
    r.add_argument("--spp", type=int, default=None, help="samples per pixel (default: the scene's render.spp)")
    r.add_argument("--max-depth", type=int, default=None, help="Mitsuba max_depth (-1 = unbounded)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", default=None, help="output .exr (default reports/SCENE.exr)")
    r.add_argument("--variant", default="auto", help="Mitsuba variant (default: auto)")
    r.set_defaults(func=_cmd_render)

    va = sub.add_parser("variant", help="show which Mitsuba variant is used and every version")
    va.add_argument("--variant", default="auto")
    va.set_defaults(func=_cmd_variant)

    try:
        from . import batch
    except ImportError:  # the batch runner is optional until it lands
        batch = None
    if batch is not None:
        b = sub.add_parser("run", help="render a batch of scenes, compare them and write the HTML report")
        batch.add_arguments(b)
        b.set_defaults(func=batch.run_command)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except VariantError as e:
        print(f"lightgap: {e}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print("lightgap: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
