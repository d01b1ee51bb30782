"""Lights: a point light on a surface, inside a closed object, at the camera; spot angles near
0 and 180 degrees with blend 0 and 1; a flap of zero size; intensity 0, 1e9 and beyond float32
(docs/stability.md). Every expected colour is the paper's Phong written out by hand at the
point each pixel sees (no fall-off with distance)."""

import math

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    assert_blend_of_a,
    assert_finite,
    box,
    floor_points,
    grid,
    material,
    mesh,
    pixel_directions,
    point_light,
    quad,
    render,
    scene,
)

KA, KD, GREY = 0.1, 0.8, 0.5


def room(lights, extra_meshes=(), eye=(0.2, -4, 2.5), **kw):
    gv, gf = grid(8, 2.0)
    mats = [material("floor", (GREY,) * 3, ka=KA, kd=KD), material("glass", kt=0.5)]
    mats.append(material("opaque", (0.9, 0.3, 0.1), ka=KA, kd=KD))
    return scene(
        [mesh(gv, gf, 0, "floor"), *extra_meshes],
        mats,
        list(lights),
        eye=eye,
        look_at=(0, 0, 0),
        width=32,
        height=24,
        **kw,
    )


def floor_diffuse(sc, light):
    """N.L at the floor point each pixel sees, 0 where the light is below or on the plane."""
    p, _ = floor_points(sc["camera"])
    to_l = np.asarray(light, float) - p
    return np.maximum(to_l[..., 2] / np.linalg.norm(to_l, axis=-1), 0.0)


def check(sc, r, algorithm, expect, mask):
    """A must show the colour by hand; B and adaptive B a blend of A's colours nearby."""
    if algorithm == "A":
        np.testing.assert_allclose(r.image[..., 0][mask], expect[mask], rtol=1e-6)
    else:
        a = render(sc, "A")
        np.testing.assert_allclose(a.image[..., 0][mask], expect[mask], rtol=1e-6)
        assert_blend_of_a(r.image, a.image, mask)


def floor_mask(r):
    return (r.polygon_ids >= 0) & (r.polygon_ids < 64)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_01_light_on_the_floor_lights_the_wall_not_the_floor(algorithm):
    # The light lies in the floor's plane, inside one of its quads: N.L = 0 on the whole floor
    # (ambient only), while the wall at y = 1 gets kd N.L: the shadow segment ends on the
    # floor exactly at the light, which must not count as a blocker.
    light = (0.3, 0.2, 0.0)
    wall = mesh(quad((0, 1, 1), (2, 0, 0), (0, 0, 1))[::-1], mat=2, name="wall")
    sc = room([point_light(light)], [wall])
    r = render(sc, algorithm)
    assert_finite(r)
    floor = floor_mask(r)
    np.testing.assert_allclose(r.image[floor], GREY * KA, rtol=1e-6)
    d = pixel_directions(sc["camera"])
    eye = np.asarray(sc["camera"]["eye"])
    p = eye + ((1 - eye[1]) / d[..., 1])[..., None] * d
    to_l = np.asarray(light) - p
    expect = 0.9 * (KA + KD * (-to_l[..., 1]) / np.linalg.norm(to_l, axis=-1))
    seen = r.polygon_ids == 64
    assert seen.sum() > 100
    check(sc, r, algorithm, expect, seen)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("kt", [0.0, 0.5])
def test_02_light_inside_a_closed_box(algorithm, kt):
    # A closed cube round the light: opaque, the floor gets ambient only; of kt 1/2, every
    # segment from the floor to the light crosses exactly one face (through its edges and
    # corners too): the floor gets half the light. Seen from outside, the faces' lit side is
    # inside: they show ambient only.
    light = (0.0, 0.0, 1.0)
    bv, bf = box(light, 0.3)
    sc = room([point_light(light)], [mesh(bv, bf, 1 if kt else 2, "box")])
    sc["materials"][1] = (
        material("glass", (0.9, 0.3, 0.1), ka=KA, kt=kt) if kt else sc["materials"][1]
    )
    r = render(sc, algorithm)
    assert_finite(r)
    floor = floor_mask(r)
    expect = GREY * (KA + kt * KD * floor_diffuse(sc, light))
    check(sc, r, algorithm, expect, floor)
    box_px = r.polygon_ids >= 64
    assert box_px.sum() >= 10
    np.testing.assert_allclose(r.image[..., 0][box_px], 0.9 * KA, rtol=1e-6)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_03_light_at_the_camera(algorithm):
    # L is the pixel ray reversed: N.L = -d.z at each floor pixel, and nothing shadows it.
    sc = room([point_light((0.2, -4, 2.5))])
    r = render(sc, algorithm)
    assert_finite(r)
    floor = floor_mask(r)
    expect = GREY * (KA + KD * -pixel_directions(sc["camera"])[..., 2])
    check(sc, r, algorithm, expect, floor)


def spot(position, direction, angle_deg, blend, intensity=1.0):
    return {
        "type": "spot",
        "position": list(position),
        "direction": list(direction),
        "angle_deg": angle_deg,
        "blend": blend,
        "color": [1, 1, 1],
        "intensity": intensity,
    }


SPOT_AT = (0.0, 0.0, 3.0)


def top_view(lights):
    """One floor quad, larger than the view, seen from straight above: its envelope is the
    whole image, so B's cells of mesh 4 are [0, 3], [4, 7], ... in rows and columns."""
    floor = mesh(quad((0, 0, 0), (50, 0, 0), (0, 50, 0)), name="floor")
    mats = [material("floor", (GREY,) * 3, ka=KA, kd=KD)]
    return scene(
        [floor],
        mats,
        list(lights),
        eye=(0.1, 0.05, 3),
        look_at=(0.1, 0.05, 0),
        up=(0, 1, 0),
        width=32,
        height=24,
    )


