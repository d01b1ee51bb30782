"""The calibrated model against values worked out by hand (no Blender needed).

The scenes are seen by a 3 x 3 camera at height 5 looking straight down with tan(fov/2) = 0.6,
so that pixel (row r, column c) sees the ground z = 0 at ((c - 1) * 2, (1 - r) * 2, 0): the pixel
centre's image-plane offset is (c + 0.5) / 3 * 2 - 1 = (c - 1) * 2/3 times 0.6, times 5.
Expected values come from the physics: a point lamp of power P is a radiant intensity P / (4 pi);
at distance r and incidence cos(theta) the irradiance is I cos(theta) / r^2 and a Lambertian
surface of albedo a shows a / pi times that.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scenekit as sk

from raytree_core import load_scene, render
from raytree_core.shading.calibrated import fresnel_dielectric

FOV = math.degrees(2 * math.atan(0.6))
ALBEDO = 0.5
POWER = 100.0


def ground_point(r, c):
    return np.array([(c - 1) * 2.0, (1 - r) * 2.0, 0.0])


def lambert(point, lamp, power=POWER, albedo=ALBEDO, normal=(0, 0, 1)):
    """albedo / pi * P / (4 pi) * cos(theta) / r^2, by the formula (hand-derivable)."""
    rel = np.asarray(lamp, float) - point
    r = float(np.linalg.norm(rel))
    cos_t = abs(float(rel @ np.asarray(normal, float))) / r
    return albedo / math.pi * power / (4 * math.pi) * cos_t / r**2


def big_quad(z, half=50.0):
    return [(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)]


def calibrated_scene(meshes, materials, lights, depth=2):
    return sk.scene(
        meshes,
        materials,
        lights,
        eye=(0, 0, 5),
        look_at=(0, 0, 0),
        up=(0, 1, 0),
        fov=FOV,
        width=3,
        height=3,
        depth=depth,
        shading="calibrated",
    )


def lamp(position, power=POWER, kind="point", **extra):
    d = {"type": kind, "position": list(position), "power_w": power, "color": [1, 1, 1]}
    d.update(extra)
    return d


def diffuse(albedo=ALBEDO):
    return {"name": "diffuse", "albedo": [albedo] * 3}


def test_point_lamp_on_a_diffuse_plane_is_albedo_over_pi_times_inverse_square():
    lp = (1.0, 0.5, 2.0)
    s = calibrated_scene([sk.quad("ground", big_quad(0.0))], [diffuse()], [lamp(lp)])
    img = render(s, "A").image
    for r in range(3):
        for c in range(3):
            expect = lambert(ground_point(r, c), lp)
            assert img[r, c] == pytest.approx([expect] * 3, rel=1e-5)


def test_colour_times_power_and_no_paper_intensity_when_power_is_given():
    s = calibrated_scene(
        [sk.quad("ground", big_quad(0.0))],
        [{"name": "red", "albedo": [0.8, 0.4, 0.0]}],
        [lamp((0, 0, 2)) | {"color": [1.0, 0.5, 1.0], "intensity": 7.0}],
    )
    centre = render(s, "A").image[1, 1]
    base = lambert(np.zeros(3), (0, 0, 2), albedo=1.0)
    assert centre == pytest.approx([0.8 * base, 0.4 * 0.5 * base, 0.0], rel=1e-5, abs=1e-12)


def test_without_power_w_intensity_one_is_a_1000_watt_lamp():
    s = calibrated_scene(
        [sk.quad("ground", big_quad(0.0))], [diffuse()], [sk.point_light((0, 0, 2), 0.5)]
    )
    centre = render(s, "A").image[1, 1]
    assert centre == pytest.approx([lambert(np.zeros(3), (0, 0, 2), power=500.0)] * 3, rel=1e-5)


@pytest.mark.parametrize("axis_cosine", [False, True])
def test_spot_with_a_hard_edge_lights_its_cone_only(axis_cosine):
    # Spot at height 2 pointing down, half-angle 40 deg: the ground within 2 tan(40) = 1.68 of
    # the axis is lit, which of the nine sample points holds only the centre (the others are
    # 2 and 2.83 away); at half-angle 55 deg (2 tan 55 = 2.86) all nine are lit.
    spot = lamp(
        (0, 0, 2),
        kind="spot",
        direction=[0, 0, -1],
        angle_deg=80.0,
        blend=0.0,
        axis_cosine=axis_cosine,
    )
    spot_wide = dict(spot, angle_deg=110.0)  # half-angle 55: 2 tan 55 = 2.86 takes the edges
    ground = [sk.quad("ground", big_quad(0.0))]
    img = render(calibrated_scene(ground, [diffuse()], [spot]), "A").image
    wide = render(calibrated_scene(ground, [diffuse()], [spot_wide]), "A").image
    for r in range(3):
        for c in range(3):
            p = ground_point(r, c)
            dist = float(np.linalg.norm(p[:2]))
            cos_a = 2.0 / math.hypot(2.0, dist)
            full = lambert(p, (0, 0, 2)) * (cos_a if axis_cosine else 1.0)
            assert img[r, c, 0] == pytest.approx(full if dist < 1.68 else 0.0, rel=1e-5)
            assert wide[r, c, 0] == pytest.approx(full if dist < 2.86 else 0.0, rel=1e-5)


def test_mirror_shows_reflectance_times_what_it_reflects_without_1_over_d():
    # Ground: a mirror of reflectance 0.6; ceiling at z = 10 (above the eye): diffuse, lit from
    # below by a lamp at (0, 0, 8). Pixel (r, c) reflects to the ceiling at 3x its ground point.
    lp = (0.0, 0.0, 8.0)
    s = calibrated_scene(
        [sk.quad("mirror", big_quad(0.0)), sk.quad("ceiling", big_quad(10.0), mat=1)],
        [{"name": "mirror", "albedo": [0, 0, 0], "mirror": [0.6] * 3}, diffuse()],
        [lamp(lp)],
    )
    img = render(s, "A").image
    for r, c in [(1, 1), (1, 2), (0, 0)]:
        hit = 3 * ground_point(r, c) + np.array([0, 0, 10.0])
        assert img[r, c, 1] == pytest.approx(0.6 * lambert(hit, lp), rel=1e-5)


def test_glass_sheet_at_normal_incidence_transmits_one_minus_fresnel():
    # A glass sheet (ior 1.5) at z = 3, the lamp below it at z = 2, the ground at z = 0. The
    # centre pixel's ray enters the sheet at normal incidence: F = ((1.5-1)/(1.5+1))^2 = 0.04,
    # it reflects up into the void (black) and goes on with weight 0.96, unbent.
    lp = (0.0, 0.0, 2.0)
    s = calibrated_scene(
        [sk.quad("ground", big_quad(0.0)), sk.quad("glass", big_quad(3.0, 20.0), mat=1)],
        [diffuse(), {"name": "glass", "albedo": [0] * 3, "glass": [1] * 3, "ior": 1.5}],
        [lamp(lp)],
    )
    centre = render(s, "A").image[1, 1]
    assert centre == pytest.approx([0.96 * lambert(np.zeros(3), lp)] * 3, rel=1e-5)


def test_transparent_sheet_dims_both_the_view_and_the_shadow_light():
    # Transparent sheet of weight 0.3 at z = 3 between the eye and the ground, the lamp above
    # it at z = 4: the ground gets 0.3 of the lamp's light and is seen through 0.3.
    lp = (0.0, 0.0, 4.0)
    s = calibrated_scene(
        [sk.quad("ground", big_quad(0.0)), sk.quad("sheet", big_quad(3.0, 20.0), mat=1)],
        [diffuse(), {"name": "sheet", "albedo": [0] * 3, "transparent": 0.3}],
        [lamp(lp)],
    )
    centre = render(s, "A").image[1, 1]
    assert centre == pytest.approx([0.09 * lambert(np.zeros(3), lp)] * 3, rel=1e-5)


def test_fresnel_by_hand():
    # Normal incidence: ((n - 1) / (n + 1))^2; grazing: 1; inside glass beyond the critical
    # angle asin(1 / 1.5) = 41.8 deg: total internal reflection.
    F = fresnel_dielectric(
        np.array([1.0, 1e-9, math.cos(math.radians(60))]), np.array([1.5, 1.5, 1 / 1.5])
    )
    assert F[0] == pytest.approx(0.04, rel=1e-9)
    assert F[1] == pytest.approx(1.0, abs=1e-6)
    assert F[2] == 1.0


def test_paper_materials_map_to_calibrated_weights():
    m = load_scene(
        calibrated_scene(
            [sk.quad("g", big_quad(0.0))],
            [sk.material(color=(0.5, 1, 1), kd=0.8, ks=0.25, kt=0.5, ior=1.0)],
            [],
        )
    ).materials
    assert m.albedo[0] == pytest.approx([0.4, 0.8, 0.8])
    assert m.mirror[0] == pytest.approx([0.25] * 3)
    assert m.transparent[0] == 0.5 and not m.glass[0].any()


def test_calibrated_keys_leave_the_paper_model_bit_identical():
    # The same scene with and without the calibrated keys, rendered by the paper's model.
    meshes = [sk.quad("ground", big_quad(0.0)), sk.quad("sheet", big_quad(3.0, 2.0), mat=1)]
    materials = [sk.material(ks=0.3), sk.material(color=(0.2, 0.5, 0.9), kt=0.5)]
    lights = [sk.point_light((1.0, 0.5, 2.0), 0.8)]
    plain = sk.scene(meshes, materials, lights, eye=(0, 0, 5), look_at=(0, 0, 0), up=(0, 1, 0))
    keyed = sk.scene(
        meshes,
        [dict(m, albedo=[0.1, 0.2, 0.3], mirror=[0.5] * 3, transparent=0.2) for m in materials],
        [dict(lights[0], power_w=123.0, axis_cosine=True)],
        eye=(0, 0, 5),
        look_at=(0, 0, 0),
        up=(0, 1, 0),
        shading="paper",
    )
    a, b = render(plain, "A").image, render(keyed, "A").image
    assert a.any() and np.array_equal(a, b)
