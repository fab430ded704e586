"""The glTF flags (--gltf-scene, --camera, --light-scale, --emission-scale, --default-light) on ``run``, ``render``
and ``validate``, as on ``import``: one definition, the same meaning, carried to the batch's workers, in the key.

Most checks look at the Scene a command builds (the batch's entries read in this process as its workers read
them); one batch runs through the worker processes with the fake backend (tests/batch/fake_backend.py).
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

from compare import cli
from compare.batch import plan
from compare.batch.planning import code_fingerprint, expand_files
from compare.batch.points import entry_scene
from compare.presets import RenderOptions
from compare.scene import load_scene
from compare.scene.gltf import PHOTOMETRIC_SCALE, GltfOptions
from compare.scene.gltf.arguments import GLTF_FLAGS, gltf_options
from tests.batch.batch_helpers import FAKE, HERE, tiny_scene, write_scene
from tests.gltf.helpers import textured_room, write
from tests.rounding import gamma

SIDE = [3.0, 1.5, 3.0]


def _room(folder: Path, name: str = "room.glb", *, lights: bool = True) -> Path:
    """The textured room with a second camera ``side`` (node ``side-cam``) and a second glTF scene (floor and
    bulb only); ``lights=False``: no KHR_lights_punctual at all."""
    b = textured_room()
    cam = b.camera(0.9, aspect=4 / 3, name="side")
    b.node(camera=cam, name="side-cam", translation=SIDE)
    b.doc["scenes"].append({"nodes": [0, 3]})  # the floor and the bulb's node
    if not lights:
        b.doc.pop("extensions")
        b.doc["extensionsUsed"].remove("KHR_lights_punctual")
        for node in b.doc["nodes"]:
            node.pop("extensions", None)
    folder.mkdir(parents=True, exist_ok=True)
    return write(b, folder, name)


def _args(command: str, *argv: str):
    return cli.build_parser().parse_args([command, *argv])


def _entries(files: list[Path], *flags: str) -> list:
    """The entries of ``lightgap run FILES FLAGS``, planned as run_command plans them."""
    args = _args("run", *map(str, files), *flags)
    gltf = gltf_options(args, expand_files(files)[0])
    return plan(files, RenderOptions(), gltf=gltf, backend="fake", variant="fake")


def _run_scenes(files: list[Path], *flags: str) -> dict[str, object]:
    """name → the Scene each entry of ``lightgap run FILES FLAGS`` renders (read as a worker reads it)."""
    entries = _entries(files, *flags)
    assert all(e.error is None for e in entries), [e.error for e in entries]
    return {e.name: entry_scene(e) for e in entries}


def _keys(files: list[Path], *flags: str) -> dict[str, str]:
    return {e.name: e.key for e in _entries(files, *flags)}


def test_every_command_takes_the_same_glTF_flags():
    """One definition: import, run, render and validate parse each flag to the same destination and default."""
    for command in ("import", "run", "render", "validate"):
        args = _args(command, "x.glb")
        assert {dest: getattr(args, dest) for dest in GLTF_FLAGS.values()} == {
            "gltf_scene": None, "camera": None, "light_scale": None, "emission_scale": None, "default_light": False}
        assert gltf_options(args) == GltfOptions()
    flags = ["--gltf-scene", "1", "--camera", "side", "--light-scale", "0.5", "--emission-scale", "2",
             "--default-light"]
    want = GltfOptions(scene=1, camera="side", light_scale=0.5, emission_scale=2.0, default_light=True)
    assert {command: gltf_options(_args(command, "x.glb", *flags)) for command in ("run", "render", "validate")} == \
        dict.fromkeys(("run", "render", "validate"), want)
    imported = _args("import", "x.glb", *flags, "--width", "40")  # import's own --width, --height: as cli passes them
    assert gltf_options(imported, width=imported.width, height=imported.height) == GltfOptions(
        scene=1, camera="side", width=40, light_scale=0.5, emission_scale=2.0, default_light=True)


def test_run_picks_the_camera_by_node_or_camera_name(tmp_path):
    room = _room(tmp_path)
    default = _run_scenes([room])["room"]
    for name in ("side", "side-cam"):
        scene = _run_scenes([room], "--camera", name)["room"]
        assert np.allclose(scene.camera.origin, SIDE) and not np.allclose(default.camera.origin, SIDE)
    assert cli.main(["validate", str(room), "--camera", "side"]) == 0


def test_light_scale_scales_every_lights_radiance_linearly(tmp_path):
    room = _room(tmp_path)
    base = _run_scenes([room])["room"]
    scaled = _run_scenes([room], "--light-scale", repr(3 * PHOTOMETRIC_SCALE))["room"]
    assert len(base.lights) == len(scaled.lights) == 2
    for a, b in zip(base.lights, scaled.lights, strict=True):
        # I·(3s) against 3·(I·s): the candela times the scale, either way, a rounding or two on each side
        assert np.max(a.intensity) > 0 and np.allclose(np.asarray(b.intensity), 3 * np.asarray(a.intensity),
                                                       rtol=gamma(4), atol=0)
    # the bulb is 683·20 cd of white light: 20 W/sr at the default 1/683 W/lm
    assert np.allclose(base.lights[0].intensity, 20.0)


def test_run_reads_the_file_as_import_writes_it(tmp_path):
    """The same flags give the same lights and camera through ``run`` as through the TOML ``import`` writes."""
    room = _room(tmp_path)
    flags = ["--camera", "side", "--light-scale", "0.01"]
    out = tmp_path / "imported" / "room.toml"
    assert cli.main(["import", str(room), "--out", str(out), *flags]) == 0
    direct, imported = _run_scenes([room], *flags)["room"], load_scene(out)
    assert direct.lights == imported.lights and direct.camera == imported.camera
    assert tomllib.loads(out.read_text())["lights"][0]["intensity"] == pytest.approx([683 * 20.0 * 0.01] * 3)


def test_default_light_only_when_asked(tmp_path, capsys):
    dark = _room(tmp_path, lights=False)
    assert _run_scenes([dark])["room"].lights == ()
    lit = _run_scenes([dark], "--default-light")["room"]
    assert [light.name for light in lit.lights] == ["default-light"] and np.max(lit.lights[0].intensity) > 0
    assert cli.main(["validate", "-v", str(dark), "--default-light"]) == 0
    assert "1 lights" in capsys.readouterr().out
    # a file with lights keeps them as they are
    room = _room(tmp_path / "lit")
    assert _run_scenes([room], "--default-light")["room"].lights == _run_scenes([room])["room"].lights


def test_gltf_scene_picks_the_scene(tmp_path, capsys):
    room = _room(tmp_path)
    assert len(_run_scenes([room])["room"].objects) == 3
    second = _run_scenes([room], "--gltf-scene", "1")["room"]
    assert [o.name for o in second.objects] == ["floor"] and len(second.lights) == 1
    assert cli.main(["validate", str(room), "--gltf-scene", "1"]) == 0
    capsys.readouterr()
    assert cli.main(["validate", str(room), "--gltf-scene", "2"]) == 2
    assert f"{room}: /scenes: --gltf-scene 2: the file has 2 scene(s)" in capsys.readouterr().out


def test_a_camera_a_file_lacks_is_refused_naming_the_file_and_the_camera(tmp_path, capsys):
    """A batch: the glTF file without the camera stops it before anything renders (exit 2, no traceback)."""
    folder = tmp_path / "scenes"
    with_side = _room(folder, "a.glb")
    without = write(textured_room(), folder, "b.glb")
    write_scene(folder / "c.toml", tiny_scene("c"))
    out = tmp_path / "out"
    assert cli.main(["run", str(folder), "--camera", "side", "--out", str(out), "--backend", FAKE, "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{without}: /cameras: --camera 'side': no camera of that name in the scene; its cameras: cam" in err
    assert str(with_side) not in err and "Traceback" not in err and not out.exists()
    for command in (["validate", str(without)], ["render", str(without), "--out", str(tmp_path / "x.exr")]):
        assert cli.main([*command, "--camera", "side"]) == 2
        captured = capsys.readouterr()
        assert "--camera 'side': no camera of that name" in captured.out + captured.err
        assert "Traceback" not in captured.out + captured.err


@pytest.mark.parametrize("command", ["run", "validate", "render"])
def test_glTF_flags_without_a_glTF_file_are_an_error(tmp_path, capsys, command):
    toml = write_scene(tmp_path / "c.toml", tiny_scene("c"))
    extra = {"run": ["--out", str(tmp_path / "out"), "--backend", FAKE], "render": ["--out", str(tmp_path / "c.exr")],
             "validate": []}[command]
    assert cli.main([command, str(toml), "--camera", "side", "--light-scale", "1", *extra]) == 2
    err = capsys.readouterr().err
    assert "--camera, --light-scale: these options are for glTF files (.gltf, .glb), and no scene given is one" in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "c.exr").exists()


def test_the_flags_apply_to_the_glTF_files_of_a_mixed_batch_only(tmp_path):
    folder = tmp_path / "scenes"
    _room(folder, "a.glb")
    toml = write_scene(folder / "c.toml", tiny_scene("c"))
    scenes = _run_scenes([folder], "--camera", "side", "--light-scale", "1")
    assert np.allclose(scenes["a"].camera.origin, SIDE)
    assert scenes["c"].digest == load_scene(toml).digest


def test_the_flags_are_in_the_cache_key(tmp_path):
    """Another camera or light scale is another key; the same flags the same key; the TOML scene's key stays."""
    folder = tmp_path / "scenes"
    _room(folder, "a.glb")
    write_scene(folder / "c.toml", tiny_scene("c"))
    default = _keys([folder])
    side = _keys([folder], "--camera", "side")
    brighter = _keys([folder], "--camera", "side", "--light-scale", "0.01")
    assert side == _keys([folder], "--camera", "side-cam")  # the same camera, by its node's name
    assert len({default["a"], side["a"], brighter["a"]}) == 3
    assert default["c"] == side["c"] == brighter["c"]
    assert _keys([folder], "--camera", "main") == default  # naming the default camera changes nothing rendered


