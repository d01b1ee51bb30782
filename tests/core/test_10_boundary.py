"""The one-way rule: raytree_core never imports bpy, mathutils or the add-on."""

import ast
import pathlib

CORE = pathlib.Path(__file__).resolve().parents[2] / "raytree_core"
FORBIDDEN = {"bpy", "mathutils", "addon", "bmesh", "gpu"}


def test_01_core_imports_only_numpy_and_the_standard_library():
    offenders = []
    files = sorted(CORE.rglob("*.py"))
    assert files
    for path in files:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module or ""]
            for name in names:
                if name.split(".")[0] in FORBIDDEN:
                    offenders.append(f"{path.name}:{node.lineno}: {name}")
    assert not offenders, offenders
