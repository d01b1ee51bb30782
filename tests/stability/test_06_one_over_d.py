"""The 1/D combination as D goes to 0: touching polygons, a concave corner, a mirror facing a
wall at 1e-6 (docs/stability.md).

The paper divides a child's colour by the distance D between the two hit points; the core
divides by max(D, min_distance), min_distance = 1 scene unit by default (raytree.py), so every
child's share is at most ks / min_distance (or kt / min_distance) of its colour and a tree of
depth k is bounded by a geometric sum. With min_distance set tiny the paper's formula holds and
the output, large, stays finite.
"""

import math

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    assert_finite,
    box,
    material,
    mesh,
    pixel_directions,
    quad,
    render,
    scene,
)

GAP = 1e-6


def gap_scene(depth, ks_wall, **extra):
    """A mirror (z = 0, facing up) and a wall 1e-6 above it (facing down), the eye half-way,
    looking down at 45 degrees: every pixel sees the mirror; its ray bounces between the two."""
    mats = [
        material("mirror", (1, 1, 1), ka=0.1, ks=0.9, shininess=1e3),
        material("wall", (0.5, 0.5, 0.5), ka=1.0, ks=ks_wall, shininess=1e3),
    ]
    big = 1e3
    mirror = mesh(quad((0, 0, 0), (big, 0, 0), (0, big, 0)), mat=0, name="mirror")
    wall = mesh(quad((0, 0, GAP), (0, big, 0), (big, 0, 0)), mat=1, name="wall")
    eye = (0, 0, GAP / 2)
    return scene(
        [mirror, wall],
        mats,
        eye=eye,
        look_at=(0, 1, GAP / 2 - 1),
        fov=40,
        width=24,
        height=18,
        max_depth=depth,
        **extra,
    )


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_01_mirror_facing_a_wall_at_1e_6_is_bounded_by_the_guard(algorithm):
    # D = 1e-6 / cos(incidence) < 1 at every bounce: each child is divided by 1, so the pixel
    # is L_m + 0.9 (L_w + ks_w (L_m + 0.9 (L_w + ...))) down the 10 levels, the same everywhere.
    r = render(gap_scene(10, 0.5), algorithm)
    assert_finite(r)
    Lm, Lw = 0.1, 0.5
    expect, coef = 0.0, 1.0
    for k in range(10):
        expect += coef * (Lm if k % 2 == 0 else Lw)
        coef *= 0.9 if k % 2 == 0 else 0.5
    assert (r.polygon_ids == 0).all()
    np.testing.assert_allclose(r.image[..., 0], expect, rtol=1e-6)
    assert r.stats["rays"]["reflected"] == 9 * r.stats["rays"]["primary"]


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_02_tiny_guard_gives_the_papers_one_over_d(algorithm):
    # min_distance 1e-12: one bounce (depth 2), C = L_m + 0.9 * L_w / D, D = 1e-6 / cos(i),
    # cos(i) from the pixel's direction: up to 0.9 * 0.5 * 1e6 = 4.5e5, finite in float32.
    sc = gap_scene(2, 0.0, min_distance=1e-12)
    r = render(sc, algorithm)
    assert_finite(r)
    cos_i = -pixel_directions(sc["camera"])[..., 2]
    expect = 0.1 + 0.9 * 0.5 * cos_i / GAP
    rtol = 1e-5 if algorithm == "A" else 2e-2  # B blends a smooth cos(i)
    np.testing.assert_allclose(r.image[..., 0], expect, rtol=rtol)


def corner_scene(depth):
    """A mirror floor and a mirror wall meeting at a right angle along y = 0: a concave corner
    where D goes to 0 at every bounce near the edge."""
    mats = [material("mirror", (1, 1, 1), ka=0.1, ks=0.9, shininess=1e3)]
    floor = mesh(quad((0, -1, 0), (2, 0, 0), (0, 1, 0)), name="floor")
    wall = mesh(quad((0, 0, 1), (0, 0, 1), (2, 0, 0)), name="wall")  # y = 0, facing -y
    return scene(
        [floor, wall], mats, eye=(0.3, -3, 1.2), look_at=(0, 0, 0), max_depth=depth, width=32
    )


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("depth", [2, 10])
def test_03_concave_corner_stays_bounded(algorithm, depth):
    r = render(corner_scene(depth), algorithm)
    assert_finite(r)
    bound = 0.1 * sum(0.9**k for k in range(depth))  # every D clamped to >= 1
    seen = r.polygon_ids >= 0
    assert seen.sum() > 300
    assert r.image.max() <= bound * (1 + 1e-6)
    assert r.image[seen].min() >= 0.1 * (1 - 1e-6)  # the local colour, at least


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_04_box_touching_a_mirror_floor_stays_bounded(algorithm):
    # The box stands on the mirror: reflections of its faces near the contact line have D -> 0.
    bv, bf = box((0, 0, 0.5), 0.5)
    mats = [
        material("mirror", (1, 1, 1), ka=0.1, ks=0.9, shininess=1e3),
        material("box", (0.2, 0.6, 0.9), ka=1.0),
    ]
    floor = mesh(quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), mat=0)
    sc = scene([floor, mesh(bv, bf, 1)], mats, eye=(1.5, -4, 1.5), look_at=(0, 0, 0.3), max_depth=2)
    r = render(sc, algorithm)
    assert_finite(r)
    # mirror pixels: 0.1 + 0.9 * (box colour) / max(D, 1) <= 0.1 + 0.9 * 0.9 (blue channel)
    assert r.image[..., 2].max() <= max(0.9, 0.1 + 0.9 * 0.9) * (1 + 1e-6)
    assert math.isclose(float(r.image[..., 2][r.polygon_ids == 0].max()), 0.1 + 0.81, rel_tol=1e-5)
