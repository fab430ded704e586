"""The cache: nothing changed renders nothing; a changed scene (or mesh file) re-renders only itself."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import FAKE, HERE, results, scene_dir, tiny_scene, write_scene  # noqa: E402

if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from compare.batch import cache_key, plan, run_batch  # noqa: E402
from compare.presets import RenderOptions  # noqa: E402


def _counts(summary):
    return summary.rendered, summary.cached, summary.failed


def test_rerun_with_nothing_changed_renders_nothing(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b"))
    out = tmp_path / "out"
    first = run_batch([scenes], out=out, backend=FAKE)
    assert _counts(first) == (2, 0, 0) and first.ok
    before = results(out)
    second = run_batch([scenes], out=out, backend=FAKE)
    assert _counts(second) == (0, 2, 0) and second.ok
    manifest = json.loads((out / "batch.json").read_text())
    assert manifest["runs"][-1]["rendered"] == []
    assert manifest["render_counts"] == {"a/a": 1, "b/b": 1}
    after = results(out)
    for stem in before:
        assert before[stem]["metrics"] == after[stem]["metrics"]


def test_changed_scene_rerenders_only_itself(tmp_path):
    scenes = scene_dir(tmp_path, ("a", "b", "c"))
    out = tmp_path / "out"
    run_batch([scenes], out=out, backend=FAKE)
    d = tiny_scene("b")
    d["lights"][0]["intensity"] = [30.0, 30.0, 30.0]
    write_scene(scenes / "b.toml", d)
    s = run_batch([scenes], out=out, backend=FAKE)
    assert [o.entry.id for o in s.of("rendered")] == ["b/b"]
    assert sorted(o.entry.id for o in s.of("cached")) == ["a/a", "c/c"]
    # a different quality or spp is a different result
    s = run_batch([scenes], out=out, backend=FAKE, options=RenderOptions(spp=2))
    assert s.rendered == 3


def test_changed_mesh_file_rerenders_its_scene(tmp_path):
    folder = tmp_path / "scenes"
    (folder).mkdir()
    obj = folder / "tri.obj"
    obj.write_text("v -1 0 -1\nv 1 0 -1\nv 0 0 1\nf 1 3 2\n")
    d = tiny_scene("meshy")
    d["objects"].append({"name": "tri", "shape": "mesh", "file": "tri.obj", "material": "white"})
    write_scene(folder / "meshy.toml", d)
    write_scene(folder / "other.toml", tiny_scene("other"))
    out = tmp_path / "out"
    assert run_batch([folder], out=out, backend=FAKE).rendered == 2
    obj.write_text("v -1 0 -1\nv 1 0 -1\nv 0 0 2\nf 1 3 2\n")
    s = run_batch([folder], out=out, backend=FAKE)
    assert [o.entry.id for o in s.of("rendered")] == ["meshy/meshy"]


def test_cache_key_covers_scene_options_label_variant_and_backend(tmp_path):
    from compare.scene import load_scene

    path = write_scene(tmp_path / "a.toml", tiny_scene("a"))
    scene = load_scene(path)
    base = cache_key(scene, RenderOptions(), "", "llvm_ad_rgb", "mitsuba")
    assert base == cache_key(load_scene(path), RenderOptions(), "", "llvm_ad_rgb", "mitsuba")
    others = {cache_key(scene, RenderOptions(quality="final"), "", "llvm_ad_rgb", "mitsuba"),
              cache_key(scene, RenderOptions(spp=8), "", "llvm_ad_rgb", "mitsuba"),
              cache_key(scene, RenderOptions(), "x", "llvm_ad_rgb", "mitsuba"),
              cache_key(scene, RenderOptions(), "", "scalar_rgb", "mitsuba"),
              cache_key(scene, RenderOptions(), "", "llvm_ad_rgb", "fake")}
    assert base not in others and len(others) == 5


def test_changed_renderer_code_changes_the_cache_key(tmp_path, monkeypatch):
    """A result is only as good as the code that made it: a code change renders it again."""
    from compare.batch import planning
    from compare.scene import load_scene

    scene = load_scene(write_scene(tmp_path / "a.toml", tiny_scene("a")))
    base = cache_key(scene, RenderOptions(), "", "llvm_ad_rgb", "mitsuba")
    monkeypatch.setattr(planning, "code_fingerprint", lambda: "another version of the renderers")
    assert cache_key(scene, RenderOptions(), "", "llvm_ad_rgb", "mitsuba") != base


def test_corrupt_result_is_rendered_again(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    run_batch([scenes], out=out, backend=FAKE)
    (out / "a" / "a.json").write_text("{ not json")
    assert run_batch([scenes], out=out, backend=FAKE).rendered == 1
    (out / "a" / "a.exr").unlink()
    assert run_batch([scenes], out=out, backend=FAKE).rendered == 1


def test_plan_gives_each_entry_a_key_or_an_error(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    (scenes / "broken.toml").write_text("name = \n")
    entries = plan([scenes], RenderOptions())
    by = {e.name: e for e in entries}
    assert by["a"].error is None and len(by["a"].key) == 64
    assert by["broken"].error.startswith(f"{scenes / 'broken.toml'}: TOML syntax error")
    assert np.all([e.stem for e in entries])


def _logged(log: Path, start: int) -> tuple[list[str], int]:
    """Scene names of the renders the fake backend logged after line ``start`` (each local and reference
    render one line), and the new line count."""
    lines = log.read_text().splitlines() if log.exists() else []
    return sorted(line.split()[1] + ":" + line.split()[2] for line in lines[start:]), len(lines)


def _material_value(d):
    d["materials"]["red"]["k_diffuse"] = 0.5


def _camera(d):
    d["camera"]["fov"] = 45.0


def _render_settings(d):
    d["render"]["spp"] = 8


def _transform(d):
    d["objects"][0]["transform"]["translate"] = [0.0, 1.2, 0.0]


CHANGES = {"material": _material_value, "camera": _camera, "render": _render_settings, "transform": _transform}


def test_each_kind_of_scene_change_rerenders_exactly_its_scene(tmp_path, monkeypatch):
    """A material's value, the camera, the render settings, an object's transform: each is part of what a
    result depends on, so changing it (one kind in each of four scenes) renders exactly those scenes again,
    each once (its local and its reference render, counted by the fake backend's own log), and not the
    fifth, unchanged scene."""
    log = tmp_path / "renders.log"
    monkeypatch.setenv("LIGHTGAP_FAKE_LOG", str(log))
    names = (*CHANGES, "untouched")
    scenes = scene_dir(tmp_path, names)
    out = tmp_path / "out"
    first = run_batch([scenes], out=out, backend=FAKE, report=False)
    assert _counts(first) == (5, 0, 0), [o.reason for o in first.of("failed")]
    seen, count = _logged(log, 0)
    assert seen == sorted(f"{n}:{what}" for n in names for what in ("local", "reference")), seen
    for name, change in CHANGES.items():
        d = tiny_scene(name)
        change(d)
        write_scene(scenes / f"{name}.toml", d)
    s = run_batch([scenes], out=out, backend=FAKE, report=False)
    rendered = sorted(o.entry.id for o in s.of("rendered"))
    assert rendered == sorted(f"{n}/{n}" for n in CHANGES), rendered
    assert [o.entry.id for o in s.of("cached")] == ["untouched/untouched"] and s.failed == 0
    seen, _ = _logged(log, count)
    assert seen == sorted(f"{n}:{what}" for n in CHANGES for what in ("local", "reference")), seen
