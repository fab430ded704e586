"""The house's rules (docs/design.md §7): which room may import which, no cycles, short modules and functions.

The import graph is read from the source (every ``import`` and ``from … import``, at module level or in a
function; ``if TYPE_CHECKING:`` blocks aside, they never run), so the rules hold for what the code says,
whether or not a test happens to execute an import.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "compare"

#: Longest module (lines) and function (lines of body, docstring aside) without a stated reason.
MODULE_LINES, FUNCTION_LINES = 650, 80
#: A function longer than FUNCTION_LINES says why in a comment starting with this.
LONG_REASON = "# long:"


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(path: Path) -> set[str]:
    """The compare.* modules ``path`` imports (relative imports resolved; TYPE_CHECKING blocks left out)."""
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names if a.name.split(".")[0] == "compare")
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")[: len(package.split(".")) - (child.level - 1)]
                    target = ".".join(base + ([child.module] if child.module else []))
                else:
                    target = child.module or ""
                if target.split(".")[0] == "compare":
                    found.add(target)
                    # "from . import x" / "from .pkg import sub" may name submodules
                    for alias in child.names:
                        candidate = f"{target}.{alias.name}"
                        if _exists(candidate):
                            found.add(candidate)
            visit(child)

    visit(ast.parse(path.read_text(encoding="utf-8")))
    found.discard(module)
    return found


def _exists(module: str) -> bool:
    rel = Path(*module.split("."))
    return (PACKAGE.parent / rel).with_suffix(".py").is_file() or (PACKAGE.parent / rel / "__init__.py").is_file()


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}
GRAPH = {name: _imports(path) for name, path in MODULES.items()}


def _in(module: str, *rooms: str) -> bool:
    return any(module == r or module.startswith(r + ".") for r in rooms)


def _violations(room: str, forbidden: tuple[str, ...]) -> list[str]:
    return [f"{m} imports {t}" for m, targets in GRAPH.items() if _in(m, room)
            for t in sorted(targets) if _in(t, *forbidden)]


RENDERERS = ("compare.local", "compare.reference", "compare.radiosity", "compare.whitted", "compare.probes")
ABOVE = ("compare.pipeline", "compare.batch", "compare.report", "compare.comparison", "compare.backends",
         "compare.presets", "compare.cli")


def test_the_mitsuba_layer_imports_no_renderer_metric_pipeline_batch_or_report():
    assert _violations("compare.mitsuba", RENDERERS + ("compare.metrics",) + ABOVE) == []


def test_the_metrics_import_no_renderer_and_nothing_above_them():
    assert _violations("compare.metrics", RENDERERS + ("compare.mitsuba",) + ABOVE) == []


def test_the_renderers_import_nothing_above_them():
    assert _violations("compare.local", ("compare.reference", "compare.radiosity", "compare.whitted", "compare.probes",
                                         "compare.metrics") + ABOVE) == []
    assert _violations("compare.reference", ("compare.local", "compare.radiosity", "compare.metrics") + ABOVE) == []
    # radiosity stands on the local renderer's helpers (cameras, lights, ray casting), never on the reference
    assert _violations("compare.radiosity", ("compare.reference", "compare.metrics") + ABOVE) == []
    # Whitted ray tracing is the local renderer carried further (its BVH, shader and samples), never the reference
    assert _violations("compare.whitted", ("compare.reference", "compare.radiosity", "compare.metrics") + ABOVE) == []
    # reflection probes are the local renderer's frames and cube maps, with Whitted's specular vertex
    assert _violations("compare.probes", ("compare.reference", "compare.radiosity", "compare.metrics") + ABOVE) == []
    assert _violations("compare.whitted", ("compare.probes",)) == []


#: Who may drive the radiosity renderer: the renderers a comparison drives, and the comparison itself.
RADIOSITY_USERS = ("compare.radiosity", "compare.backends", "compare.pipeline", "compare.comparison")


def test_only_the_comparison_drives_the_radiosity_renderer():
    bad = [f"{m} imports {t}" for m, targets in GRAPH.items() if not _in(m, *RADIOSITY_USERS)
           for t in sorted(targets) if _in(t, "compare.radiosity")]
    assert bad == []


def test_the_scene_imports_no_renderer_and_nothing_above_it():
    assert _violations("compare.scene", RENDERERS + ("compare.mitsuba", "compare.metrics") + ABOVE) == []


#: What the report may import besides itself: result types, vocabularies, display helpers, atomic writes.
REPORT_MAY_IMPORT = ("compare.rows", "compare.comparison.result", "compare.comparison.layers",
                     "compare.metrics.registry", "compare.metrics.components", "compare.metrics.display",
                     "compare.metrics.colourmaps", "compare.text", "compare.jsonable", "compare.exr", "compare.atomic",
                     "compare.report")


def test_the_report_imports_only_result_types_and_vocabularies():
    bad = [f"{m} imports {t}" for m, targets in GRAPH.items() if _in(m, "compare.report")
           for t in sorted(targets) if not _in(t, *REPORT_MAY_IMPORT) and t not in ("compare", "compare.metrics")]
    assert bad == []


def test_there_are_no_import_cycles_between_modules():
    """Depth-first search for a back edge; a package's __init__ re-exporting its own modules is no cycle."""
    state: dict[str, int] = {}
    cycles: list[list[str]] = []

    def edges(m: str) -> list[str]:
        # an __init__ importing its own submodules (re-exports) does not count as the package depending on them
        return sorted(t for t in GRAPH.get(m, ()) if t in GRAPH and not (MODULES[m].name == "__init__.py"
                                                                        and t.startswith(m + ".")))

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in edges(m):
            if state.get(t) == 1:
                cycles.append(path[path.index(t):] + [t] if t in path else [m, t])
            elif t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m, [m])
    assert cycles == []


@pytest.mark.parametrize("name", sorted(MODULES))
def test_every_module_says_what_it_is_for_and_is_short(name):
    path = MODULES[name]
    text = path.read_text(encoding="utf-8")
    doc = ast.get_docstring(ast.parse(text))
    assert doc and doc.splitlines()[0].strip(), f"{path} opens with no line saying what it is for"
    lines = text.count("\n")
    assert lines <= MODULE_LINES, f"{path}: {lines} lines (at most about {MODULE_LINES})"


def _long_functions() -> list[str]:
    out = []
    for path in MODULES.values():
        source = path.read_text(encoding="utf-8")
        lines = source.splitlines()
        for node in ast.walk(ast.parse(source)):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            body = node.body
            first = body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                start = body[1].lineno if len(body) > 1 else first.end_lineno
            else:
                start = first.lineno
            length = node.end_lineno - start + 1
            text = "\n".join(lines[node.lineno - 1:node.end_lineno])
            if length > FUNCTION_LINES and LONG_REASON not in text:
                out.append(f"{path.relative_to(PACKAGE.parent)}:{node.lineno} {node.name}: {length} lines")
    return out


def test_no_function_is_longer_than_80_lines_without_saying_why():
    assert _long_functions() == []
