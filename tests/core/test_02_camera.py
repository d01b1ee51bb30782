"""The camera: primary directions and screen envelopes, against values worked out by hand."""

import numpy as np
from scenekit import material, quad, scene

from raytree_core import load_scene
from raytree_core.algorithms.primary import primary_visibility
from raytree_core.geometry.camera import Camera


def test_01_pixel_ray_follows_the_contract():
    # fov 90 (tan = 1), 4 x 2 pixels, looking along +y with z up: right = +x, up = +z.
    cam = Camera((0, 0, 0), (0, 1, 0), (0, 0, 1), 90.0, 4, 2)
    d = cam.directions(np.array([0]), np.array([0]))[0]
    # x = (0.5 / 4 * 2 - 1) * 1 = -0.75 ; y = (1 - 0.5 / 2 * 2) * 1 * 2 / 4 = 0.25
    expected = np.array([-0.75, 1.0, 0.25])
    np.testing.assert_allclose(d, expected / np.linalg.norm(expected), atol=1e-15)


def test_02_shift_moves_the_image_plane():
    cam = Camera((0, 0, 0), (0, 1, 0), (0, 0, 1), 90.0, 4, 2, shift=(0.25, -0.5))
    d = cam.directions(np.array([0]), np.array([0]))[0]
    expected = np.array([-0.75 + 0.5, 1.0, 0.25 - 1.0])
    np.testing.assert_allclose(d, expected / np.linalg.norm(expected), atol=1e-15)


def square_scene(width=8, height=8):
    # A square at y = 1, x in [-0.5, 0.5], z in [-0.25, 0.25], seen with fov 90 from the origin.
    sq = quad("sq", [(-0.5, 1, -0.25), (0.5, 1, -0.25), (0.5, 1, 0.25), (-0.5, 1, 0.25)])
    return load_scene(
        scene(
            [sq],
            [material()],
            eye=(0, 0, 0),
            look_at=(0, 1, 0),
            fov=90.0,
            width=width,
            height=height,
        )
    )


def test_03_envelope_by_hand():
    s = square_scene()
    r0, r1, c0, c1 = s.camera.envelopes(s.polygons)
    # Projected: columns (x + 1) / 2 * 8 - 0.5 for x = -0.5, 0.5 -> 1.5, 5.5;
    # rows (1 - z) / 2 * 8 - 0.5 for z = 0.25, -0.25 -> 2.5, 4.5; widened by one pixel.
    assert (r0[0], r1[0], c0[0], c1[0]) == (1, 6, 0, 7)


def test_04_primary_visibility_by_hand():
    s = square_scene()
    ids, t = primary_visibility(s)
    expected = np.full((8, 8), -1)
    expected[3:5, 2:6] = 0  # centres with 1.5 <= col <= 5.5 and 2.5 <= row <= 4.5
    np.testing.assert_array_equal(ids, expected)
    # distance along the unit ray to the plane y = 1 is 1 / d_y
    d = s.camera.directions(np.array([3]), np.array([2]))[0]
    np.testing.assert_allclose(t[3, 2], 1 / d[1], rtol=1e-14)


def test_05_polygon_through_the_eye_plane_is_clipped_not_mirrored():
    # A floor z = 0 from y = -10 (behind the eye) to y = 10, eye at height 1 looking along +y.
    floor = quad("floor", [(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)])
    W, H = 32, 24
    s = load_scene(
        scene([floor], [material()], eye=(0, 0, 1), look_at=(0, 1, 1), fov=90.0, width=W, height=H)
    )
    ids, _ = primary_visibility(s)
    rows, cols = np.mgrid[0:H, 0:W]
    x, y = s.camera.screen_xy(rows, cols)
    # The ray (x, 1, y) meets z = 0 at t = -1 / y, at world (x t, t): inside if t <= 10, |x t| <= 10
    with np.errstate(divide="ignore"):
        t = np.where(y < 0, -1 / y, np.inf)
    expected = (y < 0) & (t <= 10) & (np.abs(x * t) <= 10)
    np.testing.assert_array_equal(ids >= 0, expected)
