"""Hostile inputs through the command line, as a user (or an attacker) gives them.

Every case is one bad scene file, mesh file, path or flag. The scene-file and path cases all go into ONE
batch, beside two good scenes, and into ONE ``lightgap validate``: each case then asserts that its own line
names its file and key path; the batch as a whole must render the good scenes, write the report and the
tables, exit 1 (some points failed) and print no traceback. Flag cases run one command each.
"""

from __future__ import annotations

import copy
import json
import os
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import pytest
import tomli_w

ROOT = Path(__file__).resolve().parents[2]
BATCH = ROOT / "tests" / "batch"
FAKE = "fake_backend:FakeBackend"


def good(name: str) -> dict:
    """A valid small scene: a sphere on a floor under a point light."""
    return copy.deepcopy({
        "name": name,
        "camera": {"origin": [0.0, 1.0, 6.0], "target": [0.0, 0.5, 0.0], "resolution": [24, 16]},
        "materials": {"white": {"k_diffuse": 0.8}, "red": {"k_diffuse": 0.6, "color_diffuse": [0.9, 0.2, 0.2]}},
        "objects": [
            {"name": "ball", "shape": "sphere", "material": "red", "segments": 8, "rings": 4,
             "transform": {"translate": [0.0, 1.0, 0.0], "scale": 0.5}},
            {"name": "floor", "shape": "rectangle", "material": "white",
             "transform": {"rotate": [{"axis": [1.0, 0.0, 0.0], "angle": -90.0}], "scale": 3.0}},
        ],
        "lights": [{"type": "point", "position": [1.0, 4.0, 2.0], "intensity": [20.0, 20.0, 20.0]}],
        "render": {"spp": 2, "passes": 3, "bounces": 2, "local_spp": 1},
    })


def _set(d: dict, path: str, value) -> dict:
    """``d`` with the value at a dotted path (``a.b[1].c``) replaced."""
    import re

    target = d
    parts = [int(p) if p.isdigit() else p for p in re.findall(r"[^.\[\]]+", path)]
    for p in parts[:-1]:
        target = target[p]
    target[parts[-1]] = value
    return d


@dataclass(frozen=True)
class Case:
    """One hostile input: how to make it, and what its message must name."""

    id: str
    key: str                        # the key path the message must name ("" for the file as a whole)
    says: str                       # a part of the message
    make: Callable[[Path], Path] = field(repr=False)  # writes the input under a folder, returns what to pass


def scene_case(id: str, key: str, says: str, change: Callable[[dict], dict] | None = None, *,
               text: str | bytes | None = None, extra: Callable[[Path], None] | None = None) -> Case:
    """A scene file: ``good(id)`` changed by ``change``, or raw ``text``; ``extra`` adds files beside it."""
    def make(folder: Path) -> Path:
        path = folder / f"{id}.toml"
        if extra is not None:
            extra(folder)
        if text is not None:
            path.write_bytes(text.encode() if isinstance(text, str) else text)
        else:
            path.write_bytes(tomli_w.dumps(change(good(id)) if change else good(id)).encode())
        return path
    return Case(id, key, says, make)


def mesh_case(id: str, says: str, mesh: str, setup: Callable[[Path], None]) -> Case:
    """A scene whose first object is the mesh file ``mesh`` (made by ``setup``)."""
    def change(d: dict) -> dict:
        d["objects"][0] = {"name": "ball", "shape": "mesh", "material": "red", "file": mesh}
        return d
    return scene_case(id, "objects[0].file", says, change, extra=setup)


def _obj(text: str, name: str) -> Callable[[Path], None]:
    return lambda folder: (folder / name).write_text(text)


def _loop(name: str) -> Callable[[Path], None]:
    def make(folder: Path) -> None:
        (folder / name).symlink_to(folder / name)
    return make


def _fifo(name: str) -> Callable[[Path], None]:
    return lambda folder: os.mkfifo(folder / name)


def _dir(name: str) -> Callable[[Path], None]:
    return lambda folder: (folder / name).mkdir()


def _link(name: str, target: str) -> Callable[[Path], None]:
    return lambda folder: (folder / name).symlink_to(target)


TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
DEEP = "x = " + "[" * 100_000 + "]" * 100_000 + "\n"

SCENE_CASES = [
    # keys, types, values
    scene_case("unknown-top", "colour", "unknown key", lambda d: {**d, "colour": 1}),
    scene_case("unknown-material-key", "materials.white.shininess", "unknown key",
               lambda d: _set(d, "materials.white.shininess", 5)),
    scene_case("negative-intensity", "lights[0].intensity[0]", "negative",
               lambda d: _set(d, "lights[0].intensity", [-1.0, 1.0, 1.0])),
    scene_case("nan-intensity", "lights[0].intensity[1]", "not a finite number",
               lambda d: _set(d, "lights[0].intensity", [1.0, float("nan"), 1.0])),
    scene_case("inf-position", "lights[0].position[2]", "not a finite number",
               lambda d: _set(d, "lights[0].position", [0.0, 1.0, float("inf")])),
    scene_case("huge-position", "lights[0].position[0]", "too large",
               lambda d: _set(d, "lights[0].position", [1e20, 1.0, 1.0])),
    scene_case("string-intensity", "lights[0].intensity", "expected a number",
               lambda d: _set(d, "lights[0].intensity", "bright")),
    scene_case("four-colours", "materials.red.color_diffuse", "array of 3",
               lambda d: _set(d, "materials.red.color_diffuse", [0.1, 0.2, 0.3, 0.4])),
    scene_case("kd-above-one", "materials.white.k_diffuse", "out of range",
               lambda d: _set(d, "materials.white.k_diffuse", 1.5)),
    scene_case("energy", "materials.red.k_specular", "reflects more than it receives",
               lambda d: _set(d, "materials.red", {"k_diffuse": 0.9, "color_diffuse": 1.0, "k_specular": 0.5,
                                                   "exponent": 10.0})),
    scene_case("exponent-zero", "materials.red.exponent", "out of range",
               lambda d: _set(d, "materials.red.exponent", 0.0)),
    scene_case("negative-emission", "materials.red.emission[0]", "negative",
               lambda d: _set(d, "materials.red.emission", [-1.0, 0.0, 0.0])),
    scene_case("unknown-material", "objects[0].material", "unknown material",
               lambda d: _set(d, "objects[0].material", "gold")),
    scene_case("duplicate-object", "objects[1].name", "duplicate object name",
               lambda d: _set(d, "objects[1].name", "ball")),
    scene_case("unknown-shape", "objects[0].shape", "is not one of",
               lambda d: _set(d, "objects[0].shape", "teapot")),
    scene_case("objects-not-tables", "objects", "expected an array of tables", lambda d: {**d, "objects": 3}),
    scene_case("bad-name", "name", "not a valid scene name", lambda d: {**d, "name": "Bad Name"}),
    scene_case("unknown-light", "lights[0].type", "is not one of",
               lambda d: _set(d, "lights[0]", {"type": "laser"})),
    scene_case("spot-beam", "lights[0].beam_width", "wider than cutoff_angle",
               lambda d: _set(d, "lights[0]", {"type": "spot", "position": [0, 3, 0], "target": [0, 0, 0],
                                               "intensity": 5.0, "cutoff_angle": 20.0, "beam_width": 30.0})),
    scene_case("directional-zero", "lights[0].direction", "zero length",
               lambda d: _set(d, "lights[0]", {"type": "directional", "direction": [0, 0, 0], "irradiance": 1.0})),
    scene_case("area-missing-object", "lights[0].object", "unknown object",
               lambda d: _set(d, "lights[0]", {"type": "area", "object": "lamp"})),
    scene_case("area-not-emissive", "lights[0].object", "has no emission",
               lambda d: _set(d, "lights[0]", {"type": "area", "object": "ball"})),
    # the camera
    scene_case("target-is-origin", "camera.target", "target equals origin",
               lambda d: _set(d, "camera.target", d["camera"]["origin"])),
    scene_case("up-parallel", "camera.up", "parallel",
               lambda d: _set(d, "camera.up", [0.0, -0.5, -6.0])),
    scene_case("near-clip-tiny", "camera.near_clip", "out of range", lambda d: _set(d, "camera.near_clip", 1e-30)),
    scene_case("far-clip-huge", "camera.far_clip", "out of range", lambda d: _set(d, "camera.far_clip", 1e300)),
    scene_case("fov-tiny", "camera.fov", "expected fov in", lambda d: _set(d, "camera.fov", 1e-300)),
    scene_case("fov-180", "camera.fov", "out of range", lambda d: _set(d, "camera.fov", 180.0)),
    scene_case("resolution-zero", "camera.resolution", "out of range", lambda d: _set(d, "camera.resolution", [0, 16])),
    scene_case("resolution-huge", "camera.resolution", "out of range",
               lambda d: _set(d, "camera.resolution", [16385, 16])),
    # transforms
    scene_case("scale-zero", "objects[0].transform.scale", "degenerate",
               lambda d: _set(d, "objects[0].transform.scale", 0.0)),
    scene_case("scale-huge", "objects[0].transform.scale", "too large",
               lambda d: _set(d, "objects[0].transform.scale", 1e20)),
    scene_case("rotate-zero-axis", "objects[1].transform.rotate[0].axis", "zero length",
               lambda d: _set(d, "objects[1].transform.rotate[0].axis", [0.0, 0.0, 0.0])),
    # [render]
    scene_case("spp-negative", "render.spp", "out of range", lambda d: _set(d, "render.spp", -5)),
    scene_case("spp-zero", "render.spp", "out of range", lambda d: _set(d, "render.spp", 0)),
    scene_case("max-depth-zero", "render.max_depth", "renders nothing", lambda d: _set(d, "render.max_depth", 0)),
    scene_case("local-spp-square", "render.local_spp", "perfect square", lambda d: _set(d, "render.local_spp", 3)),
    scene_case("seed-negative", "render.seed", "out of range", lambda d: _set(d, "render.seed", -1)),
    scene_case("passes-one", "render.passes", "out of range", lambda d: _set(d, "render.passes", 1)),
    # sweeps
    scene_case("sweep-key", "sweep.key", "malformed key path",
               lambda d: {**d, "sweep": {"key": "lights[", "values": [1, 2]}}),
    scene_case("sweep-invalid-point", "sweep.values[1]", "makes the scene invalid",
               lambda d: {**d, "sweep": {"key": "materials.red.k_diffuse", "values": [0.5, 2.0]}}),
    scene_case("sweep-labels", "sweep.labels", "distinct",
               lambda d: {**d, "sweep": {"key": "materials.red.k_diffuse", "values": [0.5, 0.6],
                                         "labels": ["x", "x"]}}),
    # the file as a whole
    scene_case("syntax", "", "TOML syntax error", text="name = \n[camera\n"),
    scene_case("deep", "", "nesting", text=DEEP),
    scene_case("latin1", "", "not UTF-8", text=b"name = \"caf\xe9\"\n"),
    scene_case("nul-byte", "", "TOML syntax error", text="name = \"a\x00b\"\n"),
    # resources: a sphere that would take gigabytes is refused before it is tessellated
    scene_case("huge-sphere", "objects[0].segments", "triangles",
               lambda d: _set(d, "objects[0]", {"name": "ball", "shape": "sphere", "material": "red",
                                                "segments": 4096, "rings": 4096})),
    # mesh files
    mesh_case("mesh-missing", "not found", "gone.obj", lambda folder: None),
    mesh_case("mesh-directory", "directory", "x.obj", _dir("x.obj")),
    mesh_case("mesh-fifo", "FIFO", "pipe.obj", _fifo("pipe.obj")),
    mesh_case("mesh-dev-zero", "character device", "zero.obj", _link("zero.obj", "/dev/zero")),
    mesh_case("mesh-loop", "symbolic link", "loop.obj", _loop("loop.obj")),
    mesh_case("mesh-nul", "NUL", "a\u0000.obj", lambda folder: None),
    mesh_case("mesh-long-name", "too long", "m" * 300 + ".obj", lambda folder: None),
    mesh_case("mesh-huge-coordinate", "beyond ±1e+15", "far.obj", _obj("v 1e39 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "far.obj")),
    mesh_case("mesh-nan-coordinate", "NaN", "nan.obj", _obj("v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "nan.obj")),
    mesh_case("mesh-bad-index", "out of range", "index.obj", _obj(TRI + "f 1 2 9\n", "index.obj")),
    mesh_case("mesh-no-faces", "no faces", "empty.obj", _obj("v 0 0 0\n", "empty.obj")),
    mesh_case("mesh-bad-ply", "", "bad.ply", _obj("ply\nformat nonsense\nend_header\n", "bad.ply")),
    mesh_case("mesh-format", "unsupported mesh format", "m.stl", _obj("solid x\n", "m.stl")),
]


def path_case(id: str, says: str, setup: Callable[[Path], Path]) -> Case:
    return Case(id, "", says, setup)


def _long(folder: Path) -> Path:
    return folder / ("n" * 300 + ".toml")


def _made(fn: Callable[[Path], None], name: str) -> Callable[[Path], Path]:
    def make(folder: Path) -> Path:
        fn(folder)
        return folder / name
    return make


PATH_CASES = [
    path_case("path-missing", "not found", lambda folder: folder / "nowhere.toml"),
    path_case("path-directory", "directory", _made(_dir("dir.toml"), "dir.toml")),
    path_case("path-fifo", "FIFO", _made(_fifo("pipe.toml"), "pipe.toml")),
    path_case("path-dev-zero", "character device", _made(_link("zero.toml", "/dev/zero"), "zero.toml")),
    path_case("path-loop", "symbolic link", _made(_loop("loop.toml"), "loop.toml")),
    path_case("path-long-name", "too long", _long),
]

ALL = SCENE_CASES + PATH_CASES


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    """Every case made in one folder, the arguments of one batch and one validate, and their results."""
    tmp = tmp_path_factory.mktemp("hostile")
    scenes = tmp / "scenes"
    scenes.mkdir()
    given = {}
    for case in ALL:
        folder = scenes / case.id
        folder.mkdir()
        given[case.id] = case.make(folder)
    goods = []
    for name in ("good-a", "good-b"):
        path = scenes / f"{name}.toml"
        path.write_bytes(tomli_w.dumps(good(name)).encode())
        goods.append(path)
    args = [str(goods[0])] + [str(given[c.id]) for c in ALL] + [str(goods[1]), str(goods[0])]  # good-a twice
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(BATCH), str(ROOT)]), "LIGHTGAP_MEMORY_LIMIT": "2G"}
    out = tmp / "out"
    run = subprocess.run([sys.executable, "-m", "compare", "run", *args, "--out", str(out), "--backend", FAKE],
                         capture_output=True, text=True, timeout=300, cwd=ROOT, env=env)
    validate = subprocess.run([sys.executable, "-m", "compare", "validate", *args], capture_output=True,
                              text=True, timeout=300, cwd=ROOT, env=env)
    return {"given": given, "run": run, "validate": validate, "out": out}


def _line(text: str, file: Path, key: str) -> str:
    """The message line about ``file`` (and ``key``) in ``text``."""
    head = f"{file}: {key}: " if key else f"{file}: "
    lines = [line for line in text.splitlines() if head in line]
    assert lines, f"no line starting {head!r} in:\n{text}"
    return lines[0]


@pytest.mark.parametrize("case", ALL, ids=[c.id for c in ALL])
def test_validate_names_the_file_and_key_of_each_problem(hostile, case):
    r = hostile["validate"]
    assert r.returncode == 2
    assert "Traceback" not in r.stderr + r.stdout
    line = _line(r.stdout + r.stderr, hostile["given"][case.id], case.key)
    assert case.says.lower() in line.lower(), line


@pytest.mark.parametrize("case", ALL, ids=[c.id for c in ALL])
def test_the_batch_fails_each_case_alone_with_its_reason(hostile, case):
    r = hostile["run"]
    assert "Traceback" not in r.stderr
    line = _line(r.stderr, hostile["given"][case.id], case.key)
    assert case.says.lower() in line.lower(), line
    failures = json.loads((hostile["out"] / "metrics.json").read_text())["failures"]
    assert any(str(hostile["given"][case.id]) in f["reason"] for f in failures)


def test_the_batch_renders_the_good_scenes_once_and_writes_the_report(hostile):
    r, out = hostile["run"], hostile["out"]
    assert r.returncode == 1, r.stderr[-3000:]  # some points failed, the rest rendered
    run = json.loads((out / "batch.json").read_text())["runs"][-1]
    assert sorted(run["rendered"]) == ["good-a/good-a", "good-b/good-b"]  # good-a was given twice, renders once
    assert (out / "index.html").is_file() and (out / "good-a" / "index.html").is_file()
    tables = json.loads((out / "metrics.json").read_text())
    assert sorted(s["scene"] for s in tables["scenes"]) == ["good-a", "good-b"]
    assert len(tables["failures"]) == len(ALL)
    assert f"{len(ALL)} failed" in r.stderr.splitlines()[-1]


FLAG_CASES = [
    ("run-spp-negative", ["run", "{scene}", "--spp", "-5"], "--spp: -5 is out of range"),
    ("run-spp-zero", ["run", "{scene}", "--spp", "0"], "--spp: 0 is out of range"),
    ("run-spp-huge", ["run", "{scene}", "--spp", "99999999"], "--spp: 99999999 is out of range"),
    ("run-jobs-zero", ["run", "{scene}", "--jobs", "0"], "--jobs must be at least 1"),
    ("run-target-error", ["run", "{scene}", "--target-error", "-1"], "target_error must be a positive number"),
    ("run-sweep", ["run", "{scene}", "--sweep", "nonsense"], "expected KEY=V1,V2"),
    ("run-sweep-deep", ["run", "{scene}", "--sweep", "render.spp=" + "[" * 5000 + "]" * 5000], "--sweep"),
    ("run-sweep-product", ["run", "{scene}", "--sweep", "render.spp=" + ",".join(map(str, range(1, 101))),
                           "--sweep", "render.passes=" + ",".join(map(str, range(2, 102)))], "10000 points"),
    ("run-out-foreign", ["run", "{scene}", "--out", "{foreign}"], "not a lightgap output folder"),
    ("render-spp-negative", ["render", "{scene}", "--spp", "-5"], "--spp: -5 is out of range"),
    ("render-seed-negative", ["render", "{scene}", "--seed", "-1"], "--seed: -1 is out of range"),
    ("render-max-depth-zero", ["render", "{scene}", "--max-depth", "0"], "--max-depth: 0 renders nothing"),
    ("render-spp-zero", ["render", "{scene}", "--spp", "0"], "--spp: 0 is out of range"),
    ("validate-nothing", ["validate", "{missing}"], "file not found"),
]


@pytest.mark.parametrize("id, argv, says", FLAG_CASES, ids=[c[0] for c in FLAG_CASES])
def test_bad_flags_are_usage_errors_naming_the_flag(tmp_path, id, argv, says):
    scene = tmp_path / "s.toml"
    scene.write_bytes(tomli_w.dumps(good("s")).encode())
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "mine.txt").write_text("not lightgap's")
    values = {"scene": str(scene), "foreign": str(foreign), "missing": str(tmp_path / "missing.toml")}
    args = [a.format(**values) for a in argv] + (["--out", str(tmp_path / "out")] if argv[0] == "run"
                                                 and "--out" not in argv else [])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(BATCH), str(ROOT)])}
    backend = ["--backend", FAKE] if argv[0] == "run" else []
    r = subprocess.run([sys.executable, "-m", "compare", *args, *backend], capture_output=True, text=True,
                       timeout=120, cwd=ROOT, env=env)
    assert r.returncode == 2, r.stderr
    assert says in r.stdout + r.stderr and "Traceback" not in r.stdout + r.stderr
    assert (foreign / "mine.txt").read_text() == "not lightgap's" and sorted(os.listdir(foreign)) == ["mine.txt"]
