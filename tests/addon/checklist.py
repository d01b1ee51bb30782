"""The names of the checks in checks.py, read without importing it (it imports bpy), so that
pytest collects both lanes' tests even where the bpy module is not installed."""

from __future__ import annotations

import ast
import os

HERE = os.path.dirname(os.path.abspath(__file__))


def check_names():
    with open(os.path.join(HERE, "checks.py"), encoding="utf-8") as fh:
        tree = ast.parse(fh.read())
    return sorted(
        node.name
        for node in tree.body
        if isinstance(node, ast.FunctionDef) and node.name.startswith("check_")
    )
