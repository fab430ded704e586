"""What the ladder's benchmarks share: smallpt at a square size, a JIT variant, and interleaved timed frames.

``bench_whitted.py`` and ``bench_probes.py`` time a rung's frame against a local shadowed frame of the same
scene in the same run: :func:`smallpt_scene` gives Beason's box at ``size`` × ``size``, :func:`timed_medians`
warms every run up (kernels compiled and cached), then times them interleaved and returns their medians.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from compare.mitsuba import variants  # noqa: E402
from compare.scene import Scene, load_scene, scene_from_dict, set_key_path  # noqa: E402


def jit_variant(requested: str, what: str) -> str | None:
    """Activate ``requested`` (``auto``: the best that works); its name, or None (and say so) if it is scalar."""
    choice = variants.activate(requested)
    if choice.name.startswith("scalar"):
        print(f"{what} runs in a JIT variant; this is {choice.name}")
        return None
    return choice.name


def smallpt_scene(size: int) -> Scene:
    """``scenes/smallpt.toml`` at ``size`` × ``size`` pixels (its aspect made square)."""
    base = load_scene(ROOT / "scenes" / "smallpt.toml")
    data = set_key_path(dict(base.raw), "camera.resolution", [size, size])
    return scene_from_dict(data, source=base.source, base_dir=base.base_dir)


def timed_medians(runs: Sequence[tuple[str, Callable[[], None]]], repeat: int, warm_up: int = 2) -> dict[str, float]:
    """Each run's median wall time [s] over ``repeat`` interleaved rounds, after ``warm_up`` rounds."""
    for _ in range(warm_up):
        for _, run in runs:
            run()
    times: dict[str, list[float]] = {name: [] for name, _ in runs}
    for _ in range(repeat):
        for name, run in runs:
            start = time.perf_counter()
            run()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def arguments(description: str, **extra: int) -> argparse.Namespace:
    """``--size`` (512), ``--repeat`` (7), ``--variant`` (auto) and the integer options ``extra`` (name → default)."""
    ap = argparse.ArgumentParser(description=description)
    for name, default in {"size": 512, **extra, "repeat": 7}.items():
        ap.add_argument(f"--{name}", type=int, default=default)
    ap.add_argument("--variant", default="auto")
    return ap.parse_args()


def local_shadowed_frame(scene: Scene, spp: int = 1) -> Callable[[], None]:
    """A whole local frame with shadow rays from a prepared renderer: primary rays, shadow rays, shading, the box
    filter, nothing reused from an earlier frame (the BVH and vertex stage built once)."""
    from compare.local.render import LocalRenderer

    local = LocalRenderer(scene, spp=spp)

    def frame() -> None:
        local.reset()
        local.render(shading="phong", units="physical", shadows=True)

    return frame


def prepare(description: str, what: str, **extra: int) -> tuple[argparse.Namespace, str, Scene, Callable[[], None]]:
    """The options (:func:`arguments`), the JIT variant, smallpt at ``--size`` and its local shadowed frame; where
    the variant is scalar (``what`` runs only in a JIT one) it says so and exits with status 2."""
    args = arguments(description, **extra)
    variant = jit_variant(args.variant, what)
    if variant is None:
        raise SystemExit(2)
    scene = smallpt_scene(args.size)
    return args, variant, scene, local_shadowed_frame(scene)


def print_medians(title: str, medians: dict[str, float], extra: Sequence[tuple[str, str]] = ()) -> None:
    """The benchmark's title, each run's median in ms, and further ``(label, text)`` lines."""
    print(title)
    for name, t in medians.items():
        print(f"  {name:15s} {t * 1e3:9.1f} ms")
    for label, text in extra:
        print(f"  {label:15s} {text}")
