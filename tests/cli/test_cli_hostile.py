"""The command line under hostile input: one line per problem, the right exit code, never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomli_w

from compare import cli
from compare.cli import main

from tests.scene.helpers import base_scene

ROOT = Path(__file__).resolve().parents[2]


def _write(path: Path, d: dict | None = None) -> Path:
    path.write_bytes(tomli_w.dumps(d if d is not None else base_scene()).encode())
    return path


def _lightgap(*args: str, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m compare ARGS`` in a fresh process, with a timeout (a FIFO must never block it)."""
    return subprocess.run([sys.executable, "-m", "compare", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT, env={**os.environ, **(env or {})})


# ----------------------------------------------------------------------------- render flags


@pytest.mark.parametrize("flag, value, words", [
    ("--spp", "-5", "--spp: -5 is out of range; expected [1, 1048576]"),
    ("--spp", "0", "--spp: 0 is out of range; expected [1, 1048576]"),
    ("--seed", "-1", "--seed: -1 is out of range; expected [0, 2147483647]"),
    ("--max-depth", "0", "--max-depth: 0 renders nothing"),
    ("--max-depth", "-7", "--max-depth: -7 is out of range"),
])
def test_render_flags_are_checked_like_the_scene_file(tmp_path, flag, value, words):
    scene = _write(tmp_path / "s.toml")
    out = tmp_path / "out.exr"
    r = _lightgap("render", str(scene), flag, value, "--out", str(out))
    assert r.returncode == 2, r.stderr
    assert f"lightgap render: {words}" in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


def test_render_out_with_a_nul_is_refused(tmp_path, capsys):
    assert main(["render", str(_write(tmp_path / "s.toml")), "--out", "x\0.exr"]) == 2
    assert "lightgap render: --out: the path contains a NUL character" in capsys.readouterr().err


def test_render_too_many_samples_for_mitsuba_is_refused(tmp_path, capsys):
    d = base_scene()
    d["camera"]["resolution"] = [4096, 4096]
    scene = _write(tmp_path / "s.toml", d)
    assert main(["render", str(scene), "--spp", "1048576", "--out", str(tmp_path / "o.exr")]) == 2
    assert "--spp: 1048576 samples per pixel at 4096x4096" in capsys.readouterr().err


def test_render_beyond_the_memory_limit_names_the_resolution(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("LIGHTGAP_MEMORY_LIMIT", "300M")
    d = base_scene()
    d["camera"]["resolution"] = [4096, 4096]
    scene = _write(tmp_path / "s.toml", d)
    assert main(["render", str(scene), "--spp", "1", "--out", str(tmp_path / "o.exr")]) == 2
    assert f"{scene}: camera.resolution: 4096x4096 pixels" in capsys.readouterr().err


@pytest.mark.parametrize("out, words", [
    (lambda d: d, "is a directory"),
    (lambda d: d / "s.toml" / "x.exr", "not a directory"),
    (lambda d: Path("/proc/lightgap-test/x.exr"), ""),  # read-only for root too
])
def test_unwritable_out_fails_before_rendering(tmp_path, capsys, out, words):
    scene = _write(tmp_path / "s.toml")
    target = out(tmp_path)
    assert main(["render", str(scene), "--out", str(target)]) == 1
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lightgap: ") and words in lines[0], err
    assert str(target) in lines[0] or str(target.parent) in lines[0]


# ----------------------------------------------------------------------------- unexpected errors and --debug


def _boom(*args, **kwargs):
    raise RuntimeError("the renderer\nfell over")


def test_unexpected_error_is_one_line_without_debug(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    monkeypatch.setattr("compare.scene.load_scene", _boom)
    assert main(["render", str(_write(tmp_path / "s.toml"))]) == 1
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "lightgap: RuntimeError: the renderer fell over"
    assert "--debug" in err[1] and len(err) == 2


@pytest.mark.parametrize("argv, env", [(["--debug"], None), ([], "1")])
def test_debug_lets_the_exception_through(tmp_path, monkeypatch, argv, env):
    if env is None:
        monkeypatch.delenv(cli.DEBUG_ENV, raising=False)
    else:
        monkeypatch.setenv(cli.DEBUG_ENV, env)
    monkeypatch.setattr("compare.scene.load_scene", _boom)
    with pytest.raises(RuntimeError, match="fell over"):
        main([*argv, "render", str(_write(tmp_path / "s.toml"))])


def test_os_error_names_the_path(tmp_path, capsys, monkeypatch):
    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied", "/some/where.exr")

    monkeypatch.setattr("compare.scene.load_scene", denied)
    assert main(["render", str(_write(tmp_path / "s.toml"))]) == 1
    assert capsys.readouterr().err.strip() == "lightgap: /some/where.exr: Permission denied"


def test_scene_error_from_any_command_is_reported_as_issues(tmp_path, capsys, monkeypatch):
    from compare.errors import SceneError

    def invalid(*args, **kwargs):
        raise SceneError.single("x.toml", "camera.fov", "bad")

    monkeypatch.setattr("compare.scene.expand_scene_paths", invalid)
    assert main(["validate", "x.toml"]) == 2
    assert capsys.readouterr().err.strip() == "x.toml: camera.fov: bad"


def test_interrupt_exits_130(tmp_path, capsys, monkeypatch):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("compare.scene.load_scene", interrupt)
    assert main(["render", str(_write(tmp_path / "s.toml"))]) == 130
    assert "Traceback" not in capsys.readouterr().err


def test_malformed_memory_limit_is_a_clear_error(tmp_path):
    r = _lightgap("validate", str(_write(tmp_path / "s.toml")), env={"LIGHTGAP_MEMORY_LIMIT": "plenty"})
    assert r.returncode == 2
    assert r.stderr.startswith("lightgap: LIGHTGAP_MEMORY_LIMIT: 'plenty' is not a size")
    assert "Traceback" not in r.stderr


# ----------------------------------------------------------------------------- validate goes on


def test_validate_goes_on_over_every_bad_path(tmp_path):
    good = _write(tmp_path / "good.toml")
    bad_scene = base_scene()
    bad_scene["camera"]["near_clip"] = 1e-30
    bad = _write(tmp_path / "bad.toml", bad_scene)
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.toml"
    loop.symlink_to(loop)
    (tmp_path / "dir.toml").mkdir()
    mesh = base_scene()
    mesh["objects"][1] = {"name": "floor", "shape": "mesh", "file": "pipe.obj", "material": "white"}
    os.mkfifo(tmp_path / "pipe.obj")
    meshy = _write(tmp_path / "meshy.toml", mesh)
    r = _lightgap("validate", str(good), str(bad), str(fifo), str(loop), "/dev/zero", str(tmp_path / "nope.toml"),
                  str(meshy), str(tmp_path / "dir.toml"), str(good), timeout=60)
    out = r.stdout.splitlines()
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr
    assert any(line.startswith(f"{bad}: camera.near_clip: ") for line in out)
    assert f"{fifo}: a FIFO (named pipe), not a regular file" in out
    assert any(line.startswith(f"{loop}: too many levels of symbolic links") for line in out)
    assert "/dev/zero: a character device, not a regular file" in out
    assert f"{tmp_path / 'nope.toml'}: file not found" in out
    assert any(line.startswith(f"{meshy}: objects[1].file: mesh file 'pipe.obj': a FIFO") for line in out)
    assert f"{tmp_path / 'dir.toml'}: no scene files (*.toml, *.gltf, *.glb) in this directory" in out
    assert not any(line.startswith(str(good)) for line in out)
    assert "7 of 8 scene files are invalid" in r.stderr


def test_validate_escapes_control_characters_from_paths_and_files(tmp_path, capsys):
    name = tmp_path / "evil\x1b]0;pwned\x07.toml"
    d = base_scene()
    d["materials"]["white"]["k_diffuse"] = "\x1b[2J"
    _write(name, d)
    assert main(["validate", str(name)]) == 2
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out
    assert "evil\\x1b]0;pwned\\x07.toml" in out


def test_validate_a_nul_in_an_argument_is_an_issue(capsys):
    assert main(["validate", "bad\0name.toml"]) == 2
    assert "bad\\x00name.toml: the path contains a NUL character" in capsys.readouterr().out


def test_module_docstring_does_not_claim_every_exit_code():
    assert "the only place that" not in (cli.__doc__ or "")
