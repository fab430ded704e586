"""Output folders: lightgap writes and deletes only its own files, refuses foreign folders, and trusts no
corrupt cache; names are unique by construction; text from scene files cannot act on terminals, spreadsheets
or readers."""

from __future__ import annotations

import contextlib
import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import (assert_same_results, last_run, results, run, scene_dir, tiny_scene,  # noqa: E402
                           write_scene)


def test_a_non_empty_folder_lightgap_did_not_write_is_refused_and_left_alone(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "mine"
    out.mkdir()
    (out / "index.html").write_text("my own page")
    (out / ".draft.abcdefgh.tmp").write_text("my editor's temporary")
    r = run(scenes, out)
    assert r.returncode == 2, r.stderr
    assert f"{out}: not a lightgap output folder" in r.stderr and "Traceback" not in r.stderr
    assert (out / "index.html").read_text() == "my own page"
    assert sorted(p.name for p in out.iterdir()) == [".draft.abcdefgh.tmp", "index.html"]


def test_foreign_files_in_a_lightgap_folder_survive_a_run(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b"))
    out = tmp_path / "out"
    assert run(scenes, out).returncode == 0
    assert (out / ".lightgap").is_file()
    foreign = {out / "notes.txt": "mine", out / "a" / "notes.md": "mine too",
               out / ".notes.txt.abcdefgh.tmp": "not a temporary of lightgap's files",
               out / "a" / "sub" / ".a.exr.abcdefgh.tmp": "in a folder lightgap does not write"}
    for path, text in foreign.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    stale = out / "a" / ".a.json.zz9yy8xx.tmp"  # what an interrupted write of lightgap's leaves: removed
    stale.write_text("{")
    write_scene(scenes / "b.toml", tiny_scene("b", spp=3))  # b renders again
    r = run(scenes, out)
    assert r.returncode == 0, r.stderr
    assert last_run(out)["rendered"] == ["b/b"]
    for path, text in foreign.items():
        assert path.read_text() == text, path
    assert not stale.exists()


def test_an_out_path_naming_a_file_or_an_impossible_folder_is_a_clear_error(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    for out, reason in ((a_file, "not a folder"), (a_file / "sub", "Not a directory")):
        r = run(scenes, out)
        assert r.returncode == 1, r.stderr
        assert f"{out}: {reason}" in r.stderr and "Traceback" not in r.stderr
    assert a_file.read_text() == "x"


@contextlib.contextmanager
def _tmpfs(path: Path, size: str):
    path.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here (needs root): {r.stderr.decode().strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], capture_output=True)


def test_a_read_only_out_folder_is_a_clear_error_and_its_results_stay(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    with _tmpfs(tmp_path / "ro", "4m") as mount:
        out = mount / "out"
        assert run(scenes, out).returncode == 0
        before = results(out)
        write_scene(scenes / "a.toml", tiny_scene("a", spp=3))
        subprocess.run(["mount", "-o", "remount,ro", str(mount)], check=True)
        r = run(scenes, out)
        assert r.returncode == 1, r.stderr
        assert "Read-only file system" in r.stderr and "Traceback" not in r.stderr
        assert str(out) in r.stderr
        assert results(out).keys() == before.keys()


def test_a_full_disk_fails_the_points_it_cannot_write_and_keeps_the_finished_ones(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    with _tmpfs(tmp_path / "full", "1m") as mount:  # one tiny scene's outputs take ~0.5 MB
        out = mount / "out"
        assert run(scenes, out).returncode == 0
        before = results(out)
        big = tiny_scene("b")
        big["camera"]["resolution"] = [256, 192]  # ~10 MB of layers: more than the disk holds
        write_scene(scenes / "b.toml", big)
        r = run(scenes, out)
        assert r.returncode == 1, r.stderr
        assert "No space left on device" in r.stderr and "Traceback" not in r.stderr
        assert last_run(out)["cached"] == ["a/a"] and "b/b" in last_run(out)["failed"]
        assert results(out).keys() == before.keys()  # a is intact, nothing half-written of b
        assert not list(out.rglob("*.tmp"))


@pytest.mark.parametrize("damage", ["truncate", pytest.param("flip", marks=pytest.mark.slow),
                                    pytest.param("remove", marks=pytest.mark.slow)])  # one in the default suite
def test_a_corrupt_cached_exr_is_rendered_again(tmp_path, damage):
    scenes = scene_dir(tmp_path, ("a", "b"))
    out = tmp_path / "out"
    assert run(scenes, out).returncode == 0
    before = results(out)
    exr = out / "a" / "a.exr"
    data = exr.read_bytes()
    if damage == "truncate":
        exr.write_bytes(data[: len(data) // 2])
    elif damage == "flip":
        exr.write_bytes(data[:-100] + bytes(b ^ 0xFF for b in data[-100:]))
    else:
        exr.unlink()
    r = run(scenes, out)
    assert r.returncode == 0, r.stderr
    assert last_run(out)["rendered"] == ["a/a"] and last_run(out)["cached"] == ["b/b"]
    assert_same_results(results(out), before)  # the same inputs render the same layers and metrics


def test_sweep_labels_that_sanitise_alike_get_distinct_outputs(tmp_path):
    d = tiny_scene("s")
    d["sweep"] = {"key": "materials.red.k_diffuse", "values": [0.2, 0.5, 0.8], "labels": ["a-2", "a", "a "]}
    scenes = tmp_path / "scenes"
    write_scene(scenes / "s.toml", d)
    out = tmp_path / "out"
    r = run(scenes, out)
    assert r.returncode == 0, r.stderr
    stems = sorted(e.partition("/")[2] for e in last_run(out)["rendered"])
    assert len(set(stems)) == 3
    found = results(out)
    values = {stem: found[stem]["metrics"]["energy_ratio"]["value"] for stem in stems}
    assert len(set(values.values())) == 3  # three materials, three results
    assert last_run(out)["rendered"] and run(scenes, out).returncode == 0
    assert last_run(out)["rendered"] == []  # and nothing renders again


def test_a_run_with_a_subset_keeps_the_other_scenes_results_in_the_index(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b", "c"))
    out = tmp_path / "out"
    assert run(scenes, out).returncode == 0
    r = run([scenes / "b.toml"], out)
    assert r.returncode == 0, r.stderr
    assert last_run(out)["cached"] == ["b/b"] and sorted(last_run(out)["kept"]) == ["a/a", "c/c"]
    doc = json.loads((out / "metrics.json").read_text())
    assert sorted(s["scene"] for s in doc["scenes"]) == ["a", "b", "c"]
    assert {s["scene"]: s["kept"] for s in doc["scenes"]} == {"a": True, "b": False, "c": True}
    index = (out / "index.html").read_text()
    assert all(f'href="{n}/index.html' in index for n in "abc") and "kept" in index
    # a kept point whose files are damaged is dropped, not shown
    (out / "c" / "c.exr").write_bytes(b"broken")
    assert run([scenes / "b.toml"], out).returncode == 0
    assert last_run(out)["kept"] == ["a/a"]


def test_a_same_named_scene_from_another_file_says_it_replaces_the_earlier_one(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    other = tmp_path / "other"
    write_scene(other / "x.toml", tiny_scene("a", spp=3))
    out = tmp_path / "out"
    assert run(scenes, out).returncode == 0
    r = run(other, out)
    assert r.returncode == 0, r.stderr
    assert f"scene 'a' from {other / 'x.toml'} replaces the results of scene 'a' from {scenes / 'a.toml'}" in r.stderr


def test_text_from_scene_files_cannot_act_on_terminals_spreadsheets_or_readers(tmp_path):
    d = tiny_scene("t")
    d["description"] = "evil \u202etxt.exe\u202c description"
    d["sweep"] = {"key": "materials.red.k_diffuse", "values": [0.2, 0.5],
                  "labels": ["=HYPERLINK(\"http://x\")", "\x1b]0;owned\x07\x1b[31mred"]}
    scenes = tmp_path / "sc\x1b[2Jenes"
    write_scene(scenes / "t.toml", d)
    out = tmp_path / "out"
    r = run(scenes, out)
    assert r.returncode == 0, r.stderr
    assert "\x1b" not in r.stderr and "\x07" not in r.stderr and "\\x1b" in r.stderr
    rows = list(csv.reader((out / "metrics.csv").open(newline="")))
    cells = [c for row in rows for c in row]
    assert "'=HYPERLINK(\"http://x\")" in cells and not any(c.startswith("=") for c in cells)
    page = (out / "t" / "index.html").read_text()
    assert "\u202e" not in page and "⟨U+202E⟩" in page
    assert "\u202e" not in (out / "index.html").read_text()
    data = "".join(p.read_text() for p in (out / "t" / "data").glob("*.js"))
    assert "\u202e" not in data and "\x1b" not in data


def test_the_batch_writes_nothing_outside_its_folder(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    before = sorted(p for p in tmp_path.rglob("*"))
    assert run(scenes, out).returncode == 0
    after = sorted(p for p in tmp_path.rglob("*") if out not in p.parents and p != out)
    assert after == before
    assert os.listdir(out)
