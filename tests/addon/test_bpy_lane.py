"""Every check of checks.py in Blender 5.0, the bpy module imported by pytest."""

from __future__ import annotations

import pytest
from checklist import check_names


@pytest.mark.blender
@pytest.mark.parametrize("name", check_names())
def test_check(blender, name, tmp_path):
    import checks  # imports bpy: only once the fixture found it

    fn = checks.CHECKS[name]
    try:
        fn(str(tmp_path)) if checks.needs_tmp(fn) else fn()
    except checks.Skip as exc:
        pytest.skip(str(exc))
