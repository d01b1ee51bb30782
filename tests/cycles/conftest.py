"""Fixtures of the Cycles tests: the bpy 5.0 module with RayTree and its Cycles comparison
registered (by whoever comes first), and Debian's ``blender`` for the 3.4 lane."""

from __future__ import annotations

import os
import shutil
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
for path in (REPO, HERE):
    if path not in sys.path:
        sys.path.insert(0, path)


# Module scope, and only what is not registered yet: tests/addon's session fixture registers
# the add-on itself and must find it unregistered if these tests ran first.
@pytest.fixture(scope="module")
def cycles_bpy():
    bpy = pytest.importorskip("bpy", reason="the bpy module (Blender 5.0) is not installed")
    import addon
    from addon import cycles_compare

    own_addon = not hasattr(bpy.types.Scene, "raytree")
    if own_addon:
        addon.register()
    own_operator = not hasattr(bpy.types, "RAYTREE_OT_compare_cycles")
    if own_operator:
        cycles_compare.register()
    yield bpy
    if own_operator:
        cycles_compare.unregister()
    if own_addon:
        addon.unregister()


@pytest.fixture
def cycles_checks(cycles_bpy):
    import cycles_checks

    cycles_checks.reset()
    return cycles_checks


@pytest.fixture(scope="session")
def blender_exe():
    exe = shutil.which("blender")
    if exe is None:
        pytest.skip("Debian's blender (3.4) is not installed (apt-get install blender)")
    return exe
