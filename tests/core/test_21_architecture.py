"""The shape of the code that docs/algorithms.md describes: the core in families with no import
cycle, and functions short enough to read. These hold the architecture as the code changes."""

from __future__ import annotations

import ast
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
CORE = REPO / "raytree_core"
FAMILIES = ("geometry", "accel", "shading", "algorithms", "analysis", "io")
MAX_FUNCTION_LINES = 60


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: pathlib.Path, modules: set[str]) -> set[str]:
    """The core modules ``path`` imports, at the top or inside functions (both run), leaving
    out ``if TYPE_CHECKING:`` blocks (they never run)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            node.body = [ast.Pass()]
    me = _module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = package.split(".")
            if node.level:
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            found.update(t for t in [target] + [f"{target}.{a.name}" for a in node.names])
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
    # A submodule importing its own package's __init__ is how packages work, not a cycle.
    return {m for m in found & modules if m != me and not me.startswith(m + ".")}


def test_01_core_is_in_the_families_of_the_map():
    folders = sorted(p.name for p in CORE.iterdir() if (p / "__init__.py").exists())
    assert folders == sorted(FAMILIES)
    table = (REPO / "docs" / "algorithms.md").read_text(encoding="utf-8")
    for family in FAMILIES:
        for module in (CORE / family).glob("*.py"):
            if module.name != "__init__.py":
                assert f"`{module.name}`" in table, f"{family}/{module.name} is not in the map"


def test_02_no_import_cycle_in_the_core():
    paths = list(CORE.rglob("*.py"))
    modules = {_module_name(p) for p in paths}
    graph = {_module_name(p): _imports(p, modules) for p in paths}
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(m, path):
        state[m] = 1
        for d in graph[m]:
            if state.get(d) == 1:
                pytest.fail("import cycle: " + " -> ".join(path[path.index(d) :] + [d]))
            if d not in state:
                visit(d, path + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


@pytest.mark.parametrize("folder", ["raytree_core", "addon"])
def test_03_no_function_longer_than_a_screen(folder):
    long = []
    for path in sorted((REPO / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{path.relative_to(REPO)}:{node.lineno} {node.name} ({n} lines)")
    assert not long, "; ".join(long)
