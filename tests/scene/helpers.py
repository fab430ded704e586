"""A small valid scene as a dict for tests to mutate, and the checks the scene tests share."""

from __future__ import annotations

import copy
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import pytest
import tomli_w

from compare.errors import SceneError
from compare.scene import scene_from_dict

ROOT = Path(__file__).resolve().parents[2]


def base_scene() -> dict:
    return copy.deepcopy({
        "name": "base",
        "description": "a sphere on a floor under a point light",
        "camera": {"origin": [0.0, 1.0, 6.0], "target": [0.0, 0.5, 0.0], "up": [0.0, 1.0, 0.0],
                   "fov": 40.0, "fov_axis": "x", "resolution": [32, 24]},
        "materials": {
            "white": {"model": "blinn-phong", "k_diffuse": 0.8, "color_diffuse": [1.0, 1.0, 1.0]},
            "shiny": {"model": "phong", "k_diffuse": 0.5, "color_diffuse": [0.9, 0.2, 0.2],
                      "k_specular": 0.4, "color_specular": [1.0, 1.0, 1.0], "exponent": 32.0},
        },
        "objects": [
            {"name": "ball", "shape": "sphere", "material": "shiny", "segments": 16, "rings": 8,
             "transform": {"translate": [0.0, 1.0, 0.0], "scale": 0.5}},
            {"name": "floor", "shape": "rectangle", "material": "white",
             "transform": {"rotate": [{"axis": [1.0, 0.0, 0.0], "angle": -90.0}], "scale": 3.0}},
        ],
        "lights": [
            {"type": "point", "position": [1.0, 4.0, 2.0], "intensity": [20.0, 20.0, 20.0]},
            {"type": "ambient", "radiance": 0.05},
        ],
        "render": {"spp": 16, "passes": 2},
    })


#: As the value of :func:`set_path`: remove the key.
DELETE = object()


def set_path(d: dict, path: str, value: Any) -> None:
    """Set d[path] where path is like 'objects[0].transform.scale'; value=DELETE removes the key."""
    parts: list[str | int] = []
    for token in path.replace("]", "").split("."):
        name, *indices = token.split("[")
        parts.append(name)
        parts.extend(int(i) for i in indices)
    target: Any = d
    for p in parts[:-1]:
        target = target[p]
    if value is DELETE:
        del target[parts[-1]]
    else:
        target[parts[-1]] = value


def malformed_ids(rows: list[tuple]) -> list[str]:
    """Test ids of rows (key path, value, ...) of a malformed-scene table."""
    return [f"{r[0]}={'<deleted>' if r[1] is DELETE else repr(r[1])}"[:60] for r in rows]


def assert_rejected(path: str, value: Any, where: str, words: str) -> None:
    """The base scene with ``value`` at ``path`` is refused with an issue at ``where`` whose message has ``words``."""
    d = base_scene()
    set_path(d, path, value)
    with pytest.raises(SceneError) as info:
        scene_from_dict(d, source="bad.toml")
    text = str(info.value)
    matching = [i for i in info.value.issues if i.path == where]
    assert matching, f"no issue at {where!r}; got:\n{text}"
    assert any(words.lower() in i.message.lower() for i in matching), text
    assert all(i.file == "bad.toml" for i in info.value.issues)


def issue_at(info: pytest.ExceptionInfo[SceneError], path: str):
    """The first issue of the SceneError at key path ``path`` (the test fails if there is none)."""
    found = [i for i in info.value.issues if i.path == path]
    assert found, f"no issue at {path!r}: {info.value}"
    return found[0]


def write_scene(path: Path, d: dict | None = None) -> Path:
    """Write ``d`` (default: the base scene) as a TOML scene file at ``path``."""
    path.write_bytes(tomli_w.dumps(d if d is not None else base_scene()).encode())
    return path


def mesh_scene(tmp_path: Path, file: str, index: int = 1) -> Path:
    """A scene file in ``tmp_path`` whose object ``index`` is a mesh read from ``file`` (relative to the scene)."""
    d = base_scene()
    d["objects"][index] = {"name": d["objects"][index]["name"], "shape": "mesh", "file": file, "material": "white"}
    return write_scene(tmp_path / "scene.toml", d)


def symlink_loop(tmp_path: Path, name: str) -> Path:
    """``tmp_path/name``, a symbolic link in a loop of two."""
    a, b = tmp_path / f"a-{name}", tmp_path / name
    a.symlink_to(b)
    b.symlink_to(a)
    return b


def run_python(code: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run ``code`` in a fresh interpreter (anything that could block forever is tested this way)."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=timeout, cwd=ROOT)
