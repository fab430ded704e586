"""A black scene is a valid scene: the real renderers and metrics run, and say what is undefined and why."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import tomli_w

ROOT = Path(__file__).resolve().parents[2]

BLACK = {
    "name": "black",
    "description": "the camera looks away from the only object, and the light is off",
    "camera": {"origin": [0.0, 1.0, 6.0], "target": [0.0, 1.0, 12.0], "resolution": [24, 16]},
    "materials": {"white": {"k_diffuse": 0.8}},
    "objects": [{"name": "ball", "shape": "sphere", "material": "white", "segments": 8, "rings": 4}],
    "lights": [{"type": "point", "position": [1.0, 4.0, 2.0], "intensity": 0.0}],
    "render": {"spp": 2, "passes": 3, "bounces": 2, "local_spp": 1},
}


def test_a_black_scene_renders_and_its_undefined_metrics_say_why(tmp_path):
    scene = tmp_path / "black.toml"
    scene.write_bytes(tomli_w.dumps(BLACK).encode())
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "compare", "run", str(scene), "--out", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    metrics = json.loads((out / "black" / "black.json").read_text())["metrics"]
    for name in ("gap.total", "gap.shadowing", "gap.light_shape", "gap.indirect"):
        assert metrics[name]["value"] is None and "no energy" in metrics[name]["undefined"], name
    assert "reference is black" in metrics["flip_hdr"]["parameters"]["undefined"]
    assert "no energy" in metrics["energy_ratio"]["parameters"]["undefined"]
    assert metrics["mse"]["value"] == 0.0 and metrics["ssim"]["value"] == 1.0  # defined, and exact: all black
    page = (out / "black" / "index.html").read_text()
    assert "Undefined here" in page and "no exposure range" in page
    assert "undefined" in (out / "index.html").read_text()


def test_a_scene_without_objects_or_lights_is_valid_with_a_warning_and_renders(tmp_path):
    empty = {"name": "empty", "camera": BLACK["camera"] | {"target": [0.0, 1.0, 0.0]},
             "lights": [{"type": "ambient", "radiance": [0.3, 0.5, 0.7]}], "render": BLACK["render"]}
    dark = {k: v for k, v in BLACK.items() if k != "lights"} | {"name": "dark"}
    files = []
    for d in (empty, dark):
        files.append(tmp_path / f"{d['name']}.toml")
        files[-1].write_bytes(tomli_w.dumps(d).encode())
    v = subprocess.run([sys.executable, "-m", "compare", "validate", *map(str, files)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert v.returncode == 0, v.stdout + v.stderr
    assert f"{files[0]}: objects: warning: the scene has no objects" in v.stdout
    assert f"{files[1]}: lights: warning: the scene has no lights" in v.stdout
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "compare", "run", *map(str, files), "--out", str(out)], cwd=ROOT,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    from compare.exr import read_exr

    layers, _ = read_exr(out / "empty" / "empty.exr")
    # only the sky is seen, by both renderers, exactly: L_a in every sample of either, so every pixel of
    # the local image equals every pass of Mitsuba's, bit for bit
    sky = np.float32([0.3, 0.5, 0.7])
    assert (layers["local"] == sky).all() and (layers["global"] == sky).all() and (layers["direct"] == sky).all()
    metrics = json.loads((out / "empty" / "empty.json").read_text())["metrics"]
    assert metrics["mse"]["value"] == 0.0
    # the decomposition and the noise-aware sweep sum float32 passes in float32 within a block of pixels
    # (compare.metrics.gap, .noise): a sum of n terms is within n·u of exact (u = 2⁻²⁴), so a zero gap and
    # an energy ratio of 1 come out within that, not exactly
    n = empty["camera"]["resolution"][0] * empty["camera"]["resolution"][1]
    assert abs(metrics["gap.total"]["value"]) <= (n + 8) * 2.0**-24
    assert abs(metrics["energy_ratio"]["value"] - 1.0) <= (n + 8) * 2.0**-24
    assert "no energy" in json.loads((out / "dark" / "dark.json").read_text())["metrics"]["gap.total"]["undefined"]
