"""Tiny scenes and a subprocess runner for the batch tests (fake renderers: see fake_backend.py)."""

from __future__ import annotations

import copy
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import tomli_w

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
FAKE = "fake_backend:FakeBackend"


def tiny_scene(name: str = "tiny", **render) -> dict:
    """A sphere on a floor under a point light, 32×24 pixels, few samples."""
    d = copy.deepcopy({
        "name": name,
        "description": f"tiny test scene {name}",
        "camera": {"origin": [0.0, 1.0, 6.0], "target": [0.0, 0.5, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": 40.0, "resolution": [32, 24]},
        "materials": {
            "white": {"k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]},
            "red": {"k_diffuse": 0.6, "color_diffuse": [0.9, 0.2, 0.2]},
        },
        "objects": [
            {"name": "ball", "shape": "sphere", "material": "red", "segments": 12, "rings": 6,
             "transform": {"translate": [0.0, 1.0, 0.0], "scale": 0.5}},
            {"name": "floor", "shape": "rectangle", "material": "white",
             "transform": {"rotate": [{"axis": [1.0, 0.0, 0.0], "angle": -90.0}], "scale": 3.0}},
        ],
        "lights": [{"type": "point", "position": [1.0, 4.0, 2.0], "intensity": [20.0, 20.0, 20.0]}],
        "render": {"spp": 4, "passes": 3, "bounces": 2, "local_spp": 1},
    })
    d["render"].update(render)
    return d


def write_scene(path: Path, d: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(tomli_w.dumps(d).encode())
    return path


def scene_dir(tmp_path: Path, names=("a", "b", "c")) -> Path:
    folder = tmp_path / "scenes"
    for n in names:
        write_scene(folder / f"{n}.toml", tiny_scene(n))
    return folder


def ctrl_c_able() -> None:
    """``preexec_fn`` of a batch a test interrupts with SIGINT: Ctrl-C's default restored in the child, which
    would otherwise inherit an ignored SIGINT from a test runner started as a background job of a shell
    without job control (or under nohup), and Python then keeps it ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def fake_env(**extra) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(HERE), str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    env.update({k: str(v) for k, v in extra.items()})
    return env


def run_argv(scenes: Path | list[Path], out: Path, *more: str) -> list[str]:
    files = [str(s) for s in scenes] if isinstance(scenes, list) else [str(scenes)]
    return [sys.executable, "-m", "compare", "run", *files, "--out", str(out), "--backend", FAKE, *more]


def run(scenes: Path | list[Path], out: Path, *more: str, env=None, timeout=120) -> subprocess.CompletedProcess:
    return subprocess.run(run_argv(scenes, out, *more), cwd=ROOT, env=env or fake_env(), capture_output=True,
                          text=True, timeout=timeout)


def last_run(out: Path) -> dict:
    return json.loads((out / "batch.json").read_text())["runs"][-1]


def temporaries(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.is_file() and p.name.endswith(".tmp")]


def results(out: Path) -> dict:
    """Every finished point's layers and metrics (timings left out): what must not change between runs."""
    from compare.exr import read_exr

    found = {}
    for js in sorted(out.glob("*/*.json")):
        if js.name.startswith("."):
            continue
        summary = json.loads(js.read_text())
        layers, attrs = read_exr(js.with_suffix(".exr"))
        assert attrs["lightgap.cache_key"] == summary["cache_key"]
        found[js.stem] = {"metrics": summary["metrics"], "objects": summary["objects"],
                          "layers": {k: np.asarray(v) for k, v in layers.items()}}
    return found


def assert_same_results(a: dict, b: dict) -> None:
    assert sorted(a) == sorted(b)
    for stem in a:
        assert a[stem]["metrics"] == b[stem]["metrics"], stem
        assert a[stem]["objects"] == b[stem]["objects"], stem
        assert sorted(a[stem]["layers"]) == sorted(b[stem]["layers"]), stem
        for name, arr in a[stem]["layers"].items():
            assert np.array_equal(arr, b[stem]["layers"][name]), (stem, name)


# --------------------------------------------------------------------------- the documented layers

#: Every layer the pipeline documents (compare/pipeline.py, module notes) but the per-bounce ones, with its
#: kind (compare.comparison.layer_kind) and its channel count (1: an (H, W) image).
DOCUMENTED_LAYERS = {
    **{name: ("radiance", 3) for name in ("local", "local_gouraud", "local_flat", "local_shadowed",
                                           "local_gouraud_shadowed", "local_flat_shadowed", "direct", "global")},
    **{name: ("signed", 3) for name in ("gap_total", "gap_shadowing", "gap_light_shape", "gap_indirect")},
    # a standard error for every mean of passes: D, G, and every gap component with a noisy image (the spread
    # of its per-pass images: the paired passes' differences)
    **{name: ("error", 3) for name in ("stderr_direct", "stderr_global", "stderr_gap_total", "stderr_gap_light_shape",
                                       "stderr_gap_indirect")},
    **{f"map_{m}": ("metric", 1) for m in ("ssim", "flip_hdr", "flip_ldr", "delta_e_2000", "delta_e_itp")},
    **{f"significance_{g}": ("significance", 1) for g in ("gap_total", "gap_light_shape", "gap_indirect")},
    "depth": ("depth", 1), "object_id": ("id", 1), "normal": ("normal", 3),
}

#: With the local images rendered at the reference's samples (paired passes): shadowing is noisy too.
PAIRED_LAYERS = {"stderr_gap_shadowing": ("error", 3), "significance_gap_shadowing": ("significance", 1)}

#: With an ambient light (a sky): its direct light alone, the exact unoccluded sky, and their two components.
SKY_LAYERS = {
    "direct_sky": ("radiance", 3), "stderr_direct_sky": ("error", 3), "local_sky": ("radiance", 3),
    **{f"gap_{g}": ("signed", 3) for g in ("ambient", "sky_occlusion")},
    **{f"stderr_gap_{g}": ("error", 3) for g in ("ambient", "sky_occlusion")},
    **{f"significance_gap_{g}": ("significance", 1) for g in ("ambient", "sky_occlusion")},
}

#: Where the radiosity rung rendered (compare/radiosity/rung.py: JIT variants, some diffuse light to carry): its two
#: images, the standard error of the gathered one, and its two components with theirs.
RADIOSITY_LAYERS = {
    "radiosity": ("radiance", 3), "radiosity_gather": ("radiance", 3), "stderr_radiosity_gather": ("error", 3),
    **{f"gap_radiosity_{g}": ("signed", 3) for g in ("recovers", "misses")},
    **{f"stderr_gap_radiosity_{g}": ("error", 3) for g in ("recovers", "misses")},
    **{f"significance_gap_radiosity_{g}": ("significance", 1) for g in ("recovers", "misses")},
}

#: The documented ranges of the metric maps' values (SSIM ≤ 1, FLIP in [0, 1], colour differences ≥ 0).
METRIC_MAP_VALUES = {"map_ssim": (-1.0, 1.0), "map_flip_hdr": (0.0, 1.0), "map_flip_ldr": (0.0, 1.0),
                     "map_delta_e_2000": (0.0, np.inf), "map_delta_e_itp": (0.0, np.inf)}


def documented_layers(bounces: int, *, paired: bool = False, sky: bool = False, radiosity: bool = False) -> dict:
    """:data:`DOCUMENTED_LAYERS` with bounce1 … bounceK and their standard errors (and the paired, sky and
    radiosity layers, :data:`PAIRED_LAYERS`, :data:`SKY_LAYERS`, :data:`RADIOSITY_LAYERS`)."""
    out = {**DOCUMENTED_LAYERS, **(PAIRED_LAYERS if paired else {}), **(SKY_LAYERS if sky else {}),
           **(RADIOSITY_LAYERS if radiosity else {})}
    for k in range(1, bounces + 1):
        out[f"bounce{k}"] = ("radiance", 3)
        out[f"stderr_bounce{k}"] = ("error", 3)
    return out


def assert_documented_layers(layers: dict, height: int, width: int, *, bounces: int, objects: int,
                             paired: bool = False, sky: bool = False) -> None:
    """Every documented layer is there, of its kind, shape, dtype and range; nothing undocumented is.

    Radiance, gaps, errors, maps, significance, depth and normals are float32 (the renderers' precision),
    the object ids uint32; every value finite; radiance of the local and reference images, standard errors
    and depths ≥ 0; significance in {−1, 0, +1}; ids in [0, objects]; normals of unit length or 0."""
    from compare.comparison import layer_kind

    # the radiosity rung renders where it applies and a JIT variant runs it: all of its layers, or none
    expected = documented_layers(bounces, paired=paired, sky=sky, radiosity="radiosity_gather" in layers)
    missing = sorted(set(expected) - set(layers))
    assert not missing, f"layers missing: {missing}"
    extra = sorted(set(layers) - set(expected))
    assert not extra, f"layers the pipeline does not document: {extra}"
    for name, (kind, channels) in expected.items():
        a = np.asarray(layers[name])
        assert layer_kind(name) == kind, (name, layer_kind(name), kind)
        shape = (height, width) if channels == 1 else (height, width, channels)
        assert a.shape == shape, (name, a.shape, shape)
        assert a.dtype == (np.uint32 if kind == "id" else np.float32), (name, a.dtype)
        assert np.isfinite(a).all(), name
        if kind in ("error", "depth") or name in ("direct", "global") or name.startswith("local"):
            assert a.min() >= 0.0, (name, float(a.min()))
        if kind == "significance":
            assert set(np.unique(a).tolist()) <= {-1.0, 0.0, 1.0}, (name, np.unique(a))
        if kind == "metric":
            low, high = METRIC_MAP_VALUES[name]
            assert low <= a.min() and a.max() <= high, (name, float(a.min()), float(a.max()), low, high)
        if kind == "id":
            assert a.max() <= objects, (name, int(a.max()), objects)
        if kind == "normal":
            # a float32 unit vector v/‖v‖ has |‖n‖ − 1| of a few ε (the sum of squares, the square root, the
            # division, and the components' rounding): 16ε bounds it
            norm = np.linalg.norm(a.astype(np.float64), axis=-1)
            bound = 16.0 * float(np.finfo(np.float32).eps)
            assert np.all((norm == 0.0) | (np.abs(norm - 1.0) <= bound)), (name, norm.min(), norm.max())


def exr_channel_types(path: Path) -> dict:
    """Channel name → its stored pixel type (``"FLOAT"``, ``"HALF"``, ``"UINT"``), read with OpenEXR."""
    import OpenEXR

    with OpenEXR.File(str(path), separate_channels=True) as f:
        return {name: str(c.type()).rsplit(".", 1)[-1] for name, c in f.channels().items()}


def assert_stored_as_float(path: Path, layers: dict) -> None:
    """Every float32 layer of ``layers`` is stored in ``path`` as 32-bit FLOAT channels (no HALF rounding)."""
    from compare.exr import channel_names

    types = exr_channel_types(path)
    for name, a in layers.items():
        want = "UINT" if np.asarray(a).dtype == np.uint32 else "FLOAT"
        channels = 1 if np.ndim(a) == 2 else np.shape(a)[2]
        for c in channel_names(name, channels):
            assert types[c] == want, (name, c, types[c], want)
