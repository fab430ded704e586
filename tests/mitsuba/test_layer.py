"""The Mitsuba layer sits below both renderers: it imports neither of them, nor what is built on them."""

from __future__ import annotations

import ast
from pathlib import Path

import compare

PACKAGE = Path(compare.__file__).resolve().parent

#: What compare.mitsuba may import from lightgap (besides itself).
ALLOWED = ("compare.scene", "compare.geometry", "compare.errors", "compare.lobes")


def _imports(path: Path, module: str) -> set[str]:
    """Every lightgap module ``path`` imports (anywhere in it, functions included), as absolute names."""
    package = module.rsplit(".", 1)[0] if path.name != "__init__.py" else module
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "compare")
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            if name.split(".")[0] != "compare":
                continue
            # `from .. import x` names a module or an attribute: count the submodule when there is one
            for a in node.names:
                sub = f"{name}.{a.name}"
                out.add(sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists()
                        or (PACKAGE.parent / sub.replace(".", "/")).is_dir() else name)
    return out


def _allowed(name: str) -> bool:
    return (name == "compare" or name.startswith("compare.mitsuba")
            or any(name == a or name.startswith(a + ".") for a in ALLOWED))


def test_the_mitsuba_layer_imports_no_renderer_and_nothing_above():
    files = sorted((PACKAGE / "mitsuba").glob("*.py"))
    assert {f.name for f in files} >= {"__init__.py", "variants.py", "mapping.py", "bsdf.py", "meshes.py", "bridge.py"}
    bad = {}
    for f in files:
        module = "compare.mitsuba" + ("" if f.name == "__init__.py" else "." + f.stem)
        wrong = sorted(n for n in _imports(f, module) if not _allowed(n))
        if wrong:
            bad[f.name] = wrong
    assert not bad, f"compare.mitsuba imports what lies above it: {bad}"


def test_lobes_is_pure_numpy():
    """compare.lobes: NumPy and the geometry helpers only (scene validation imports it)."""
    assert _imports(PACKAGE / "lobes.py", "compare.lobes") <= {"compare.geometry"}
    text = (PACKAGE / "lobes.py").read_text()
    assert "mitsuba" not in text and "drjit" not in text


def test_the_check_sees_a_forbidden_import(tmp_path):
    f = tmp_path / "x.py"
    f.write_text("from ..reference import render\nfrom .. import local\nimport compare.metrics\nfrom . import bsdf\n")
    got = _imports(f, "compare.mitsuba.x")
    assert {"compare.reference.render", "compare.local", "compare.metrics", "compare.mitsuba.bsdf"} <= got
    assert not _allowed("compare.reference.render") and not _allowed("compare.local")
