"""``lightgap run``: its arguments, its log lines on the terminal, and its exit codes."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TextIO

from ..presets import RenderOptions
from ..scene.gltf import GltfOptions, is_gltf, option_problem
from ..scene.gltf.arguments import add_gltf_arguments, gltf_options
from ..text import terminal_safe
from .cluster import parse_scheduler
from .outcomes import BatchError, ClusterError, OutputError
from .planning import DEFAULT_SCENES, expand_files
from .run import duration_text, run_batch
from .store import DEFAULT_OUT
from .sweeps import check_sweep_product, parse_sweep

log = logging.getLogger("compare.batch")

#: ``lightgap run``'s exit codes: every point rendered or cached; some failed (or the folder could not be
#: written); bad arguments or nothing to render; interrupted (the finished points are kept).
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the options of ``lightgap run`` to ``parser``."""
    parser.add_argument("files", nargs="*", metavar="FILE",
                        help="scene files (TOML, glTF 2.0 .gltf/.glb) or directories of them "
                             f"(default: every scene in {DEFAULT_SCENES}/)")
    parser.add_argument("--quality", choices=("preview", "final"), default="preview",
                        help="preview: at most 160 px on the long side, few samples (default); "
                             "final: the scenes' own [render] settings")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--spp", type=int, default=None, metavar="N",
                       help="reference samples per pixel per pass (overrides the preset and the scenes)")
    group.add_argument("--target-error", type=float, default=None, metavar="X",
                       help="render reference passes until their relative standard error is below X")
    parser.add_argument("--sweep", action="append", default=[], metavar="KEY=V1,V2,...",
                        help="sweep a scene key path over TOML values, e.g. materials.white.exponent=1,4,16 "
                             "(repeat for a Cartesian product; replaces the scenes' own [sweep])")
    parser.add_argument("--out", default=str(DEFAULT_OUT), metavar="DIR",
                        help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="scenes rendered in parallel processes (default 1: each render uses every core)")
    parser.add_argument("--variant", default="auto",
                        help="Mitsuba variant (default: auto; with --scheduler, every worker's)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS|local:N",
                        help="render on a Dask cluster: a scheduler's address (tcp://HOST:8786), or local:N to start "
                             "N worker processes here (see README, Running on a cluster)")
    parser.add_argument("--shared-fs", action="store_true",
                        help="with --scheduler: the workers see the output folder at the same path; they write each "
                             "point there and only its name travels")
    parser.add_argument("--no-report", action="store_true", help="write the EXR and metrics files only")
    parser.add_argument("-q", "--quiet", action="store_true", help="only warnings and errors")
    parser.add_argument("--backend", default=None, help=argparse.SUPPRESS)  # module:factory, for tests
    add_gltf_arguments(parser)


def _gltf_problems(gltf: GltfOptions, found: Sequence[Path]) -> list[str]:
    """Each glTF file of the batch that ``--gltf-scene`` or ``--camera`` does not fit (``FILE: /cameras: ...``)."""
    problems = (option_problem(path, gltf) for path in found if is_gltf(path))
    return [str(issue) for e in problems if e is not None for issue in e.issues]


def _check_cluster_options(scheduler: str | None, shared_fs: bool, jobs: int) -> None:
    """``--scheduler`` parses and goes with neither ``--jobs`` (``local:N`` is its cluster form) nor nothing."""
    if scheduler is None:
        if shared_fs:
            raise ValueError("--shared-fs: needs --scheduler (it says the Dask workers see the output folder)")
        return
    parse_scheduler(scheduler)
    if jobs != 1:
        raise ValueError("--jobs: not with --scheduler (the cluster's workers render in parallel; "
                         "local:N is --jobs N on a Dask cluster)")


class _TerminalFormatter(logging.Formatter):
    """Log lines with every control character of scene text (names, paths, reasons) made visible."""

    def format(self, record: logging.LogRecord) -> str:
        return terminal_safe(super().format(record))


def run_command(args: argparse.Namespace, *, stream: TextIO | None = None) -> int:
    """Run ``lightgap run`` with parsed ``args``; returns the exit code.

    0: every scene point rendered or cached; 1: some failed (each reported
    with its reason), a file given does not exist, or the Dask cluster of
    ``--scheduler`` cannot be used (unreachable, lost, no worker able to
    render); 2: bad arguments or no scene files at all (a glTF flag with no
    glTF file among them, a ``--camera`` or ``--gltf-scene`` that one of its
    glTF files lacks: nothing is rendered); 130: interrupted (the finished
    points are kept).
    """
    stream = stream if stream is not None else sys.stderr
    handler = logging.StreamHandler(stream)
    handler.setFormatter(_TerminalFormatter("lightgap: %(message)s"))
    root = logging.getLogger("compare")
    old_level = root.level
    root.addHandler(handler)
    root.setLevel(logging.WARNING if getattr(args, "quiet", False) else logging.INFO)
    try:
        try:
            options = RenderOptions(quality=args.quality, spp=args.spp, target_error=args.target_error,
                                    variant=args.variant)
            sweeps = [parse_sweep(s) for s in args.sweep]
            check_sweep_product(sweeps)
            scheduler = getattr(args, "scheduler", None)
            _check_cluster_options(scheduler, getattr(args, "shared_fs", False), args.jobs)
        except ValueError as e:
            log.error("%s", e)
            return EXIT_USAGE
        files = list(args.files)
        found, issues = expand_files(files)
        if not found:  # nothing to render at all: a usage error, and no output folder is made
            for issue in issues:
                log.error("%s", issue)
            log.error("no scene files to render%s", "" if files else f" (looked in {DEFAULT_SCENES}/)")
            return EXIT_USAGE
        try:  # the glTF flags fit every glTF file of the batch before anything renders
            gltf = gltf_options(args, found)
            problems = _gltf_problems(gltf, found)
        except ValueError as e:
            problems = [str(e)]
        for problem in problems:
            log.error("%s", problem)
        if problems:
            return EXIT_USAGE
        try:
            summary = run_batch(files, out=args.out, gltf=gltf,
                                options=options, sweeps=sweeps, jobs=args.jobs, backend=args.backend,
                                stream=stream, report=not args.no_report, scheduler=scheduler,
                                shared_fs=getattr(args, "shared_fs", False))
        except (OutputError, ClusterError) as e:
            log.error("%s", e)
            return EXIT_FAILED
        except BatchError as e:
            log.error("%s", e)
            return EXIT_USAGE
        if not summary.outcomes and not summary.interrupted:
            log.error("no scene files to render%s", "" if files else f" (looked in {DEFAULT_SCENES}/)")
            return EXIT_USAGE
        kept = f", {summary.kept} kept from earlier runs" if summary.kept else ""
        log.info("%d rendered, %d cached%s, %d failed in %s (render time %s); report: %s",
                 summary.rendered, summary.cached, kept, summary.failed, duration_text(summary.wall_seconds),
                 duration_text(summary.render_seconds), Path(args.out) / "index.html")
        if summary.interrupted:
            return EXIT_INTERRUPTED
        return EXIT_OK if summary.ok else EXIT_FAILED
    finally:
        root.removeHandler(handler)
        root.setLevel(old_level)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m compare.batch``: the same as ``lightgap run``."""
    parser = argparse.ArgumentParser(prog="lightgap run", description="render, compare and report a batch of scenes")
    add_arguments(parser)
    return run_command(parser.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
