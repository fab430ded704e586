"""Atomic writes: every file the project writes appears whole or not at all, and a killed writer's leftovers are
recognisable (and removable by their owner).

Every file this project writes goes through :func:`atomic_file`: the data is
written to a hidden temporary name in the target's directory, flushed and
fsynced, then renamed over the target with :func:`os.replace`, so a reader (or
a process killed half-way) sees either the old file or the new one, never a
partial one.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

#: Suffix of every temporary file :func:`atomic_file` creates (``.NAME.<random>.tmp``).
TMP_SUFFIX = ".tmp"


@contextlib.contextmanager
def atomic_file(path: str | Path, mode: str = "wb", *, durable: bool = True) -> Iterator:
    """Open a temporary file next to ``path``; on success it replaces ``path`` atomically.

    Parameters
    ----------
    path : str or Path
        The final file. Its directory is created if missing.
    mode : str
        ``"wb"`` or ``"w"`` (text, UTF-8).
    durable : bool
        fsync the file (and its directory) so that it survives a power loss
        too. Without it the replacement is still atomic for every process
        (a killed writer leaves the old file); the report's derived files,
        rebuilt from the results whenever they are missing, skip it.

    Yields
    ------
    file object
        Write to it; when the ``with`` block ends without an exception the
        data is flushed, fsynced and renamed over ``path`` (and the directory
        fsynced). On an exception (KeyboardInterrupt included) the temporary
        file is removed and ``path`` is left as it was.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w', got {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TMP_SUFFIX, dir=path.parent)
    ok = False
    try:
        # mkstemp creates the file 0600; give it the permissions an ordinary open() would (0666 less umask)
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)
        with (os.fdopen(fd, "wb") if mode == "wb" else os.fdopen(fd, "w", encoding="utf-8", newline="")) as f:
            yield f
            f.flush()
            if durable:
                os.fsync(f.fileno())
        os.replace(tmp, path)
        ok = True
        if durable:
            _fsync_dir(path.parent)
    finally:
        if not ok:
            with contextlib.suppress(OSError):
                os.unlink(tmp)


def _fsync_dir(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_bytes_atomic(path: str | Path, data: bytes, *, durable: bool = True) -> None:
    """Write ``data`` to ``path`` through :func:`atomic_file`."""
    with atomic_file(path, "wb", durable=durable) as f:
        f.write(data)


def write_text_atomic(path: str | Path, text: str, *, durable: bool = True) -> None:
    """Write UTF-8 ``text`` to ``path`` through :func:`atomic_file`."""
    write_bytes_atomic(path, text.encode("utf-8"), durable=durable)


#: The name :func:`atomic_file` gives its temporary file: ``.`` + the target's name + ``.`` + mkstemp's
#: 8 random characters + ``.tmp``.
TMP_PATTERN = re.compile(r"^\.(?P<target>.+)\.[A-Za-z0-9_]{8}" + re.escape(TMP_SUFFIX) + "$")


def remove_stale_temporaries(folders: Iterable[str | Path], *, targets: tuple[str, ...] | None = None) -> list[Path]:
    """Delete the temporary files :func:`atomic_file` left behind (a process killed mid-write).

    Parameters
    ----------
    folders : iterable of path
        The folders to clean, each on its own (not their subfolders): only
        the caller knows which folders are its own, and other programs'
        files must survive.
    targets : tuple of str, optional
        Suffixes of the target names the caller writes (e.g. ``(".exr",
        ".json")``): a temporary of any other target is left alone.

    Returns
    -------
    list of Path
        The removed files: regular files named ``.NAME.<8 random>.tmp``.
    """
    removed = []
    for folder in folders:
        try:
            candidates = list(Path(folder).iterdir())
        except OSError:
            continue
        for p in candidates:
            m = TMP_PATTERN.match(p.name)
            if m is None or (targets is not None and not m.group("target").endswith(targets)):
                continue
            with contextlib.suppress(OSError):
                if p.is_file() and not p.is_symlink():
                    p.unlink()
                    removed.append(p)
    return removed
