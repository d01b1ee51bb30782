"""Optics: IOR 1, 1.0001, 2.5 and 10; total internal reflection; normal and grazing incidence;
kt = 1; ks + kt > 1; depth 1, 2 and 10 between two facing mirrors (docs/stability.md).

Expected values come from Snell's law in its tangential form (the component of the direction
along the surface is multiplied by n_incident / n_transmitted) applied by hand, and from the
ray tree's recursion written out per case. Every D is below the default min_distance of 1, so
each child's colour is divided by exactly 1.
"""

import math

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    assert_finite,
    grid,
    material,
    mesh,
    pixel_directions,
    point_light,
    quad,
    render,
    scene,
)

from raytree_core.geometry.rays import refract

CELL = 0.25  # checker cell of the wall
WHITE, BLUE = (1.0, 1.0, 1.0), (0.1, 0.2, 0.9)


def checker_wall(y=0.0, n=16):
    """A wall in the plane y facing -y, of n x n squares of side CELL, alternating colours."""
    size = n * CELL / 2
    verts, faces = grid(n, size)
    verts = [(x, y, z) for x, z, _ in verts]  # grid's (x, y) -> (x, z)
    faces = [f[::-1] for f in faces]  # facing -y
    mats = [((k // n) + (k % n)) % 2 for k in range(n * n)]
    return {"name": "wall", "vertices": verts, "faces": faces, "material": mats}


def checker_colour(x, z):
    k = (np.floor((x + 2.0) / CELL) + np.floor((z + 2.0) / CELL)).astype(int) % 2
    return np.where(k[..., None] == 0, WHITE, BLUE)


def near_checker_edge(x, z, tol=1e-6):
    fx, fz = (x + 2.0) / CELL, (z + 2.0) / CELL
    return (np.abs(fx - np.round(fx)) < tol) | (np.abs(fz - np.round(fz)) < tol)


def slab_scene(ior, kt=1.0, thickness=0.2, depth=3):
    """A pane of glass [-0.6, -0.6 + thickness] in y before the checker wall at y = 0: its front
    face faces the eye (-y), its back face faces +y (outward, so rays leave through it)."""
    front = mesh(quad((0, -0.6, 0), (1.5, 0, 0), (0, 0, 1.5)), mat=2, name="front")
    back_y = -0.6 + thickness
    back = mesh(quad((0, back_y, 0), (0, 0, 1.5), (1.5, 0, 0)), mat=2, name="back")
    mats = [
        material("white", WHITE, ka=1.0),
        material("blue", BLUE, ka=1.0),
        material("glass", (1, 1, 1), kt=kt, ior=ior),
    ]
    return scene(
        [checker_wall(), front, back],
        mats,
        eye=(0.05, -5, 0.03),
        look_at=(0.05, 0, 0.03),
        fov=30,
        width=32,
        height=24,
        max_depth=depth,
    )


def through_slab(cam, ior, thickness):
    """Where each pixel ray meets the wall (y = 0) after crossing the pane by Snell's law."""
    d = pixel_directions(cam)
    eye = np.asarray(cam["eye"])
    tan_d = d[..., [0, 2]] / d[..., 1:2]  # straight line: lateral move per unit of y
    t_tan = d[..., [0, 2]] / ior  # inside: tangential part divided by the index
    t_y = np.sqrt(1 - (t_tan**2).sum(-1, keepdims=True))
    hit = eye[[0, 2]] + tan_d * (0 - eye[1]) + thickness * (t_tan / t_y - tan_d)
    return hit[..., 0], hit[..., 1]


@pytest.mark.parametrize("ior", [1.0, 1.0001, 2.5, 10.0])
def test_01_checker_seen_through_a_pane_shifts_by_snell(ior):
    sc = slab_scene(ior)
    r = render(sc, "A")
    assert_finite(r)
    x, z = through_slab(sc["camera"], ior, 0.2)
    expect = checker_colour(x, z)  # kt * kt = 1, D < 1 twice: the wall's colour itself
    glass = r.polygon_ids == 256
    sure = glass & ~near_checker_edge(x, z)
    assert sure.sum() > 400
    np.testing.assert_allclose(r.image[sure], expect[sure], rtol=1e-6)
    if ior == 1.0:  # no bending at all: the image is the wall's without the pane
        sc0 = slab_scene(ior)
        sc0["meshes"] = sc0["meshes"][:1]
        np.testing.assert_array_equal(r.image, render(sc0, "A").image)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("ior", [1.0, 10.0])
def test_02_uniform_wall_through_a_pane_for_every_algorithm(algorithm, ior):
    sc = slab_scene(ior, kt=0.5)
    sc["meshes"][0]["material"] = 0  # a white wall
    r = render(sc, algorithm)
    assert_finite(r)
    glass = r.polygon_ids == 256
    assert glass.sum() > 400
    np.testing.assert_allclose(r.image[glass], 0.25, rtol=1e-6)  # kt^2 * white


def test_03_normal_and_grazing_incidence_give_unit_directions_without_nan():
    n = np.array([[0.0, 0.0, 1.0]])
    for ior in (1.0, 1.0001, 2.5, 10.0):
        eta = np.array([1 / ior])
        t, tir = refract(np.array([[0.0, 0, -1]]), n, eta)  # along the normal: no bending
        np.testing.assert_array_equal(t, [[0.0, 0, -1]])
        assert not tir.any()
        # grazing: 1e-12 rad above the surface, entering: sin(theta_t) = 1 / ior
        a = 1e-12
        d = np.array([[math.cos(a), 0, -math.sin(a)]])
        t, tir = refract(d, n, eta)
        assert np.isfinite(t).all() and not tir.any()
        assert math.isclose(np.linalg.norm(t), 1.0, rel_tol=1e-12)
        assert math.isclose(t[0, 0], math.cos(a) / ior, rel_tol=1e-9)
        # the same grazing ray leaving the material: total internal reflection, unless ior 1
        t, tir = refract(d, n, np.array([ior]))
        assert bool(tir[0]) == (ior > 1.0)
        assert np.isfinite(t).all()


def tir_scene(ks=0.0):
    """The eye behind a big glass polygon (its normal points away): every pixel ray meets it
    from the inside of the material and leaves only where sin(i) < 1 / 1.5."""
    mats = [material("glass", (1, 1, 1), kt=1.0, ks=ks, ior=1.5), material("wall", WHITE, ka=1.0)]
    pane = mesh(quad((0, 0, 0), (0, 0, 30), (30, 0, 0)), mat=0, name="pane")  # normal +y
    wall = mesh(quad((0, 0.5, 0), (200, 0, 0), (0, 0, 200)), mat=1, name="wall")
    return scene(
        [pane, wall], mats, eye=(0, -1, 0), look_at=(0.8, 0, 0), fov=90, width=32, height=24
    )


def test_04_total_internal_reflection_where_snell_says():
    sc = tir_scene()
    sc["max_depth"] = 2
    r = render(sc, "A")
    assert_finite(r)
    d = pixel_directions(sc["camera"])
    sin_i = np.hypot(d[..., 0], d[..., 2])  # the pane's normal is y
    tir = sin_i > 1 / 1.5
    assert (r.polygon_ids == 0).all()  # the pane fills the view
    assert 50 < tir.sum() < 24 * 32 - 50
    assert r.stats["total_internal_reflections"] == tir.sum()
    # trapped pixels show nothing (no local colour, no transmitted child); the others the wall
    # 0.5 beyond, at D = 0.5 / cos(theta_t), sin(theta_t) = 1.5 sin(i), divided by max(D, 1)
    np.testing.assert_array_equal(r.image[tir], 0.0)
    cos_t = np.sqrt(np.maximum(0.0, 1 - (1.5 * sin_i) ** 2))
    D = 0.5 / np.where(tir, 1.0, cos_t)
    np.testing.assert_allclose(r.image[~tir][:, 0], 1 / np.maximum(D, 1)[~tir], rtol=1e-6)


def test_05_adaptive_b_resolves_the_critical_angle_like_a():
    sc = tir_scene()
    sc["max_depth"] = 2
    sc["coherence"] = "polygon"  # the paper's cells (the surface cells blend the 1/D fall-off)
    a, b = render(sc, "A"), render(sc, "B-adaptive")
    np.testing.assert_array_equal(b.image, a.image)
    plain = render(sc, "B")
    assert_finite(plain)
    assert plain.image.min() >= 0 and plain.image.max() <= 1 + 1e-6


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_06_kt_one_casts_no_shadow(algorithm):
    gv, gf = grid(4, 2.0)
    sheet = mesh(quad((0, 0, 1.5), (1.5, 0, 0), (0, 1.5, 0)), mat=1, name="sheet")
    mats = [material("floor", kd=1.0), material("clear", kt=1.0)]
    base = dict(eye=(0, -4, 1.0), look_at=(0, 0, 0), lights=[point_light((0.2, 0.1, 4))])
    with_sheet = render(scene([mesh(gv, gf), sheet], mats, **base), algorithm)
    without = render(scene([mesh(gv, gf)], mats, **base), algorithm)
    floor = without.polygon_ids >= 0
    np.testing.assert_array_equal(with_sheet.image[floor], without.image[floor])


def facing_panes(depth, ks, kt):
    """Two parallel panes 0.1 apart (ior 1), the eye before the first: each pixel's tree is a
    chain: the front pane transmits to the back one, which reflects to the front one from
    behind, and so on (the other children leave the scene)."""
    mats = [material("pane", (1, 1, 1), ka=0.1, ks=ks, kt=kt, shininess=1e6)]
    p1 = mesh(quad((0, 0, 0), (1e3, 0, 0), (0, 0, 1e3)), name="p1")
    p2 = mesh(quad((0, 0.1, 0), (1e3, 0, 0), (0, 0, 1e3)), name="p2")
    return scene([p1, p2], mats, eye=(0, -2, 0), look_at=(0, 0, 0), fov=40, max_depth=depth)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("depth", [1, 2, 10])
def test_07_ks_plus_kt_above_one_between_facing_panes(algorithm, depth):
    ks = kt = 0.9
    r = render(facing_panes(depth, ks, kt), algorithm)
    assert_finite(r)
    expect, coef = 0.0, 1.0
    for k in range(depth):  # C = L + kt (L + ks (L + ks (...)))
        expect += coef * 0.1
        coef *= kt if k == 0 else ks
    np.testing.assert_allclose(r.image, expect, rtol=1e-6)
    rays = r.stats["rays"]
    assert rays["reflected"] == rays["transmitted"] == (depth - 1) * rays["primary"]
    if algorithm == "A":
        assert rays["primary"] == 32 * 24


def two_mirrors(depth):
    mats = [material("m1", (1, 1, 1), ka=0.2, ks=0.8, shininess=1e6)]
    mats.append(material("m2", (1, 1, 1), ka=0.6, ks=0.5, shininess=1e6))
    a = mesh(quad((0, 0, 0), (1e3, 0, 0), (0, 0, 1e3)), mat=0, name="m1")
    b = mesh(quad((0, -0.5, 0), (0, 0, 1e3), (1e3, 0, 0)), mat=1, name="m2")
    return scene([a, b], mats, eye=(0, -0.25, 0), look_at=(0.05, 0, 0.02), fov=60, max_depth=depth)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("depth", [1, 2, 10])
def test_08_depth_between_two_facing_mirrors_ends_with_the_predicted_rays(algorithm, depth):
    r = render(two_mirrors(depth), algorithm)
    assert_finite(r)
    expect, coef = 0.0, 1.0
    for k in range(depth):  # C = L1 + ks1 (L2 + ks2 (L1 + ...)), every D < 1
        expect += coef * (0.2 if k % 2 == 0 else 0.6)
        coef *= 0.8 if k % 2 == 0 else 0.5
    np.testing.assert_allclose(r.image, expect, rtol=1e-6)
    rays = r.stats["rays"]
    assert rays["reflected"] == (depth - 1) * rays["primary"]
    assert rays["transmitted"] == rays["shadow"] == 0
    if algorithm == "A":
        assert rays["primary"] == 32 * 24
