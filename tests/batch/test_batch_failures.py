"""One failing scene is reported with its reason and does not stop the others; the exit code says so."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import fake_env, last_run, run, scene_dir, tiny_scene, write_scene  # noqa: E402


def test_invalid_file_and_renderer_error_do_not_stop_the_batch(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b", "c"))
    d = tiny_scene("bad")
    d["camera"]["fov"] = 200.0
    write_scene(scenes / "bad.toml", d)
    out = tmp_path / "out"
    r = run(scenes, out, env=fake_env(LIGHTGAP_FAKE_FAIL="b"))
    assert r.returncode == 1
    assert f"{scenes / 'bad.toml'}: camera.fov: 200 is out of range" in r.stderr
    assert "fake renderer failure for b" in r.stderr
    assert sorted(last_run(out)["rendered"]) == ["a/a", "c/c"]
    doc = json.loads((out / "metrics.json").read_text())
    assert sorted(s["scene"] for s in doc["scenes"]) == ["a", "c"]
    reasons = {f["scene"]: f["reason"] for f in doc["failures"]}
    assert "camera.fov" in reasons["bad"] and "fake renderer failure" in reasons["b"]
    rows = list(csv.DictReader((out / "metrics.csv").open()))
    assert {r["scene"]: r["status"] for r in rows} == {"a": "ok", "b": "failed", "bad": "failed", "c": "ok"}
    html = (out / "index.html").read_text()
    assert "fake renderer failure for b" in html and "camera.fov" in html
    # the failed scene is retried on the next run (failures are not cached), the others are not
    r = run(scenes, out)
    assert r.returncode == 1
    assert last_run(out)["rendered"] == ["b/b"]


def test_exit_code_zero_when_everything_succeeds_and_two_for_bad_arguments(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    assert run(scenes, out).returncode == 0
    r = run(scenes, out, "--sweep", "nonsense")
    assert r.returncode == 2 and "expected KEY=V1,V2" in r.stderr
    r = run(scenes, out, "--spp", "4", "--target-error", "0.1")
    assert r.returncode == 2


def test_duplicate_scene_name_is_reported(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    write_scene(scenes / "z.toml", tiny_scene("a"))
    out = tmp_path / "out"
    r = run(scenes, out)
    assert r.returncode == 1
    assert "scene name 'a' is already used by" in r.stderr


def test_missing_files_and_empty_folders_are_usage_errors(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    r = run(tmp_path / "nowhere.toml", out)
    assert r.returncode == 2 and f"{tmp_path / 'nowhere.toml'}: file not found" in r.stderr and not out.exists()
    (tmp_path / "empty").mkdir()
    r = run(tmp_path / "empty", out)
    assert r.returncode == 2 and "no scene files to render" in r.stderr
    r = run([scenes / "a.toml", tmp_path / "gone.toml"], out)
    assert r.returncode == 1 and last_run(out)["rendered"] == ["a/a"]
