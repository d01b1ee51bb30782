"""The exporter's arithmetic (addon/mapping.py) without Blender: plain pytest, no bpy.

Expected values come from Blender's and Cycles' definitions worked by hand (docs/addon.md and
/work/shared/notes' light units), from limits and from round trips, not from the code's output.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from addon import mapping as mp

unit_interval = st.floats(0.0, 1.0)


def test_mapping_imports_no_blender_module():
    code = "import sys, addon.mapping; print(sorted({'bpy', 'mathutils'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---------------------------------------------------------------- materials


def test_glass_like_dielectric_reflects_four_percent_in_both_conventions():
    # ((1.5 - 1) / (1.5 + 1))^2 = 0.04, and Blender 4's Specular IOR Level 0.5 keeps it (x 2 x 0.5);
    # Blender 3.x's Specular 0.5 is 0.08 x 0.5 = 0.04 too: the two conventions meet there.
    new = mp.principled_to_paper((1, 1, 1), roughness=0.0, ior=1.5, specular=0.5)
    old = mp.principled_to_paper(
        (1, 1, 1), roughness=0.0, ior=1.5, specular=0.5, specular_is_ior_level=False
    )
    assert new["ks"] == pytest.approx(0.04)
    assert old["ks"] == pytest.approx(0.04)
    assert new["kd"] == new["ka"] == 1.0 and new["kt"] == 0.0 and new["ior"] == 1.0


def test_roughness_sets_the_phong_exponent_of_ggx_alpha():
    # n = 2 / alpha^2 - 2 with alpha = roughness^2: roughness 0.5 -> alpha 1/4 -> n = 30;
    # roughness 1 -> n = 0, below the range: 1; roughness 0 -> unbounded, the range's top.
    assert mp.principled_to_paper((1, 1, 1), roughness=0.5)["shininess"] == pytest.approx(30.0)
    assert mp.principled_to_paper((1, 1, 1), roughness=1.0)["shininess"] == mp.SHININESS_RANGE[0]
    assert mp.principled_to_paper((1, 1, 1), roughness=0.0)["shininess"] == mp.SHININESS_RANGE[1]
    # a fully rough surface is no mirror
    assert mp.principled_to_paper((1, 1, 1), roughness=1.0)["ks"] == 0.0


def test_metal_mirrors_its_colour_and_diffuses_nothing():
    # Rec. 709 weights sum to 1: a grey metal reflects its grey.
    m = mp.principled_to_paper((0.6, 0.6, 0.6), metallic=1.0, roughness=0.25)
    assert m["kd"] == 0.0 and m["ka"] == 0.0
    assert m["ks"] == pytest.approx(0.6 * 0.75)
    green = mp.principled_to_paper((0, 1, 0), metallic=1.0, roughness=0.0)
    assert green["ks"] == pytest.approx(0.7152)


def test_alpha_and_transmission_let_light_through():
    clear = mp.principled_to_paper((1, 0, 0), alpha=0.0)
    assert clear["kt"] == 1.0 and clear["kd"] == 0.0 and clear["ks"] == 0.0
    assert clear["ior"] == 1.0  # alpha passes light unbent
    glass = mp.principled_to_paper((1, 1, 1), transmission=1.0, ior=1.45)
    assert glass["kt"] == 1.0 and glass["kd"] == 0.0 and glass["ior"] == pytest.approx(1.45)


def test_out_of_range_inputs_are_clamped():
    m = mp.principled_to_paper((-1, 2, 0.5), metallic=3, roughness=-1, alpha=2, ior=-1)
    assert m["color"] == [0.0, 2.0, 0.5]  # negative light clipped, HDR colour kept
    assert m["kd"] == 0.0  # metallic 3 is 1
    assert m["shininess"] == mp.SHININESS_RANGE[1]  # roughness -1 is 0
    assert m["ior"] == 1.0


@given(unit_interval, unit_interval, unit_interval, unit_interval, st.floats(1.0, 3.0))
def test_diffuse_and_transmitted_shares_leave_out_only_the_metal(m, r, t, a, ior):
    # kd = a(1-m)(1-t) and kt = (1-a) + a(1-m)t sum to 1 - a m: what a metal mirrors instead.
    e = mp.principled_to_paper((0.5, 0.5, 0.5), m, r, t, ior, 0.5, a)
    assert e["kd"] + e["kt"] == pytest.approx(1.0 - a * m, abs=1e-12)
    assert 0.0 <= e["ks"] <= 1.0
    assert mp.SHININESS_RANGE[0] <= e["shininess"] <= mp.SHININESS_RANGE[1]


def test_mix_and_add_shader_shares():
    assert mp.mix_weights("ShaderNodeMixShader", 0.25) == (0.75, 0.25)
    assert mp.mix_weights("ShaderNodeMixShader", 0.0) == (1.0, 0.0)
    assert mp.mix_weights("ShaderNodeAddShader") == (1.0, 1.0)


@given(unit_interval, unit_interval, unit_interval, st.floats(0.0, 2.0))
def test_principled_closures_share_out_the_whole_weight(m, t, a, weight):
    acc = mp.new_closures()
    mp.add_principled_closures(acc, weight, np.ones(3), m, t, a, 1.45)
    total = acc["albedo"] + acc["mirror"] + acc["glass"] + acc["transparent"]
    assert total == pytest.approx(np.full(3, weight), abs=1e-12)
    assert acc["ior"] == 1.45


def test_closures_entry_caps_transparency_and_keeps_ior_only_for_glass():
    acc = mp.new_closures()
    acc["transparent"], acc["ior"] = 1.5, 1.33  # two transparent closures added
    entry = mp.closures_entry(acc)
    assert entry["transparent"] == 1.0 and "ior" not in entry
    acc["glass"] += 0.5
    assert mp.closures_entry(acc)["ior"] == 1.33
    assert mp.closures_entry(acc)["glass"] == [0.5, 0.5, 0.5]


# ---------------------------------------------------------------- lamps


def test_point_and_spot_lamps_of_the_default_power_have_unit_intensity():
    # Blender's default lamp, 1000 W, is the contract's default light; a spot is Cycles' point
    # lamp times its cone's edge, so the same power gives the same intensity.
    assert mp.lamp_intensity("POINT", 1000.0) == 1.0
    assert mp.lamp_intensity("SPOT", 250.0) == mp.lamp_intensity("POINT", 250.0) == 0.25
    assert mp.lamp_intensity("SUN", 3.0) == 3.0  # irradiance 3 W/m2 over the reference 1


def test_area_lamp_is_four_point_lamps_on_axis_in_blender_4():
    # Blender 4: radiance P / (pi A), so the on-axis radiant intensity is L A = P / pi, against a
    # point lamp's P / (4 pi): four times. Blender 3: P / (4 A) -> P / 4, pi times a point's.
    assert mp.lamp_intensity("AREA", 1000.0, blender_version=(4, 0, 0)) == pytest.approx(4.0)
    assert mp.lamp_intensity("AREA", 1000.0, blender_version=(3, 4, 1)) == pytest.approx(math.pi)


def test_a_file_gives_the_same_area_intensity_in_3x_and_4x():
    # Blender 4.0 multiplies an old file's area power by pi / 4 on load (area_power_w's 3.x rule)
    p = 150.0
    converted = mp.area_power_w(p, (1.0, 1.0), True, (3, 4, 1))
    assert converted == pytest.approx(p * math.pi / 4)
    old = mp.lamp_intensity("AREA", p, blender_version=(3, 4, 1))
    assert mp.lamp_intensity("AREA", converted, blender_version=(5, 0, 0)) == pytest.approx(old)


def test_unnormalized_area_power_is_per_square_metre():
    per_m2 = mp.lamp_intensity("AREA", 100.0, area=2.0 * 3.0, normalize=False)
    assert per_m2 == pytest.approx(mp.lamp_intensity("AREA", 600.0))
    assert mp.area_power_w(100.0, (2.0, 3.0), False) == pytest.approx(600.0)
    assert mp.area_power_w(100.0, (2.0, 3.0), True) == 100.0


def test_unknown_lamp_kind_is_refused():
    with pytest.raises(ValueError):
        mp.lamp_intensity("MESH", 1.0)


def test_a_sun_far_away_gives_its_irradiance_there():
    d = 12.5
    power = mp.sun_power_w(2.0, d)
    assert power / (4 * math.pi * d**2) == pytest.approx(2.0)  # a point lamp's E = P / (4 pi d^2)
    center, direction = np.array([1.0, 2.0, 3.0]), np.array([0.0, 0.0, -1.0])
    far = mp.sun_position(center, direction, 2.0)
    assert np.allclose(far, center + [0, 0, mp.SUN_DISTANCE_RADII * 2.0])  # against its light


def test_exposure_doubles_power_per_stop_and_temperature_tints():
    assert mp.lamp_power(100, 1.0) == 200.0
    assert mp.lamp_power(100, -2.0) == 25.0
    assert mp.lamp_power(100) == 100.0
    assert mp.lamp_color((1, 0.5, 0.2)).tolist() == [1.0, 0.5, 0.2]
    assert mp.lamp_color((1, 0.5, 0.25), (0.5, 1.0, 2.0)).tolist() == [0.5, 0.5, 0.5]


def test_area_size_by_shape_and_scale():
    assert mp.area_size("RECTANGLE", 2.0, 0.5, 1.0, 3.0) == [2.0, 1.5]
    assert mp.area_size("ELLIPSE", 2.0, 0.5, 1.0, 1.0) == [2.0, 0.5]
    assert mp.area_size("SQUARE", 2.0, 0.5, 1.0, 3.0) == [2.0, 6.0]  # Size Y is not used
    assert mp.area_size("DISK", 1.0, 9.0, 2.0, 2.0) == [2.0, 2.0]  # its bounding square


def test_scene_sphere():
    c, r = mp.scene_sphere(np.array([-1.0, 0, 0]), np.array([3.0, 0, 0]))
    assert c.tolist() == [1.0, 0.0, 0.0] and r == 2.0
    assert mp.scene_sphere(np.zeros(3), np.full(3, 0.1))[1] == 1.0  # at least 1
    c, r = mp.scene_sphere(np.full(3, np.inf), np.full(3, -np.inf))  # no geometry
    assert c.tolist() == [0.0, 0.0, 0.0] and r == 1.0


# ---------------------------------------------------------------- camera and geometry


def test_render_size_applies_the_percentage():
    assert mp.render_size(1920, 1080, 50) == (960, 540)
    assert mp.render_size(3, 3, 50) == (1, 1)  # floored
    assert mp.render_size(10, 10, 1) == (1, 1)  # at least a pixel


def test_default_camera_fov():
    # Blender's default camera: 50 mm lens on a 36 mm sensor, fov = 2 atan(18 / 50) = 39.6 deg
    fov, shift = mp.camera_fov_and_shift(50, 36, 24, "AUTO", 1920, 1080, (0, 0))
    assert fov == pytest.approx(39.5978, abs=1e-4)
    assert shift == [0.0, 0.0]


def test_sensor_fit_on_a_portrait_image():
    w, h = 1080, 1920
    horizontal, _ = mp.camera_fov_and_shift(50, 36, 24, "HORIZONTAL", w, h, (0, 0))
    assert horizontal == pytest.approx(math.degrees(2 * math.atan(18 / 50)))
    # AUTO fits the sensor width to the larger side, here the height
    auto, _ = mp.camera_fov_and_shift(50, 36, 24, "AUTO", w, h, (0, 0))
    assert math.tan(math.radians(auto) / 2) == pytest.approx(18 / 50 * w / h)
    # VERTICAL fits the sensor height to the image height
    vertical, _ = mp.camera_fov_and_shift(50, 36, 24, "VERTICAL", w, h, (0, 0))
    assert math.tan(math.radians(vertical) / 2) == pytest.approx(12 / 50 * w / h)


def test_square_image_fits_alike_and_landscape_auto_is_horizontal():
    # sensor width = sensor height, so every fit sees the same square
    for fit in ("AUTO", "VERTICAL"):
        fov, shift = mp.camera_fov_and_shift(35, 36, 36, fit, 64, 64, (0.1, 0.2))
        assert fov == pytest.approx(math.degrees(2 * math.atan(18 / 35)))
        assert shift == pytest.approx([0.1, 0.2])
    assert mp.camera_fov_and_shift(35, 36, 20, "AUTO", 300, 200, (0.1, -0.2)) == (
        mp.camera_fov_and_shift(35, 36, 20, "HORIZONTAL", 300, 200, (0.1, -0.2))
    )


def test_shift_is_rescaled_from_the_view_factor_to_the_width():
    # Blender's shift is in units of the fitted side: on a portrait AUTO image that is the height
    _, shift = mp.camera_fov_and_shift(50, 36, 24, "AUTO", 100, 200, (0.1, -0.05))
    assert shift == pytest.approx([0.2, -0.1])
    _, shift = mp.camera_fov_and_shift(50, 36, 24, "HORIZONTAL", 100, 200, (0.1, -0.05))
    assert shift == pytest.approx([0.1, -0.05])


def test_longer_lens_narrows_the_view():
    fovs = [mp.camera_fov_and_shift(f, 36, 24, "AUTO", 64, 48, (0, 0))[0] for f in (10, 50, 200)]
    assert fovs[0] > fovs[1] > fovs[2] > 0


def test_unit_and_zero_scale():
    assert mp.unit(np.array([3.0, 0, 4.0]), "x").tolist() == [0.6, 0.0, 0.8]
    with pytest.raises(mp.ExportError, match="lamp 'L': has a zero scale"):
        mp.unit(np.zeros(3), "lamp 'L'")


def test_to_world_rotates_then_translates():
    # a quarter turn about +Z, then a move by (1, 2, 3): +X goes to +Y
    m = mp.matrix4([0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1])
    out = mp.to_world(np.array([[1.0, 0, 0], [0, 0, 0]]), m)
    assert out.tolist() == [[1.0, 3.0, 3.0], [1.0, 2.0, 3.0]]


def test_face_lists_keep_blender_order_for_quads_and_ngons():
    corners = np.array([0, 1, 2, 3, 4, 5, 6, 7], dtype=np.int32)
    quads = mp.face_lists(corners, np.array([0, 4]), np.array([4, 4]))
    assert quads == [[0, 1, 2, 3], [4, 5, 6, 7]]
    mixed = mp.face_lists(corners, np.array([0, 3]), np.array([3, 5]))
    assert mixed == [[0, 1, 2], [3, 4, 5, 6, 7]]
    assert mp.face_lists(corners[:0], np.array([]), np.array([])) == []


@given(st.lists(st.integers(3, 8), min_size=1, max_size=20))
def test_face_lists_round_trip(sizes):
    totals = np.array(sizes, dtype=np.int32)
    starts = np.concatenate([[0], np.cumsum(totals)[:-1]]).astype(np.int32)
    corners = np.arange(int(totals.sum()), dtype=np.int32)[::-1].copy()
    faces = mp.face_lists(corners, starts, totals)
    assert [len(f) for f in faces] == sizes
    assert [i for f in faces for i in f] == corners.tolist()


def test_principled_lobes_follow_each_versions_fresnel():
    from addon.mapping import principled_lobes

    # Blender 4.0+: IOR 1.5 gives F0 = ((1.5 - 1) / 2.5)^2 = 0.04 at IOR Level 0.5; Level 1
    # doubles F0 and moves the Fresnel's eta to the IOR of that F0.
    v2 = principled_lobes(1.0, (0.8, 0.8, 0.8), 0, 0.5, 0, 1, 1.5, 0.5, (1, 1, 1), 2, "MULTI_GGX")
    assert v2["f0"] == pytest.approx([0.04] * 3) and v2["ior"] == pytest.approx(1.5)
    assert v2["specular"] == 1.0 and v2["multiscatter"] and v2["version"] == 2
    lvl = principled_lobes(1.0, (0.8,) * 3, 0, 0.5, 0, 1, 1.5, 1.0, (1, 1, 1), 2, "GGX")
    assert lvl["f0"] == pytest.approx([0.08] * 3) and not lvl["multiscatter"]
    assert ((lvl["ior"] - 1) / (lvl["ior"] + 1)) ** 2 == pytest.approx(0.08)
    # Blender 3.x: F0 = 0.08 x Specular whatever the IOR; Multiscatter only above 0.075.
    v1 = principled_lobes(0.5, (0.8,) * 3, 0, 0.5, 0, 1, 1.45, 0.5, 0.0, 1, "MULTI_GGX")
    assert v1["f0"] == pytest.approx([0.04] * 3) and v1["ior"] == pytest.approx(1.5)
    assert v1["specular"] == 0.5 and v1["multiscatter"] and v1["version"] == 1
    smooth = principled_lobes(1.0, (0.8,) * 3, 0, 0.05, 0, 1, 1.45, 0.5, 0.0, 1, "MULTI_GGX")
    assert not smooth["multiscatter"]
    # A metal: v2's metal lobe has the base colour as F0; v1 mixes it into the one lobe.
    metal = principled_lobes(1.0, (0.9, 0.5, 0.2), 1, 0.3, 0, 1, 1.5, 0.5, (1, 1, 1), 2, "GGX")
    assert metal["specular"] == 0 and metal["metallic"] == 1
    assert metal["metal_f0"] == pytest.approx([0.9, 0.5, 0.2])
    metal1 = principled_lobes(1.0, (0.9, 0.5, 0.2), 1, 0.3, 0, 1, 1.5, 0.5, 0.0, 1, "GGX")
    assert metal1["f0"] == pytest.approx([0.9, 0.5, 0.2])