def test_the_workers_render_with_the_flags_and_the_cache_follows_them(tmp_path, monkeypatch):
    """Through ``lightgap run`` and its worker process: rendered with the camera, then cached (the keys of other
    flags: test_the_flags_are_in_the_cache_key)."""
    monkeypatch.syspath_prepend(str(HERE))
    code_fingerprint.cache_clear()  # the workers hash the sources as they are now: so must this process
    room = _room(tmp_path / "scenes")
    out = tmp_path / "out"

    def run(*flags: str) -> dict:
        assert cli.main(["run", str(room), "--out", str(out), "--backend", FAKE, "--no-report", "-q", *flags]) == 0
        return json.loads((out / "batch.json").read_text())["runs"][-1]

    assert run("--camera", "side")["rendered"] == ["room/room"]
    assert run("--camera", "side")["rendered"] == []
    summary = json.loads((out / "room" / "room.json").read_text())
    side = load_scene(room, gltf=GltfOptions(camera="side"))
    assert summary["metadata"]["source_hash"] == side.digest != load_scene(room).digest


def test_a_dask_worker_rebuilds_the_scene_the_flags_made(tmp_path):
    """The task the client sends (as ClusterPool._submit makes it) holds the scene read with the flags."""
    pytest.importorskip("distributed")
    from compare.batch.cluster import _mesh_files, _thaw
    from compare.batch.remote import PointTask, task_scene

    room = _room(tmp_path / "scenes")
    [entry] = _entries([room], "--camera", "side", "--light-scale", "0.01")
    scene = entry_scene(entry)
    task = PointTask(entry, _thaw(scene.raw), str(scene.source), str(tmp_path / "not-on-this-worker"), scene.digest,
                     _mesh_files(scene))
    rebuilt = task_scene(task, str(tmp_path / "scratch"))
    assert rebuilt.digest == scene.digest == load_scene(room, gltf=entry.gltf).digest != load_scene(room).digest
    assert np.allclose(rebuilt.camera.origin, SIDE) and rebuilt.lights == scene.lights
