"""Fixtures of the add-on tests: the bpy 5.0 module in-process, reset to an empty factory scene
before each test; the path of Debian's ``blender`` for the 3.4 lane."""

from __future__ import annotations

import os
import shutil
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))
# scripts/ too: the packaging tests read build_addon_zip.py's own names.
for path in (REPO, HERE, os.path.join(REPO, "scripts")):
    if path not in sys.path:
        sys.path.insert(0, path)


@pytest.fixture(scope="session")
def bpy_registered():
    bpy = pytest.importorskip("bpy", reason="the bpy module (Blender 5.0) is not installed")
    import addon

    addon.register()
    yield bpy
    addon.unregister()


@pytest.fixture
def blender(bpy_registered):
    """bpy with RayTree registered and an empty factory scene."""
    import checks

    checks.reset()
    return bpy_registered


@pytest.fixture(scope="session")
def blender_cli():
    exe = shutil.which("blender")
    if exe is None:
        pytest.skip("Debian's blender (3.4) is not installed (apt-get install blender)")
    return exe
