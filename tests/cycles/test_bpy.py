"""The Cycles checks (cycles_checks.py) in the bpy 5.0 module, and the report's measures."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.blender

NAMES = [
    "check_emissive_cornell_box_lights_like_cycles",
    "check_point_lamp_on_a_diffuse_plane",
    "check_spot_cone_edge_on_the_same_pixels",
    "check_user_render_settings_are_restored",
    "check_textured_plane_under_a_point_lamp",
    "check_principled_highlight_on_a_sphere",
    "check_done_when_scene_within_two_percent",
]


@pytest.mark.parametrize("name", NAMES)
def test_check(cycles_checks, name):
    assert name in cycles_checks.CHECKS
    cycles_checks.CHECKS[name]()


def test_every_check_is_run_here(cycles_checks):
    assert sorted(cycles_checks.CHECKS) == sorted(NAMES)
