"""Tiny scenes and a subprocess runner for the batch tests (fake renderers: see fake_backend.py)."""

from __future__ import annotations

import copy
import json
import os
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
