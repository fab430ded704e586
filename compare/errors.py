"""Exceptions raised by the library.

The library raises; the command line (:mod:`compare.cli`, and the batch runner
:mod:`compare.batch` for ``lightgap run``) turns these into messages and exit
codes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class SceneIssue:
    """One problem found in a scene file.

    Attributes
    ----------
    file : str
        The scene file (or ``"<scene>"`` for a scene built from a dict).
    path : str
        Key path inside the file, e.g. ``objects[2].transform.scale``; empty for
        problems with the file as a whole (syntax errors, unreadable file).
    message : str
        What was found and what was expected.
    """

    file: str
    path: str
    message: str

    def __str__(self) -> str:
        if self.path:
            return f"{self.file}: {self.path}: {self.message}"
        return f"{self.file}: {self.message}"


class SceneError(ValueError):
    """A scene file is invalid; carries every problem found, not just the first.

    ``str(error)`` is one line per problem: ``FILE: key.path: message``.
    """

    def __init__(self, issues: list[SceneIssue] | SceneIssue) -> None:
        if isinstance(issues, SceneIssue):
            issues = [issues]
        if not issues:
            raise ValueError("SceneError needs at least one issue")
        self.issues: tuple[SceneIssue, ...] = tuple(issues)
        super().__init__("\n".join(str(i) for i in self.issues))

    @property
    def file(self) -> str:
        return self.issues[0].file

    @property
    def paths(self) -> tuple[str, ...]:
        return tuple(i.path for i in self.issues)

    @classmethod
    def single(cls, file: str | Path, path: str, message: str) -> SceneError:
        return cls([SceneIssue(str(file), path, message)])


class MeshError(ValueError):
    """A mesh file could not be read or holds invalid geometry."""


class InputFileError(ValueError):
    """A file given as input cannot be read as one: missing, not a regular file, too large, ...

    Attributes
    ----------
    path : str
        The path as it was given.
    reason : str
        What is wrong with it, without the path (``"a FIFO (named pipe), not a
        regular file"``); ``str(error)`` is ``"PATH: reason"``.
    """

    def __init__(self, path: str | os.PathLike[str], reason: str) -> None:
        self.path = path if isinstance(path, str) else str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class ConfigError(ValueError):
    """A setting from the environment (such as ``LIGHTGAP_MEMORY_LIMIT``) is malformed.

    The message names the variable, the value found and what is valid.
    """


class VariantError(RuntimeError):
    """A requested Mitsuba variant is unknown or does not work on this machine."""


class PipelineError(RuntimeError):
    """A scene could not be rendered or measured; the message says which step failed and why."""
