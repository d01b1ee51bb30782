"""Degenerate polygons: collinear and duplicated vertices, zero-area slivers, non-planar quads,
bow-ties, concave polygons, 1,000 vertices, long thin triangles (docs/stability.md).

Each polygon stands in the plane y = 0, seen head-on with ambient light only, so a correct
renderer shows it as one flat colour exactly on the pixels whose centre ray meets it (the
even-odd rule for self-intersecting outlines). That set is computed here from the camera
contract (conftest.screen_reference); pixels within 1e-9 of an edge may go either way.
"""

import math

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    assert_finite,
    material,
    mesh,
    render,
    scene,
    screen_reference,
)

from raytree_core.accel.brute_force import BruteForce
from raytree_core.accel.culling import CullingCounters
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays

COLOUR = (0.25, 0.5, 0.75)


def flat_scene(outline_xz, depth_y=None, width=32, height=24):
    ys = depth_y if depth_y is not None else [0.0] * len(outline_xz)
    verts = [(x, y, z) for (x, z), y in zip(outline_xz, ys, strict=True)]
    return scene(
        [mesh(verts)],
        [material(ka=1.0, color=COLOUR)],
        eye=(0, -5, 0),
        look_at=(0, 0, 0),
        up=(0, 0, 1),
        fov=60,
        width=width,
        height=height,
    )


def regular(n, r, phase=0.0):
    a = phase + 2 * np.pi * np.arange(n) / n
    return list(zip(r * np.cos(a), r * np.sin(a), strict=True))


def star(points=5, r_out=1.4, r_in=0.5):
    a = np.pi / 2 + np.pi * np.arange(2 * points) / points
    r = np.where(np.arange(2 * points) % 2 == 0, r_out, r_in)
    return list(zip(r * np.cos(a), r * np.sin(a), strict=True))


def thin_wedge():
    """A triangle 3.6 long and 4e-6 wide at its widest (aspect 1e6), its apex line exactly on
    the height of pixel row 7's centres, so it covers that row's centres and no other."""
    t = math.tan(math.radians(60) / 2)
    z = (1 - (7 + 0.5) / 24 * 2) * t * 24 / 32 * 5
    return [(-1.8, z), (1.8, z - 2e-6), (1.8, z + 2e-6)]


SQUARE = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
CASES = {
    "square": SQUARE,
    "duplicated-vertices": [(-1, -1), (1, -1), (1, -1), (1, 1), (-1, 1), (-1, 1), (-1, -1)],
    "collinear-vertices": [(-1, -1), (0, -1), (1, -1), (1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0)],
    "bow-tie": [(-1, -1), (1, 1), (1, -1), (-1, 1)],
    "concave-L": [(-1.5, -1), (1.5, -1), (1.5, 0), (0, 0), (0, 1.2), (-1.5, 1.2)],
    "star": star(),
    "1000-gon": regular(1000, 1.3, 0.1),
    "thin-triangle": thin_wedge(),
}


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("case", list(CASES))
def test_01_pixels_shown_are_those_inside_the_outline(case, algorithm):
    outline = CASES[case]
    sc = flat_scene(outline)
    r = render(sc, algorithm)
    assert_finite(r)
    assert r.stats["degenerate_faces_skipped"] == 0
    want, sure = screen_reference(sc["camera"], outline)
    got = r.polygon_ids >= 0
    assert want[sure].any()
    np.testing.assert_array_equal(got[sure], want[sure])
    np.testing.assert_allclose(r.image[got], np.broadcast_to(COLOUR, r.image[got].shape), 1e-6)
    np.testing.assert_array_equal(r.image[~got], 0.0)
    if case == "thin-triangle":
        assert got[7].sum() >= 20 and got.sum() == got[7].sum()


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_02_non_planar_quad_covers_its_outline_seen_from_the_eye(algorithm):
    # Two opposite corners pushed 0.3 away from the eye: the quad is drawn on its fitted
    # (Newell) plane over the outline of its vertices as the eye sees them, without holes.
    ys = [0.0, 0.3, 0.0, 0.3]
    sc = flat_scene(SQUARE, ys)
    r = render(sc, algorithm)
    assert_finite(r)
    seen = [(x * 5 / (5 + y), z * 5 / (5 + y)) for (x, z), y in zip(SQUARE, ys, strict=True)]
    want, sure = screen_reference(sc["camera"], seen)
    got = r.polygon_ids >= 0
    np.testing.assert_array_equal(got[sure], want[sure])
    np.testing.assert_allclose(r.image[got], np.broadcast_to(COLOUR, r.image[got].shape), 1e-6)


def test_03_zero_area_slivers_are_skipped_counted_and_change_nothing():
    ref = render(flat_scene(SQUARE))
    sc = flat_scene(SQUARE)
    slivers = [
        [(-2, 0, -2), (0, 0, 0), (2, 0, 2)],  # collinear
        [(-1, 0, 0.5), (1, 0, 0.5), (1, 0, 0.5)],  # two distinct vertices
        [(-1, 0, -0.5), (1, 0, -0.5), (0, 0, -0.5 + 1e-20)],  # area at rounding level
        [(-1, 0, 0.25), (1, 0, 0.25), (0, 0, 0.25), (-1, 0, 0.25)],  # all on one line
    ]
    sc["meshes"] += [mesh(s, name=f"sliver{k}") for k, s in enumerate(slivers)]
    r = render(sc)
    assert r.stats["degenerate_faces_skipped"] == 4
    assert "4 degenerate face(s) skipped" in r.stats["warnings"][0]
    np.testing.assert_array_equal(r.image, ref.image)
    np.testing.assert_array_equal(r.polygon_ids, ref.polygon_ids)


def test_04_secondary_rays_through_a_1000_gon():
    # In ray space (test d for secondary and shadow rays): the 1000-gon of radius 1.3 holds
    # its inscribed disc (radius 1.3 cos(pi/1000)) and nothing beyond its circumscribed one.
    n = 1000
    verts = np.array([(x, 0.0, z) for x, z in regular(n, 1.3, 0.1)])
    polys = Polygons.from_meshes([verts], [[list(range(n))]], [[0]])
    rng = np.random.default_rng(7)
    ang = rng.uniform(0, 2 * np.pi, 400)
    rad = np.concatenate([rng.uniform(0, 1.3 * math.cos(math.pi / n) * 0.999999, 200)])
    rad = np.concatenate([rad, rng.uniform(1.3 * 1.000001, 2.0, 200)])
    target = np.stack([rad * np.cos(ang), np.zeros(400), rad * np.sin(ang)], axis=1)
    origin = np.array([0.3, -3.0, 0.2])
    d = target - origin
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = Rays.make(origin, d, tmax=np.full(400, 10.0))
    S = BruteForce(polys).transmittance(rays, np.zeros(1), CullingCounters())
    np.testing.assert_array_equal(S[:200], 0.0)
    np.testing.assert_array_equal(S[200:], 1.0)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_05_a_scene_of_degenerate_faces_only_renders_the_background(algorithm):
    sc = flat_scene([(-1, -1), (0, 0), (1, 1)])  # collinear: no polygon is left
    sc["background"] = [0.1, 0.2, 0.3]
    r = render(sc, algorithm)
    assert r.stats["degenerate_faces_skipped"] == 1
    assert (r.polygon_ids == -1).all()
    np.testing.assert_array_equal(
        r.image, np.broadcast_to(np.float32([0.1, 0.2, 0.3]), r.image.shape)
    )
