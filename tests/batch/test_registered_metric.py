"""A metric and a gap component added by one registry entry each (in a module of their own) appear in the EXR,
JSON, CSV and the report, computed like the built-in ones."""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import run, scene_dir  # noqa: E402
from extra_metric_backend import COMPONENT, COMPONENT_HELP, HELP, LAYER, NAME, TITLE  # noqa: E402

from compare.exr import read_exr  # noqa: E402


def test_a_registered_metric_is_computed_stored_tabled_and_shown(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b"))
    out = tmp_path / "out"
    r = run(scenes, out, "--backend", "extra_metric_backend:ExtraMetricBackend")
    assert r.returncode == 0, r.stderr
    tables = json.loads((out / "metrics.json").read_text())
    for scene in tables["scenes"]:
        entry = scene["metrics"][NAME]  # computed for the local image against the noisy reference, with its interval
        assert math.isfinite(entry["value"]) and entry["ci_low"] <= entry["value"] <= entry["ci_high"]
        for variant in ("local_gouraud", "local_flat", "local_shadowed|direct", "direct|global"):
            assert f"{NAME}[{variant}]" in scene["metrics"]
    rows = list(csv.DictReader((out / "metrics.csv").open(newline="")))
    assert all(row[NAME] and row[f"{NAME}.ci_low"] for row in rows)
    index = (out / "index.html").read_text()
    assert f'title="{HELP}"' in index and f">{TITLE}</th>" in index  # a key metric of the index, with its help
    page = (out / "a" / "index.html").read_text()
    assert NAME in page and HELP in page


def test_a_registered_gap_component_is_decomposed_stored_and_shown(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    r = run(scenes, out, "--backend", "extra_metric_backend:ExtraMetricBackend")
    assert r.returncode == 0, r.stderr
    metrics = json.loads((out / "a" / "a.json").read_text())["metrics"]
    entry = metrics[COMPONENT]
    # D − L = (D − Lv) + (Lv − L): its energy fraction is the sum of the light-shape and shadowing ones
    # (each a ratio of the same float64 sums: they agree to a few float64 roundings of the terms' sizes)
    shape, shadow = metrics["gap.light_shape"]["value"], metrics["gap.shadowing"]["value"]
    bound = 8 * sys.float_info.epsilon * (abs(shape) + abs(shadow) + abs(entry["value"]))
    assert abs(entry["value"] - (shape + shadow)) <= bound
    assert entry["ci_low"] <= entry["value"] <= entry["ci_high"] and "relmse_share" in entry
    layers, _ = read_exr(out / "a" / "a.exr")
    expected = (layers["direct"].astype("float64") - layers["local"]).astype("float32")
    assert (layers[LAYER] == expected).all()  # its layer: the registry's coefficients over the mean images
    rows = list(csv.DictReader((out / "metrics.csv").open(newline="")))
    assert rows[0][COMPONENT] and rows[0][f"{COMPONENT}.ci_high"]
    page = (out / "a" / "index.html").read_text()
    assert COMPONENT in page and COMPONENT_HELP in page and LAYER in page
