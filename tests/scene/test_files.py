"""Scene files (compare.scene.files): read, parsed and listed; every hostile path or file is a SceneIssue.

Every one names the file (and the key path); nothing hangs or crashes.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from compare import limits
from compare.errors import InputFileError, SceneError
from compare.scene import SCENE_FILE_MAX_BYTES, expand_scene_paths, load_scene, read_scene_file, scene_files

from .helpers import ROOT, run_python, symlink_loop, write_scene


# ----------------------------------------------------------------------------- the scene file itself


def test_bundled_scenes_all_validate():
    files = scene_files(ROOT / "scenes")
    assert files, "scenes/ has no scene files"
    for f in files:
        load_scene(f)  # raises SceneError with every problem if one is invalid


def test_toml_syntax_error_names_line(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text('name = "x"\n[camera\norigin = [0, 0, 1]\n')
    with pytest.raises(SceneError) as info:
        load_scene(f)
    assert str(f) in str(info.value)
    assert "line 2" in str(info.value)


def test_missing_scene_file_is_a_scene_error(tmp_path):
    with pytest.raises(SceneError, match="not found"):
        load_scene(tmp_path / "nope.toml")


@pytest.mark.parametrize("make, words", [
    (lambda d: d / "missing.toml", "not found"),
    (lambda d: symlink_loop(d, "loop.toml"), "symbolic links"),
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
    f = write_scene(tmp_path / "s.toml")

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied", str(f))

    monkeypatch.setattr(limits.os, "open", refuse)  # root reads anything: make the kernel refuse
    with pytest.raises(SceneError, match="permission denied"):
        load_scene(f)


def test_scene_file_fifo_never_blocks(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    r = run_python(f"""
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
    r = run_python(f"""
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


# ----------------------------------------------------------------------------- expanding arguments


def test_expand_scene_paths_lists_directories_sorted_and_reports_the_rest(tmp_path):
    d = tmp_path / "scenes"
    d.mkdir()
    for name in ("b.toml", "a.toml", ".#lock.toml", "notes.txt"):
        write_scene(d / name)
    (d / "sub.toml").mkdir()
    os.mkfifo(d / "pipe.toml")
    empty = tmp_path / "empty"
    empty.mkdir()
    loop = symlink_loop(tmp_path, "loop.toml")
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
    a = write_scene(tmp_path / "a.toml")
    (tmp_path / "link.toml").symlink_to(a)
    files, issues = expand_scene_paths([a, tmp_path / "link.toml", tmp_path, str(a)])
    assert files == [a] and not issues