def spot_at_pixel(row, col, angle, blend):
    """A spot above the floor, its axis through the floor point seen at pixel (row, col)."""
    sc = top_view([])
    p, _ = floor_points(sc["camera"])
    axis = p[row, col] - np.asarray(SPOT_AT)
    sc["lights"] = [spot(SPOT_AT, axis, angle, blend)]
    return sc, p


@pytest.mark.parametrize("blend", [0.0, 1.0])
def test_04_spot_of_1e_6_degrees_lights_one_pixel(blend):
    # The beam is 5e-8 wide at the floor, a pixel 0.1: only the pixel its axis goes through.
    sc, p = spot_at_pixel(13, 10, 1e-6, blend)
    r = render(sc, "A")
    assert_finite(r)
    lit = r.image[..., 0] > GREY * KA * (1 + 1e-6)
    assert lit.sum() == 1 and lit[13, 10]
    expect = GREY * (KA + KD * floor_diffuse(sc, SPOT_AT)[13, 10])  # smoothstep(1) = 1
    assert math.isclose(float(r.image[13, 10, 0]), expect, rel_tol=1e-6)


@pytest.mark.parametrize("adaptive", [False, True])
def test_05_b_sees_a_one_pixel_spot_only_at_a_cell_corner(adaptive):
    """Pins a limit of B: light reaching one pixel inside a cell is invisible to its corners.
    (12, 8) is a corner: B shows it there exactly and blends it over the cells sharing that
    corner; adaptive B splits those cells and shows the one pixel, as A. At (13, 10), inside
    a cell, neither B nor adaptive B (whose corners all agree, unlit) shows it."""
    algorithm = "B-adaptive" if adaptive else "B"
    sc, _ = spot_at_pixel(12, 8, 1e-6, 0.0)
    sc["coherence"] = "polygon"  # the paper's cells (plain B blends across a light's edge)
    r = render(sc, algorithm)
    base = GREY * KA
    peak = GREY * (KA + KD * floor_diffuse(sc, SPOT_AT)[12, 8])
    assert math.isclose(float(r.image[12, 8, 0]), peak, rel_tol=1e-6)
    lit = r.image[..., 0] > base * (1 + 1e-6)
    rows, cols = np.nonzero(lit)
    assert rows.min() >= 12 - 3 and rows.max() <= 12 + 3
    assert cols.min() >= 8 - 3 and cols.max() <= 8 + 3
    assert r.image[..., 0].max() <= peak * (1 + 1e-6)
    if adaptive:  # the lit corner disagrees with its neighbours: split down to A's pixels
        assert lit.sum() == 1
    else:  # blended over the cells round the corner
        assert lit.sum() > 1
    sc, _ = spot_at_pixel(13, 10, 1e-6, 0.0)
    sc["coherence"] = "polygon"
    r = render(sc, algorithm)
    np.testing.assert_allclose(r.image, base, rtol=1e-6)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("blend", [0.0, 1.0])
def test_06_spot_of_nearly_180_degrees_lights_the_half_space(algorithm, blend):
    # Pointing straight down, a cone of 179.9999 degrees holds every floor point: blend 0
    # is the point light's N.L; blend 1 weights it by smoothstep((cos t - cos h) / (1 - cos h)).
    angle = 179.9999
    sc = room([spot(SPOT_AT, (0, 0, -1), angle, blend)])
    r = render(sc, algorithm)
    assert_finite(r)
    nl = floor_diffuse(sc, SPOT_AT)  # = cos(theta) from the axis, the axis being -z
    cos_h = math.cos(math.radians(angle) / 2)
    x = np.clip((nl - cos_h) / (1 - cos_h), 0, 1)
    beam = x * x * (3 - 2 * x) if blend else np.ones_like(nl)
    expect = GREY * (KA + KD * nl * beam)
    check(sc, r, algorithm, expect, floor_mask(r))


@pytest.mark.parametrize("size", [(0, 0), (0, 2), (2, 0)])
def test_07_flap_of_zero_size_lights_nothing(size):
    flap = {
        "type": "flap",
        "position": [0, 0, 3],
        "direction": [0, 0, -1],
        "up": [0, 1, 0],
        "size": list(size),
        "color": [1, 1, 1],
        "intensity": 1e9,
    }
    for algorithm in ALGORITHMS:
        r = render(room([flap]), algorithm)
        np.testing.assert_array_equal(r.image, render(room([]), algorithm).image)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_08_intensity_0_and_1e9(algorithm):
    light = (1.0, -0.5, 3.0)
    r0 = render(room([point_light(light, intensity=0.0)]), algorithm)
    np.testing.assert_array_equal(r0.image, render(room([]), algorithm).image)
    sc = room([point_light(light, intensity=1e9)])
    r = render(sc, algorithm)
    assert_finite(r)
    expect = GREY * (KA + 1e9 * KD * floor_diffuse(sc, light))
    check(sc, r, algorithm, expect, floor_mask(r))
    assert r.image.max() > 1e8  # far above 1, and stored as such (float32 holds 3.4e38)


@pytest.mark.filterwarnings("error")
def test_09_values_beyond_float32_are_reported():
    # 1e39 is finite in float64 (the core's precision) but not in float32 (the image's): each
    # lit pixel is counted in non_finite_pixels, which the CLI prints as a warning.
    light = (1.0, -0.5, 3.0)
    r = render(room([point_light(light, intensity=1e39)]))
    value = GREY * (KA + 1e39 * KD * floor_diffuse(room([]), light))
    lit = floor_mask(r) & (value > np.finfo(np.float32).max)
    assert lit.sum() > 100
    assert r.stats["non_finite_pixels"] == lit.sum()
