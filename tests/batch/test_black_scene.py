"""A black scene is a valid scene: the real renderers and metrics run, and say what is undefined and why."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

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
