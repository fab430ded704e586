"""Scene files: read as regular files with a size cap, parsed, validated.

And scene files from command-line arguments.
"""

from __future__ import annotations

import os
import stat
import tomllib
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from .. import limits
from ..errors import InputFileError, SceneError, SceneIssue
from .bounds import SCENE_FILE_MAX_BYTES
from .model import Scene
from .validate import scene_from_dict

if TYPE_CHECKING:
    from .gltf import GltfOptions


def read_scene_file(path: str | Path) -> dict:
    """Parse a TOML scene file; every problem becomes a :class:`SceneError` naming the file.

    The file must be a regular file of at most :data:`SCENE_FILE_MAX_BYTES`
    (:func:`compare.limits.read_regular_file`: a FIFO, a device, a directory,
    a symlink loop or a NUL in the path is refused, never opened or read
    without end), UTF-8, and TOML (a syntax error names its line).
    """
    try:
        data = limits.read_regular_file(path, SCENE_FILE_MAX_BYTES, what="a scene file")
    except InputFileError as e:
        raise SceneError.single(_path_text(path), "", e.reason) from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise SceneError.single(_path_text(path), "", f"not UTF-8 text (byte {e.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneError.single(_path_text(path), "", f"TOML syntax error: {e}") from None
    except RecursionError:
        raise SceneError.single(_path_text(path), "", "TOML syntax error: nesting too deep "
                                                      "(arrays or tables nested hundreds of levels)") from None


def _path_text(path: str | os.PathLike[str]) -> str:
    return os.fsdecode(path)


def load_scene(path: str | Path, *, gltf: GltfOptions | None = None) -> Scene:
    """Read and validate a scene file (see :func:`read_scene_file` for what a file must be).

    A ``.gltf`` or ``.glb`` file is read as glTF 2.0 (:func:`compare.scene.gltf.load_gltf`)
    with the options ``gltf`` (default: the defaults); a TOML file ignores them.
    """
    from .gltf import is_gltf, load_gltf

    if is_gltf(path):
        return load_gltf(path, gltf)
    data = read_scene_file(path)
    path = Path(_path_text(path))
    return scene_from_dict(data, source=path, base_dir=path.parent)


#: What a directory's scene files are named (TOML scenes, glTF 2.0 files).
SCENE_SUFFIXES = (".toml", ".gltf", ".glb")


def scene_files(directory: str | Path) -> list[Path]:
    """The TOML scene files of a directory, sorted by name (:func:`expand_scene_paths` takes glTF files too)."""
    return sorted(Path(directory).glob("*.toml"))


def expand_scene_paths(args: Iterable[str | os.PathLike[str]]) -> tuple[list[Path], list[SceneIssue]]:
    """Scene files from command-line arguments, and a :class:`SceneIssue` for each that is not one.

    A directory gives its ``*.toml``, ``*.gltf`` and ``*.glb`` files sorted by name (not its hidden
    ones: editors' lock files such as ``.#x.toml`` are dangling links), a
    regular file itself. A missing path, a NUL in the path, a symlink loop,
    a name too long, a FIFO, a device, an unreadable or empty directory becomes
    an issue (``path`` empty, ``file`` the argument) instead of an exception;
    the same file given twice (by another name, a link, or in a directory
    also given) is listed once, where it first appears.

    Parameters
    ----------
    args : iterable of str or path-like
        What the user gave; nothing is read but directory listings.

    Returns
    -------
    files : list of Path
        Regular files, in the order given.
    issues : list of SceneIssue
        One per argument (or directory entry) that cannot be a scene file.
    """
    files: list[Path] = []
    issues: list[SceneIssue] = []
    seen: set[tuple[int, int]] = set()

    def add(path: str, st: os.stat_result) -> None:
        if (st.st_dev, st.st_ino) in seen:
            return
        seen.add((st.st_dev, st.st_ino))
        if stat.S_ISREG(st.st_mode):
            files.append(Path(path))
        else:
            issues.append(SceneIssue(path, "", f"{limits.file_kind(st.st_mode)}, not a regular file"))

    for arg in args:
        text = _path_text(arg)
        st = _stat_or_issue(text, issues)
        if st is not None and stat.S_ISDIR(st.st_mode):
            for entry in _directory_scene_files(text, issues):
                est = _stat_or_issue(entry, issues)
                if est is not None:
                    add(entry, est)  # a directory named x.toml is not a scene file either
        elif st is not None:
            add(text, st)
    return files, issues


def _stat_or_issue(path: str, issues: list[SceneIssue]) -> os.stat_result | None:
    """``os.stat(path)``, or None and an issue saying why not."""
    if "\0" in path:
        issues.append(SceneIssue(path, "", "the path contains a NUL character"))
        return None
    try:
        return os.stat(path)
    except (OSError, ValueError) as e:
        issues.append(SceneIssue(path, "", limits.describe_os_error(e)))
        return None


def _directory_scene_files(directory: str, issues: list[SceneIssue]) -> list[str]:
    """The paths of the directory's non-hidden ``*.toml`` entries, sorted; an issue if none or unreadable."""
    try:
        with os.scandir(directory) as it:
            names = sorted(e.name for e in it if e.name.lower().endswith(SCENE_SUFFIXES) and not e.name.startswith("."))
    except OSError as e:
        issues.append(SceneIssue(directory, "", f"cannot list the directory: {limits.describe_os_error(e)}"))
        return []
    if not names:
        issues.append(SceneIssue(directory, "", "no scene files (*.toml, *.gltf, *.glb) in this directory"))
    return [os.path.join(directory, n) for n in names]
