"""Hostile paths and files: every one gives a SceneIssue naming the file and the key path, nothing hangs or crashes."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import tomli_w

from compare import limits
from compare.errors import InputFileError, SceneError
from compare.scene import SCENE_FILE_MAX_BYTES, expand_scene_paths, load_scene, read_scene_file

from .helpers import base_scene

ROOT = Path(__file__).resolve().parents[2]


def _write_scene(path: Path, d: dict | None = None) -> Path:
    path.write_bytes(tomli_w.dumps(d if d is not None else base_scene()).encode())
    return path


def _mesh_scene(tmp_path: Path, file: str) -> Path:
    d = base_scene()
    d["objects"][1] = {"name": "floor", "shape": "mesh", "file": file, "material": "white"}
    return _write_scene(tmp_path / "scene.toml", d)


def _issue(info, path: str):
    found = [i for i in info.value.issues if i.path == path]
    assert found, f"no issue at {path!r}: {info.value}"
    return found[0]


def _run_python(code: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (anything that could block forever is tested this way)."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)


# ----------------------------------------------------------------------------- the scene file itself


def _loop(tmp_path: Path, name: str) -> Path:
    a, b = tmp_path / f"a-{name}", tmp_path / name
    a.symlink_to(b)
    b.symlink_to(a)
    return b


@pytest.mark.parametrize("make, words", [
    (lambda d: d / "missing.toml", "not found"),
    (lambda d: _loop(d, "loop.toml"), "symbolic links"),
    (lambda d: d / ("x" * 300 + ".toml"), "too long"),
    (lambda d: (d / "dir.toml").mkdir() or d / "dir.toml", "a directory"),
    (lambda d: Path("/dev/zero"), "character device"),
    (lambda d: str(d / "nul\0.toml"), "NUL"),
])
def test_unreadable_scene_file_is_a_scene_error(tmp_path, make, words):
    path = make(tmp_path)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    issue = info.value.issues[0]
    assert issue.file == os.fsdecode(path) and issue.path == ""
    assert words.lower() in issue.message.lower(), issue.message


def test_permission_denied_is_a_scene_error(tmp_path, monkeypatch):
    f = _write_scene(tmp_path / "s.toml")

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(f))

    monkeypatch.setattr(limits.os, "open", refuse)  # root reads anything: make the kernel refuse
    with pytest.raises(SceneError, match="permission denied"):
        load_scene(f)


def test_scene_file_fifo_never_blocks(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    r = _run_python(f"""
        from compare.scene import load_scene
        from compare.errors import SceneError
        try:
            load_scene({str(fifo)!r})
        except SceneError as e:
            print(e)
    """)
    assert r.returncode == 0, r.stderr
    assert f"{fifo}: a FIFO (named pipe), not a regular file" in r.stdout


def test_fifo_swapped_in_after_the_stat_is_not_read(tmp_path):
    """O_NONBLOCK and fstat: a FIFO that passes the first look (stat says regular) is still refused at once."""
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    r = _run_python(f"""
        import os, stat
        from compare import limits
        from compare.errors import InputFileError
        real = os.stat
        regular = real({str(ROOT / "README.md")!r})
        limits.os.stat = lambda p, *a, **k: regular if str(p) == {str(fifo)!r} else real(p, *a, **k)
        try:
            limits.read_regular_file({str(fifo)!r}, 1 << 20)
        except InputFileError as e:
            print(e.reason)
    """)
    assert r.returncode == 0, r.stderr
    assert "FIFO" in r.stdout


def test_oversized_scene_file_is_refused_unread(tmp_path):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(SCENE_FILE_MAX_BYTES + 1)  # sparse: nothing is written, nothing need be read
    with pytest.raises(SceneError, match="more than the 4.0 MiB a scene file may have"):
        read_scene_file(big)


def test_deeply_nested_toml_is_a_scene_error(tmp_path):
    f = tmp_path / "deep.toml"
    f.write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(SceneError, match="nesting too deep") as info:
        load_scene(f)
    assert info.value.issues[0].file == str(f)


def test_read_regular_file_reads_what_fits(tmp_path):
    f = tmp_path / "x.bin"
    f.write_bytes(b"abc" * 1000)
    assert limits.read_regular_file(f, 3000) == b"abc" * 1000
    with pytest.raises(InputFileError, match="more than"):
        limits.read_regular_file(f, 2999)
    (tmp_path / "empty").write_bytes(b"")
    assert limits.read_regular_file(tmp_path / "empty", 10) == b""


# ----------------------------------------------------------------------------- mesh files


@pytest.mark.parametrize("setup, file, words", [
    (lambda d: None, "missing.obj", "not found"),
    (lambda d: _loop(d, "loop.obj"), "loop.obj", "symbolic links"),
    (lambda d: None, "x" * 300 + ".obj", "too long"),
    (lambda d: (d / "x.obj").mkdir(), "x.obj", "a directory"),
    (lambda d: (d / "zero.obj").symlink_to("/dev/zero"), "zero.obj", "character device"),
    (lambda d: None, "nul\0.obj", "NUL"),
])
def test_unreadable_mesh_file_names_the_key(tmp_path, setup, file, words):
    setup(tmp_path)
    scene = _mesh_scene(tmp_path, file)
    with pytest.raises(SceneError) as info:
        load_scene(scene)
    issue = _issue(info, "objects[1].file")
    assert issue.file == str(scene)
    assert words.lower() in issue.message.lower(), issue.message


def test_mesh_permission_denied_names_the_key(tmp_path, monkeypatch):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = _mesh_scene(tmp_path, "m.obj")
    real_open = os.open

    def refuse(path, *args, **kwargs):
        if str(path).endswith("m.obj"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(limits.os, "open", refuse)
    with pytest.raises(SceneError) as info:
        load_scene(scene)
    assert "permission denied" in _issue(info, "objects[1].file").message


def test_mesh_fifo_never_blocks(tmp_path):
    os.mkfifo(tmp_path / "pipe.obj")
    scene = _mesh_scene(tmp_path, "pipe.obj")
    r = _run_python(f"""
        from compare.scene import load_scene
        from compare.errors import SceneError
        try:
            load_scene({str(scene)!r})
        except SceneError as e:
            print(e)
    """)
    assert r.returncode == 0, r.stderr
    assert f"{scene}: objects[1].file: mesh file 'pipe.obj': a FIFO" in r.stdout


def test_mesh_coordinate_beyond_float32_names_line_and_vertex(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1e39 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(SceneError) as info:
        load_scene(_mesh_scene(tmp_path, "m.obj"))
    message = _issue(info, "objects[1].file").message
    assert "line 2" in message and "vertex 2" in message and "1e+39" in message


def test_ply_coordinate_beyond_float32_names_the_vertex(tmp_path):
    (tmp_path / "m.ply").write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
                                    "property double z\nelement face 1\nproperty list uchar int vertex_indices\n"
                                    "end_header\n0 0 0\n1 0 0\n0 -2e20 0\n3 0 1 2\n")
    with pytest.raises(SceneError) as info:
        load_scene(_mesh_scene(tmp_path, "m.ply"))
    message = _issue(info, "objects[1].file").message
    assert "vertex 2" in message and "-2e+20" in message


def test_mesh_beyond_the_limit_in_world_space_names_the_file(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1e14 0 0\nv 0 1 0\nf 1 2 3\n")
    d = base_scene()
    d["objects"][1] = {"name": "floor", "shape": "mesh", "file": "m.obj", "material": "white",
                       "transform": {"scale": 100.0}}
    with pytest.raises(SceneError) as info:
        load_scene(_write_scene(tmp_path / "scene.toml", d))
    message = _issue(info, "objects[1].file").message
    assert "world space" in message and "1e+16" in message


def test_builtin_shape_beyond_the_limit_in_world_space_names_the_transform():
    from compare.scene import scene_from_dict

    d = base_scene()
    d["objects"][0]["transform"] = {"scale": 1e15, "translate": [1e15, 0.0, 0.0]}
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="far.toml")
    assert "world space" in _issue(info, "objects[0].transform").message


def test_binary_ply_is_read_from_the_bytes_read(tmp_path):
    from compare import geometry

    geometry.write_ply(tmp_path / "m.ply", geometry.sphere(8, 5))
    scene = load_scene(_mesh_scene(tmp_path, "m.ply"))
    assert scene.objects[1].mesh.face_count == 2 * 8 * 4


def test_mesh_file_digest_is_that_of_the_bytes_read(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    scene = load_scene(_mesh_scene(tmp_path, "m.obj"))
    import hashlib

    assert scene.objects[1].file_sha256 == hashlib.sha256((tmp_path / "m.obj").read_bytes()).hexdigest()


# ----------------------------------------------------------------------------- expanding arguments


def test_expand_scene_paths_lists_directories_sorted_and_reports_the_rest(tmp_path):
    d = tmp_path / "scenes"
    d.mkdir()
    for name in ("b.toml", "a.toml", ".#lock.toml", "notes.txt"):
        _write_scene(d / name)
    (d / "sub.toml").mkdir()
    os.mkfifo(d / "pipe.toml")
    empty = tmp_path / "empty"
    empty.mkdir()
    loop = _loop(tmp_path, "loop.toml")
    files, issues = expand_scene_paths([d, tmp_path / "missing.toml", "bad\0.toml", loop, empty, "/dev/zero"])
    assert files == [d / "a.toml", d / "b.toml"]
    by_file = {i.file: i.message for i in issues}
    assert "not found" in by_file[str(tmp_path / "missing.toml")]
    assert "NUL" in by_file["bad\0.toml"]
    assert "symbolic links" in by_file[str(loop)]
    assert "FIFO" in by_file[str(d / "pipe.toml")]
    assert "directory" in by_file[str(d / "sub.toml")]
    assert "no scene files" in by_file[str(empty)]
    assert "character device" in by_file["/dev/zero"]
    assert all(i.path == "" for i in issues)


def test_expand_scene_paths_lists_the_same_file_once(tmp_path):
    a = _write_scene(tmp_path / "a.toml")
    (tmp_path / "link.toml").symlink_to(a)
    files, issues = expand_scene_paths([a, tmp_path / "link.toml", tmp_path, str(a)])
    assert files == [a] and not issues
