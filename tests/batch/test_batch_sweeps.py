"""Sweeps: ``--sweep KEY=V1,V2,...`` (TOML values, re-validated, errors naming the point) and ``[sweep]`` tables."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from batch_helpers import FAKE, scene_dir, tiny_scene, write_scene  # noqa: E402

from compare.batch import parse_sweep, plan, run_batch  # noqa: E402
from compare.presets import PREVIEW, RenderOptions, prepare_scene  # noqa: E402
from compare.scene import load_scene  # noqa: E402


@pytest.mark.parametrize("text, key, values", [
    ("materials.white.exponent=1,4,16", "materials.white.exponent", (1, 4, 16)),
    ("render.max_depth=-1, 2 ,3", "render.max_depth", (-1, 2, 3)),
    ("lights[0].position=[0,1,0],[0,2.5,0]", "lights[0].position", ([0, 1, 0], [0, 2.5, 0])),
    ("materials.white.model=phong,blinn-phong", "materials.white.model", ("phong", "blinn-phong")),
    ('materials.white.model="phong","blinn-phong"', "materials.white.model", ("phong", "blinn-phong")),
    ("materials.white.two_sided=true,false", "materials.white.two_sided", (True, False)),
    ("lights[0].intensity=5.0,[1,2,3]", "lights[0].intensity", (5.0, [1, 2, 3])),
])
def test_parse_sweep_takes_toml_values(text, key, values):
    s = parse_sweep(text)
    assert s.key == key and s.values == values
    assert len(s.labels) == len(values) and len(set(s.labels)) == len(values)


@pytest.mark.parametrize("text, message", [
    ("nonsense", "expected KEY=V1,V2"),
    ("a.b=", "expected KEY=V1,V2"),
    ("lights[x].position=1", "malformed key path"),
    ("name=a,b", "cannot be swept"),
    ("a.b=1,,2", "empty value"),
    ("a.b=[1,2", "is not a TOML value"),
])
def test_parse_sweep_rejects_bad_input_naming_it(text, message):
    with pytest.raises(ValueError, match=message):
        parse_sweep(text)


def test_cli_sweep_renders_every_point_and_names_them(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    s = run_batch([scenes], out=out, backend=FAKE, sweeps=[parse_sweep("materials.red.k_diffuse=0.2,0.6")])
    assert s.ok and s.rendered == 2
    assert (out / "a" / "a@k_diffuse=0.2.exr").is_file() and (out / "a" / "a@k_diffuse=0.6.exr").is_file()
    doc = json.loads((out / "metrics.json").read_text())
    assert [(e["sweep"]["key"], e["sweep"]["value"]) for e in doc["scenes"]] == \
        [("materials.red.k_diffuse", 0.2), ("materials.red.k_diffuse", 0.6)]
    page = (out / "a" / "index.html").read_text()
    assert "Metrics against the swept value" in page and page.count("<svg") > 10


def test_two_sweeps_give_the_cartesian_product(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    entries = plan([scenes], RenderOptions(), sweeps=[parse_sweep("materials.red.k_diffuse=0.2,0.6"),
                                                      parse_sweep("lights[0].position=[0,4,0],[1,4,2]")])
    assert [e.label for e in entries] == ["k_diffuse=0.2,position=[0,4,0]", "k_diffuse=0.2,position=[1,4,2]",
                                          "k_diffuse=0.6,position=[0,4,0]", "k_diffuse=0.6,position=[1,4,2]"]
    assert len({e.key for e in entries}) == 4 and all(e.error is None for e in entries)


def test_invalid_sweep_point_fails_alone_and_names_the_point(tmp_path):
    scenes = scene_dir(tmp_path, ("a",))
    out = tmp_path / "out"
    s = run_batch([scenes], out=out, backend=FAKE, sweeps=[parse_sweep("materials.red.k_diffuse=0.5,-1")])
    assert s.rendered == 1 and s.failed == 1
    reason = s.of("failed")[0].reason
    assert f"{scenes / 'a.toml'} [sweep point k_diffuse=-1]: materials.red.k_diffuse:" in reason
    s = run_batch([scenes], out=out, backend=FAKE, sweeps=[parse_sweep("lights[3].position=[0,1,0]")])
    assert s.failed == 1 and "lights[3]: no such array element" in s.of("failed")[0].reason


def test_scene_file_sweep_with_labels_and_the_cli_replacing_it(tmp_path):
    d = tiny_scene("sw")
    d["sweep"] = {"key": "materials.red.k_diffuse", "values": [0.1, 0.3, 0.9], "labels": ["dark", "mid", "bright"]}
    path = write_scene(tmp_path / "scenes" / "sw.toml", d)
    entries = plan([path], RenderOptions())
    assert [e.stem for e in entries] == ["sw@dark", "sw@mid", "sw@bright"]
    assert [e.sweep["value"] for e in entries] == [0.1, 0.3, 0.9]
    entries = plan([path], RenderOptions(), sweeps=[parse_sweep("render.bounces=1,2")])
    assert [e.label for e in entries] == ["bounces=1", "bounces=2"]


def test_preview_caps_the_scene_but_not_a_swept_key(tmp_path):
    d = tiny_scene("big", spp=256, passes=8, bounces=6)
    d["camera"]["resolution"] = [640, 480]
    scene = load_scene(write_scene(tmp_path / "big.toml", d))
    p = prepare_scene(scene, RenderOptions())
    assert (p.camera.width, p.camera.height) == (PREVIEW["max_long_side"], PREVIEW["max_long_side"] * 3 // 4)
    assert (p.render.spp, p.render.passes, p.render.bounces) == (PREVIEW["spp"], PREVIEW["passes"], PREVIEW["bounces"])
    assert p.digest != scene.digest
    kept = prepare_scene(scene, RenderOptions(), fixed_keys=("render.spp",))
    assert kept.render.spp == 256 and kept.render.passes == 4
    final = prepare_scene(scene, RenderOptions(quality="final"))
    assert final is scene
    assert prepare_scene(scene, RenderOptions(quality="final", spp=3)).render.spp == 3
