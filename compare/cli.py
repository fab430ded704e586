"""The ``lightgap`` command line: parses arguments, prints, and chooses the exit codes of its commands.

``validate``, ``render``, ``import`` and ``variant`` are here; ``lightgap run`` is the batch
runner's (:func:`compare.batch.run_command` prints its own progress and
chooses its own exit codes). Exit codes of this module:

====  ==================================================================
code  meaning
====  ==================================================================
0     success
1     a failure: an unwritable output, a renderer or an unexpected error
2     invalid input: a scene file, a command-line value (a glTF flag with
      no glTF file, a ``--camera`` the file lacks), an environment setting
      (``LIGHTGAP_MEMORY_LIMIT``)
130   interrupted (Ctrl-C)
====  ==================================================================

Without ``--debug`` (or ``LIGHTGAP_DEBUG=1``) no traceback is shown: an
unexpected exception becomes one line ``lightgap: <what>: <reason>`` and a
hint. Every line that can hold text from a scene file or a path goes through
:func:`compare.text.terminal_safe`.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, TextIO

from . import __version__
from .errors import ConfigError, InputFileError, SceneError, VariantError
from .text import terminal_safe

if TYPE_CHECKING:
    from .scene import Scene
    from .scene.gltf import GltfOptions

EXIT_OK, EXIT_FAIL, EXIT_INVALID = 0, 1, 2
EXIT_INTERRUPTED = 130
DEBUG_ENV = "LIGHTGAP_DEBUG"

#: ``lightgap render`` flags → the ``[render]`` setting each is checked as.
RENDER_FLAGS = {"spp": "--spp", "max_depth": "--max-depth", "seed": "--seed"}


def _say(text: object, stream: TextIO | None = None) -> None:
    """Print one message made safe for a terminal (control characters escaped, unencodable ones too)."""
    stream = stream if stream is not None else sys.stdout
    encoding = getattr(stream, "encoding", None) or "utf-8"
    safe = terminal_safe(str(text)).encode(encoding, "backslashreplace").decode(encoding)
    print(safe, file=stream)


def _err(text: object) -> None:
    _say(text, sys.stderr)


def _debug_from_env() -> bool:
    return os.environ.get(DEBUG_ENV, "").strip().lower() not in ("", "0", "false", "no", "off")


# --------------------------------------------------------------------------- validate


def _cmd_validate(args: argparse.Namespace) -> int:
    from .scene import expand_scene_paths, load_scene

    files, issues = expand_scene_paths(args.files)
    options = _gltf_options(args, files or None)
    if options is None:
        return EXIT_INVALID
    for issue in issues:
        _say(issue)
    if not files and not issues:
        _err("lightgap validate: no scene files given")
        return EXIT_INVALID
    bad = {i.file for i in issues}
    failed = False
    for f in files:
        try:
            scene = load_scene(f, gltf=options)
        except SceneError as e:
            bad.add(str(f))
            for issue in e.issues:
                _say(issue)
        except (ConfigError, KeyboardInterrupt):
            raise
        except Exception as e:  # one broken file must not stop the others
            if getattr(args, "debug", False):
                raise
            bad.add(str(f))
            failed = True
            _say(f"{f}: {_one_line(e)}")
        else:
            for warning in scene.warnings:  # valid, but probably not what was meant
                _say(f"{warning.file}: {warning.path}: warning: {warning.message}")
            if args.verbose:
                _say(f"{f}: ok ({len(scene.objects)} objects, {len(scene.lights)} lights, "
                     f"{sum(o.mesh.face_count for o in scene.objects)} triangles)")
    if bad:
        _err(f"{len(bad)} of {len(files) + len(set(i.file for i in issues))} scene files are invalid")
    return EXIT_FAIL if failed else EXIT_INVALID if bad else EXIT_OK


# --------------------------------------------------------------------------- glTF options


def _gltf_options(args: argparse.Namespace, files: list[Path] | list[str] | None, *, width: int | None = None,
                  height: int | None = None) -> GltfOptions | None:
    """The glTF options of ``args`` (:func:`compare.scene.gltf.arguments.gltf_options`), or None once the
    reason they are refused is said."""
    from .scene.gltf.arguments import gltf_options

    try:
        return gltf_options(args, files, width=width, height=height)
    except ValueError as e:
        _err(f"lightgap {args.command}: {e}")
        return None


# --------------------------------------------------------------------------- render


def _flag_problems(args: argparse.Namespace) -> list[str]:
    """``--spp: -5 is out of range; ...`` for each flag the [render] table refuses."""
    from .scene import check_render_setting

    out = []
    for key, flag in RENDER_FLAGS.items():
        value = getattr(args, key)
        message = None if value is None else check_render_setting(key, value)
        if message is not None:
            out.append(f"{flag}: {message}")
    if args.out is not None and "\0" in args.out:
        out.append("--out: the path contains a NUL character")
    return out


def _render_problem(scene: Scene, spp: int, spp_source: str) -> str | None:
    """Why this render cannot run (too many samples, too much memory), or None."""
    from . import limits

    cam = scene.camera
    samples = cam.width * cam.height * spp
    if samples >= 1 << 32:
        return (f"{spp_source}: {spp} samples per pixel at {cam.width}x{cam.height} is {samples:,} samples, "
                "more than Mitsuba's 2^32 per render; use fewer samples")
    message = limits.check_render_memory(scene, passes=1, bounces=0, local_spp=0, local_frames=0, measure=False)
    return None if message is None else f"{scene.source}: camera.resolution: {message}"


def _check_writable(out: Path) -> None:
    """Raise the OSError (naming the path) that writing ``out`` would raise, before anything is rendered."""
    if out.is_dir():
        raise IsADirectoryError(errno.EISDIR, "is a directory; --out names the .exr file to write", str(out))
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise NotADirectoryError(errno.ENOTDIR, "a part of the path is a file, not a directory", str(parent)) from None
    try:  # as the EXR writer will: a temporary file next to the target (root ignores permission bits)
        fd, probe = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".probe", dir=parent)
    except OSError as e:
        raise type(e)(e.errno, f"cannot write here: {e.strerror or e}", str(out)) from None
    os.close(fd)
    os.unlink(probe)


def _cmd_render(args: argparse.Namespace) -> int:
    import numpy as np

    from .exr import write_exr
    from .mitsuba import bridge, variants
    from .scene import load_scene

    problems = _flag_problems(args)
    for p in problems:
        _err(f"lightgap render: {p}")
    options = _gltf_options(args, [args.file])
    if problems or options is None:
        return EXIT_INVALID
    try:
        scene = load_scene(args.file, gltf=options)
    except SceneError as e:
        for issue in e.issues:
            _err(issue)
        return EXIT_INVALID
    spp = args.spp if args.spp is not None else scene.render.spp
    seed = args.seed if args.seed is not None else scene.render.seed
    max_depth = args.max_depth if args.max_depth is not None else scene.render.max_depth
    problem = _render_problem(scene, spp, "--spp" if args.spp is not None else f"{scene.source}: render.spp")
    if problem is not None:
        _err(f"lightgap render: {problem}")
        return EXIT_INVALID
    out = Path(args.out) if args.out else Path("reports") / f"{scene.name}.exr"
    _check_writable(out)
    choice = variants.activate(args.variant)
    import mitsuba as mi

    integrator = {"type": "path", "max_depth": int(max_depth)}
    start = time.perf_counter()
    mscene = bridge.load(scene, mi, integrator=integrator, spp=spp)
    image = np.asarray(mi.render(mscene, spp=spp, seed=seed), dtype=np.float32)
    seconds = time.perf_counter() - start
    attrs = {
        "lightgap.scene": scene.name,
        "lightgap.scene_hash": scene.digest,
        "lightgap.spp": str(spp),
        "lightgap.seed": str(seed),
        "lightgap.integrator": repr(integrator),
        "lightgap.seconds": repr(seconds),
    }
    attrs.update({f"lightgap.version.{k}": v for k, v in variants.versions(choice).items()})
    write_exr(out, {"": image}, attrs)
    _say(f"{out}: {scene.name}, {image.shape[1]}x{image.shape[0]}, {spp} spp, {choice.name}, {seconds:.2f} s")
    return EXIT_OK


# --------------------------------------------------------------------------- import


def _cmd_import(args: argparse.Namespace) -> int:
    from .scene.gltf import import_gltf, is_gltf

    if not is_gltf(args.file):
        _err(f"lightgap import: {args.file}: expected a glTF 2.0 file (.gltf or .glb)")
        return EXIT_INVALID
    for flag, value in (("--width", args.width), ("--height", args.height)):
        if value is not None and not 1 <= value <= 16384:
            _err(f"lightgap import: {flag}: {value} is out of range; expected [1, 16384]")
            return EXIT_INVALID
    options = _gltf_options(args, None, width=args.width, height=args.height)
    if options is None:
        return EXIT_INVALID
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".toml")
    scene, written = import_gltf(args.file, out, options)
    for warning in scene.warnings:
        _say(f"{warning.file}: {warning.path}: warning: {warning.message}" if warning.path
             else f"{warning.file}: warning: {warning.message}")
    _say(f"{out}: {scene.name}, {len(scene.objects)} objects, {len(scene.lights)} lights, "
         f"{sum(o.mesh.face_count for o in scene.objects):,} triangles ({len(written) - 1} files beside it)")
    return EXIT_OK


# --------------------------------------------------------------------------- variant


def _cmd_variant(args: argparse.Namespace) -> int:
    from .mitsuba import variants

    choice = variants.activate(args.variant)
    for k, v in variants.versions(choice).items():
        _say(f"{k}: {v}")
    for w in choice.warnings:
        _say(f"note: {w}")
    return EXIT_OK


# --------------------------------------------------------------------------- the parser and main


def build_parser() -> argparse.ArgumentParser:
    from .scene.gltf.arguments import add_gltf_arguments

    p = argparse.ArgumentParser(prog="lightgap",
                                description="What local illumination misses, measured against Mitsuba 3.")
    p.add_argument("--version", action="version", version=f"lightgap {__version__}")
    p.add_argument("--debug", action="store_true", default=False,
                   help=f"show the traceback of an unexpected error (also: {DEBUG_ENV}=1)")
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("validate", help="check scene files; one line per problem (FILE: key.path: message)")
    v.add_argument("files", nargs="+", help="scene files (TOML, glTF 2.0 .gltf/.glb) or directories of them")
    v.add_argument("-v", "--verbose", action="store_true", help="also report the valid files")
    add_gltf_arguments(v)
    v.set_defaults(func=_cmd_validate)

    r = sub.add_parser("render", help="render a scene with Mitsuba (path tracing) to an EXR file")
    r.add_argument("file")
    r.add_argument("--spp", type=int, default=None, help="samples per pixel (default: the scene's render.spp)")
    r.add_argument("--max-depth", type=int, default=None, help="Mitsuba max_depth (-1 = unbounded)")
    r.add_argument("--seed", type=int, default=None, help="seed (default: the scene's render.seed)")
    r.add_argument("--out", default=None, help="output .exr (default reports/SCENE.exr)")
    r.add_argument("--variant", default="auto", help="Mitsuba variant (default: auto)")
    add_gltf_arguments(r)
    r.set_defaults(func=_cmd_render)

    im = sub.add_parser("import", help="write a glTF 2.0 file (.gltf, .glb) as an editable TOML scene")
    im.add_argument("file")
    im.add_argument("--out", default=None, help="the TOML file to write (default: FILE with .toml); its meshes "
                                                "and embedded images are written beside it")
    im.add_argument("--width", type=int, default=None, help="image width (default 320)")
    im.add_argument("--height", type=int, default=None, help="image height (default: from the aspect ratio)")
    add_gltf_arguments(im)
    im.set_defaults(func=_cmd_import)

    va = sub.add_parser("variant", help="show which Mitsuba variant is used and every version")
    va.add_argument("--variant", default="auto")
    va.set_defaults(func=_cmd_variant)

    batch: ModuleType | None
    try:
        from . import batch
    except ImportError:  # the batch runner is optional until it lands
        batch = None
    if batch is not None:
        b = sub.add_parser("run", help="render a batch of scenes, compare them and write the HTML report")
        batch.add_arguments(b)
        b.set_defaults(func=batch.run_command)
    return p


def _one_line(e: BaseException) -> str:
    """``what: reason`` of an exception, on one line (an OSError with a file name: ``PATH: reason``)."""
    if isinstance(e, OSError) and e.filename is not None:
        reason = e.strerror or str(e)
        if e.filename2 is not None:
            return f"{os.fsdecode(e.filename)} -> {os.fsdecode(e.filename2)}: {reason}"
        return f"{os.fsdecode(e.filename)}: {reason}"
    if isinstance(e, MemoryError):
        return ("out of memory: the scene needs more than this machine has; lower its resolution, samples "
                "or triangles (LIGHTGAP_MEMORY_LIMIT sets what the estimates may use)")
    text = " ".join(str(e).split())
    if isinstance(e, OSError):
        return text or type(e).__name__
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (see the module notes)."""
    args = build_parser().parse_args(argv)
    args.debug = bool(args.debug or _debug_from_env())
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        _err("lightgap: interrupted")
        return EXIT_INTERRUPTED
    except ConfigError as e:
        _err(f"lightgap: {e}")
        return EXIT_INVALID
    except SceneError as e:  # a command that did not report its own
        for issue in e.issues:
            _err(issue)
        return EXIT_INVALID
    except InputFileError as e:
        _err(f"lightgap: {e}")
        return EXIT_INVALID
    except VariantError as e:
        _err(f"lightgap: {e}")
        return EXIT_FAIL
    except BrokenPipeError:
        # the reader went away (``lightgap validate scenes | head``): say nothing more on a closed stdout
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAIL
    except Exception as e:  # the last resort: one line instead of a traceback
        if args.debug:
            raise
        _err(f"lightgap: {_one_line(e)}")
        if not isinstance(e, (OSError, MemoryError)):
            _err(f"lightgap: rerun with --debug (or {DEBUG_ENV}=1) for the traceback")
        return EXIT_FAIL


if __name__ == "__main__":
    sys.exit(main())
