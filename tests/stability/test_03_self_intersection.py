"""Self-intersection: a ray never hits the polygon it leaves, and does hit a neighbour that meets
that polygon at a shallow angle or touches it at a corner (docs/stability.md).

The rays leave from points on the polygon, with the origin error the renderer attaches to a
computed hit point (raytree.hit_points: 16 eps times the coordinates' magnitude), and the test
is repeated at scales 1e-6, 1 and 1e6: a tolerance absolute in scene units would fail at one of
them. Expected hits are by construction (the neighbour is there, at a known distance).
"""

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
    render,
    scene,
)

from raytree_core.accel.brute_force import BruteForce
from raytree_core.accel.culling import CullingCounters
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays

SCALES = (1e-6, 1.0, 1e6)


def polygons(*faces):
    verts = [np.asarray(f, dtype=float) for f in faces]
    return Polygons.from_meshes(verts, [[list(range(len(v)))] for v in verts], [[0]] * len(verts))


def hinge(s, theta):
    """A: the square [0, s] x [-s/2, s/2] in z = 0; B: hinged on A's edge x = 0, rising at the
    angle theta over A (an opaque roof: a wedge of angle theta between them)."""
    h = s * math.tan(theta)
    a = [(0, -s / 2, 0), (s, -s / 2, 0), (s, s / 2, 0), (0, s / 2, 0)]
    b = [(0, -s / 2, 0), (0, s / 2, 0), (s, s / 2, h), (s, -s / 2, h)]
    return polygons(a, b)


def leaving(points, direction, poly, tmax=None, scale=1.0):
    n = len(points)
    d = np.broadcast_to(np.asarray(direction, float) / np.linalg.norm(direction), (n, 3))
    err = np.full(n, 16 * EPS * 5 * scale)  # a hit point 5 scene-sizes from the eye
    return Rays.make(points, d.copy(), tmax=tmax, origin_error=err, skip=np.full(n, poly))


@pytest.mark.parametrize("s", SCALES)
@pytest.mark.parametrize("theta", [1e-2, 1e-4, 1e-6])
def test_01_shallow_wedge_shadow_and_reflection_find_the_neighbour(s, theta):
    polys = hinge(s, theta)
    search = BruteForce(polys)
    xi = np.array([1e-3, 1e-2, 0.1, 0.5, 0.999]) * s
    pts = np.stack([xi, np.zeros_like(xi), np.zeros_like(xi)], axis=1)
    # gap between A and B above each point: xi tan(theta) >= 1e-9 s, far above rounding
    up = leaving(pts, (0, 0, 1), 0, tmax=np.full(len(xi), 2 * s), scale=s)
    kt = np.zeros(2)  # opaque
    np.testing.assert_array_equal(search.transmittance(up, kt, CullingCounters()), 0.0)
    # a reflected ray leaving A upward hits B, at the height of the wedge
    p, t = search.intersect(up, CullingCounters())
    np.testing.assert_array_equal(p, 1)
    np.testing.assert_allclose(t, xi * math.tan(theta), rtol=1e-6)
    # and from B down (B's points computed on B, rounding included) it hits A, not B
    on_b = pts + np.stack([0 * xi, 0 * xi, xi * math.tan(theta)], axis=1)
    down = leaving(on_b, (0, 0, -1), 1, scale=s)
    p, t = search.intersect(down, CullingCounters())
    np.testing.assert_array_equal(p, 0)


@pytest.mark.parametrize("s", SCALES)
def test_02_a_ray_never_hits_the_polygon_it_leaves(s):
    polys = hinge(s, 0.3)
    search = BruteForce(polys)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(0.01, 0.99, 200) * s, rng.uniform(-0.49, 0.49, 200) * s])
    pts = np.column_stack([pts, np.zeros(200)])
    # directions in every way, grazing ones included (1e-12 rad above and below the plane)
    d = rng.normal(size=(200, 3))
    d[:50, 2] = np.sign(rng.normal(size=50)) * 1e-12
    d[50:100, 2] = -np.abs(d[50:100, 2])  # down, into the back of A: nothing there
    rays = leaving(pts, (1, 0, 0), 0, scale=s)
    rays.direction = d / np.linalg.norm(d, axis=1, keepdims=True)
    p, _ = search.intersect(rays, CullingCounters())
    assert not (p == 0).any()
    np.testing.assert_array_equal(p[50:100], -1)


@pytest.mark.parametrize("s", SCALES)
def test_03_neighbour_touching_at_a_corner_is_hit(s):
    a = [(0, 0, 0), (s, 0, 0), (s, s, 0), (0, s, 0)]
    b = [(s, s, 0), (s, 2 * s, 0), (s, 2 * s, s), (s, s, s)]  # wall x = s, meets A at (s, s)
    polys = polygons(a, b)
    delta = np.array([1e-12, 1e-9, 1e-6, 1e-3]) * s
    pts = np.stack([s - delta, s - delta, 0 * delta], axis=1)
    # towards (s, s + delta, delta): on the wall, delta away from the corner
    rays = leaving(pts, (1, 2, 1), 0, scale=s)
    p, t = BruteForce(polys).intersect(rays, CullingCounters())
    np.testing.assert_array_equal(p, 1)
    np.testing.assert_allclose(t, delta * math.sqrt(6), rtol=1e-3)


@pytest.mark.parametrize("s", SCALES)
def test_04_the_limit_gap_is_relative_and_about_1e_14(s):
    """Pins the limit: a neighbour closer than the hit point's own error bound (about 2e-14
    of the coordinates' magnitude) cannot be told from the polygon the ray leaves and is
    passed; one 1e-12 of the scene away is found. Both relative: the same at every scale."""
    theta = 1e-9
    polys = hinge(s, theta)
    search = BruteForce(polys)
    near = np.array([[1e-3 * s, 0, 0]])  # gap 1e-12 s
    far = np.array([[1e-6 * s, 0, 0]])  # gap 1e-15 s
    kt = np.zeros(2)
    up = leaving(near, (0, 0, 1), 0, tmax=np.array([2 * s]), scale=s)
    assert search.transmittance(up, kt, CullingCounters())[0] == 0.0
    up = leaving(far, (0, 0, 1), 0, tmax=np.array([2 * s]), scale=s)
    assert search.transmittance(up, kt, CullingCounters())[0] == 1.0


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("s", SCALES)
def test_05_grazing_light_on_a_tiled_floor_has_no_acne(algorithm, s):
    # 100 coplanar quads, a light 1e-3 rad above the floor's far edge: every shadow ray runs
    # along the floor over neighbouring quads and must reach the light.
    gv, gf = grid(10, 2.0 * s)
    light = (0.0, 50.0 * s, 50.0 * s * math.tan(1e-3))
    sc = scene(
        [mesh(gv, gf)],
        [material(kd=1.0, color=(1, 1, 1))],
        [point_light(light, intensity=1000.0)],
        eye=(0, -4 * s, 2 * s),
        look_at=(0, 0, 0),
        ambient=(0, 0, 0),
        width=32,
        height=24,
    )
    r = render(sc, algorithm)
    assert_finite(r)
    p, _ = floor_points(sc["camera"])
    to_l = np.asarray(light) - p
    expect = 1000.0 * to_l[..., 2] / np.linalg.norm(to_l, axis=-1)
    seen = r.polygon_ids >= 0
    assert seen.sum() > 300
    # A by hand exactly; B interpolates a smooth N.L (its error is the bilinear blend's)
    rtol = 1e-6 if algorithm == "A" else 2e-2
    np.testing.assert_allclose(r.image[..., 0][seen], expect[seen], rtol=rtol)
