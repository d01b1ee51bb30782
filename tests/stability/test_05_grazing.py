"""Grazing and parallel: the camera in a polygon's plane and 1e-9 rad off it, rays parallel to
a plane, shadow rays along a surface (docs/stability.md)."""

import math

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    EPS,
    assert_finite,
    floor_points,
    grid,
    material,
    mesh,
    point_light,
    quad,
    render,
    scene,
)

from raytree_core.accel.brute_force import BruteForce
from raytree_core.accel.culling import CullingCounters
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays


def edge_on(elevation):
    """A floor polygon (z = 0, y from 1 to 10) seen from an eye 5 units before it at the
    angle ``elevation`` above (or below) its plane, looking level at a wall at y = 20."""
    z = 5 * math.tan(elevation)
    floor = mesh(quad((0, 5.5, 0), (3, 0, 0), (0, 4.5, 0)), mat=0, name="floor")
    wall = mesh(quad((0, 20, 0), (40, 0, 0), (0, 0, 40)), mat=1, name="wall")
    mats = [material("floor", (1, 0, 0), ka=1.0), material("wall", (0, 0, 1), ka=1.0)]
    return scene([floor, wall], mats, eye=(0, 0, z), look_at=(0, 20, z), width=32, height=24)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("elevation", [0.0, 1e-9, -1e-9], ids=["in-plane", "+1e-9", "-1e-9"])
def test_01_polygon_seen_edge_on_covers_no_pixel(algorithm, elevation):
    # The floor projects to the horizon, the line between rows 11 and 12, half a pixel from
    # every pixel centre; 1e-9 rad off it, to a band 1e-8 pixel thin. No pixel centre is
    # inside, so no pixel shows the floor and every pixel shows the wall behind, unbroken.
    r = render(edge_on(elevation), algorithm)
    assert_finite(r)
    np.testing.assert_array_equal(r.polygon_ids, 1)
    np.testing.assert_array_equal(r.image, np.broadcast_to(np.float32([0, 0, 1]), r.image.shape))


def big_floor():
    f = [(0, -1e3, 0), (2e3, -1e3, 0), (2e3, 1e3, 0), (0, 1e3, 0)]
    return Polygons.from_meshes([np.array(f, float)], [[[0, 1, 2, 3]]], [[0]])


def test_02_rays_parallel_to_a_plane_meet_nothing_and_nearly_parallel_ones_meet_it():
    search = BruteForce(big_floor())
    o = np.array([[1.0, 0, 0], [1.0, 0, 1e-6], [1.0, 0, 1e-6], [1.0, 0, 1e-6], [1.0, 0, 1e-6]])
    a = 1e-9
    d = np.array([[1, 0, 0], [1, 0, 0], [1, 0, a], [1, 0, -a], [1, 0.5, -a]], dtype=float)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p, t = search.intersect(Rays.make(o, d), CullingCounters())
    # in the plane, parallel above it, away from it: nothing (test a, or behind)
    np.testing.assert_array_equal(p[:3], -1)
    # 1e-9 rad down from 1e-6 above: the plane at t = 1e-6 / sin(theta) along the ray
    np.testing.assert_array_equal(p[3:], 0)
    sin_t = a / math.sqrt(1 + a * a)
    np.testing.assert_allclose(t[3], 1e-6 / sin_t, rtol=1e-9)
    np.testing.assert_allclose(t[4], 1e-6 / (a / math.sqrt(1.25 + a * a)), rtol=1e-9)


def tiled_floor(light, intensity):
    gv, gf = grid(10, 2.0)
    return scene(
        [mesh(gv, gf)],
        [material(kd=1.0, ka=0.25, color=(1, 1, 1))],
        [point_light(light, intensity=intensity)],
        eye=(0, -4, 2),
        look_at=(0, 0, 0),
        ambient=(1, 1, 1),
        width=32,
        height=24,
    )


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_03_light_in_the_floors_plane_adds_nothing(algorithm):
    # N.L = 0 at every floor point: the light cannot reach the side seen (shading.py), and
    # no rounding of N.L to a tiny positive value may light a speckle.
    r = render(tiled_floor((0, 50, 0), 1e9), algorithm)
    seen = r.polygon_ids >= 0
    assert seen.sum() > 300
    np.testing.assert_array_equal(r.image[seen], np.float32(0.25))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_04_shadow_rays_along_the_floor_1e_9_rad_above_it(algorithm):
    # The light 1e-9 rad above the floor's plane (seen from the floor's centre): every shadow
    # ray runs along the 100 coplanar quads. Intensity 1e9 makes N.L ~ 1e-9 visible.
    light = (0.0, 50.0, 50.0 * math.tan(1e-9))
    sc = tiled_floor(light, 1e9)
    r = render(sc, algorithm)
    assert_finite(r)
    p, _ = floor_points(sc["camera"])
    to_l = np.asarray(light) - p
    expect = 0.25 + 1e9 * to_l[..., 2] / np.linalg.norm(to_l, axis=-1)
    seen = r.polygon_ids >= 0
    assert (expect[seen] > 1.0).all()  # lit well above the ambient 0.25
    rtol = 1e-6 if algorithm == "A" else 1e-2
    # N.L itself is ~1e-9 computed from unit vectors: its rounding is eps / 1e-9 relative
    np.testing.assert_allclose(
        r.image[..., 0][seen], expect[seen], rtol=max(rtol, 1e3 * EPS / 1e-9)
    )


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("gap", [1e-6, 1e-10])
def test_05_eye_a_hair_above_a_surface_sees_it(algorithm, gap):
    # A wall 1e3 across, the eye ``gap`` above it looking down at 45 degrees: the wall fills
    # the view, every point seen lies within a few ``gap`` of the eye (below the 1e-9-of-the-
    # scene near plane used to project polygons, camera.envelopes).
    mats = [material("wall", (0.5, 0.5, 0.5), ka=1.0)]
    wall = mesh(quad((0, 0, 0), (1e3, 0, 0), (0, 1e3, 0)))
    sc = scene([wall], mats, eye=(0, 0, gap), look_at=(0, 1, gap - 1), fov=40, width=24, height=18)
    r = render(sc, algorithm)
    assert (r.polygon_ids == 0).all()
    np.testing.assert_array_equal(r.image, np.float32(0.5))


def test_06_the_limit_an_eye_closer_than_the_planes_rounding_sees_nothing():
    """Pins the limit: the distance to a plane is known to about 32 eps times the polygon's
    coordinates (culling.plane_distance), here 1e3: 2e-11. An eye 1e-12 above the wall cannot
    be told from an eye in its plane, and an eye in a polygon's plane sees it edge-on: nothing
    (test_01). No NaN, no speckle: the background everywhere."""
    mats = [material("wall", (0.5, 0.5, 0.5), ka=1.0)]
    wall = mesh(quad((0, 0, 0), (1e3, 0, 0), (0, 1e3, 0)))
    for algorithm in ALGORITHMS:
        sc = scene([wall], mats, eye=(0, 0, 1e-12), look_at=(0, 1, -1), fov=40, width=24)
        r = render(sc, algorithm)
        assert_finite(r)
        assert (r.polygon_ids == -1).all()
        np.testing.assert_array_equal(r.image, 0.0)
