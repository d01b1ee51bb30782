"""Coplanar overlapping polygons (z-fighting): one deterministic choice, no noise pattern
(docs/stability.md).

Two polygons in one plane, overlapping, of different colours. Their plane distances differ by
rounding only; the core treats hits within their error bounds as a tie and gives the pixel to
the polygon listed first (search.nearest_per_key). So the overlap must be one colour, the
first polygon's, for primary and for reflected rays, at the origin and far from it.
"""

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    assert_finite,
    material,
    mesh,
    pixel_directions,
    point_light,
    render,
    scene,
    transformed,
)

RED, GREEN = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


R = rotation((1, 2, 3), 0.7)  # a plane in general position: every coordinate rounds


def overlap_scene(first="red", offset=(0, 0, 0)):
    # In the plane's own frame (u, v): a square and an octagon, overlapping in the middle.
    sq = [(-1.5, -1), (0.5, -1), (0.5, 1), (-1.5, 1)]
    octo = [(0.5 + np.cos(a), np.sin(a)) for a in np.arange(8) * np.pi / 4 + np.pi / 8]
    octo = [(x - 0.3, y * 1.1) for x, y in octo]

    def place(pts):
        return [list(R @ np.array([x, 0.0, z])) for x, z in pts]

    meshes = [mesh(place(sq), mat=0, name="red"), mesh(place(octo), mat=1, name="green")]
    if first == "green":
        meshes = meshes[::-1]
    mats = [material("red", RED, ka=1.0), material("green", GREEN, ka=1.0)]
    eye = R @ np.array([0.2, -5.0, 0.1])
    s = scene(meshes, mats, eye=eye, look_at=R @ np.zeros(3), up=R @ np.array([0, 0, 1.0]))
    return transformed(s, offset=offset)


def overlap_mask(ids_red, ids_green):
    """Pixels of the overlap: seen as red when red is first and as green when green is."""
    return (ids_red >= 0) & (ids_green >= 0)


def assert_one_choice(img_red_first, img_green_first, scale=1.0):
    """Each image is made of pure red, pure green (times ``scale``) and background; swapping
    the order turns the whole overlap, and only it, from one colour to the other."""

    def is_(img, c):
        return np.isclose(img, np.float32(c) * np.float32(scale), rtol=1e-6, atol=0).all(axis=-1)

    a, b = img_red_first, img_green_first
    red, green, red_b, green_b = is_(a, RED), is_(a, GREEN), is_(b, RED), is_(b, GREEN)
    bg = (a == 0).all(axis=-1)
    assert (red | green | bg).all() and (red_b | green_b | bg).all()
    overlap = red & green_b
    assert overlap.sum() > 20
    np.testing.assert_array_equal(red & ~overlap, red_b)
    np.testing.assert_array_equal(green_b & ~overlap, green)
    # the overlap is one solid region: its rows are runs without holes
    for row in overlap:
        cols = np.nonzero(row)[0]
        if len(cols):
            assert cols[-1] - cols[0] + 1 == len(cols)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("offset", [(0, 0, 0), (1e7, 3e6, -2e6)], ids=["origin", "1e7"])
def test_01_overlap_is_the_first_polygons_colour_everywhere(algorithm, offset):
    a = render(overlap_scene("red", offset), algorithm)
    b = render(overlap_scene("green", offset), algorithm)
    assert_finite(a)
    assert_one_choice(a.image, b.image)


def mirror_scene(first):
    """A mirror 3 units in front of the pair, the eye between them looking at the mirror: the
    reflected rays meet the overlap."""
    s = overlap_scene(first)
    c = R @ np.array([0, -3.0, 0])
    u, v = R @ np.array([1.0, 0, 0]), R @ np.array([0, 0, 1.0])
    mirror = [list(c + 2.5 * (a * u + b * v)) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    s["materials"].append(material("mirror", (1, 1, 1), ks=1.0, shininess=1e6))
    s["meshes"].append(mesh(mirror, mat=2, name="mirror"))
    s["camera"]["eye"] = list(R @ np.array([0.1, -1.0, 0.05]))
    s["camera"]["look_at"] = list(c)
    s["max_depth"] = 2
    s["min_distance"] = 10.0  # D < 10 everywhere: each reflected colour divided by 10
    return s


# Plain B blends the reflected image between its cell corners (the paper's design: edges seen
# in a mirror fall inside cells), so its mirror shows red-green mixtures at the overlap's edges
# whatever the tie rule; adaptive B splits those cells and must show the tie like A.
@pytest.mark.parametrize("algorithm", ["A", "B-adaptive"])
def test_02_reflected_rays_settle_the_tie_the_same_way(algorithm):
    a, b = render(mirror_scene("red"), algorithm), render(mirror_scene("green"), algorithm)
    assert_finite(a)
    assert (a.polygon_ids == 2).all()  # the mirror fills the view
    assert_one_choice(a.image, b.image, scale=0.1)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("offset", [(0, 0, 0), (1e7, 3e6, -2e6)], ids=["origin", "1e7"])
def test_03_coplanar_polygons_do_not_shadow_each_other(algorithm, offset):
    # Lit by a point light in front: a shadow ray leaving one polygon meets its coplanar
    # partner at t ~ 0, within the error bound: never a blocker. Every pixel shows the paper's
    # kd N.L of the polygon that won it, from the plane's hit point worked out here.
    s = overlap_scene("red", offset)
    for m in s["materials"]:
        m["ka"], m["kd"] = 0.0, 1.0
    light = R @ np.array([1.0, -3.0, 2.0]) + np.asarray(offset)
    s["lights"] = [point_light(light)]
    r = render(s, algorithm)
    assert_finite(r)
    n = R @ np.array([0, -1.0, 0])  # towards the eye
    eye = np.asarray(s["camera"]["eye"])
    d = pixel_directions(s["camera"])
    p0 = R @ np.zeros(3) + np.asarray(offset)
    t = ((p0 - eye) @ n) / (d @ n)
    p = eye + t[..., None] * d
    to_l = light - p
    nl = (to_l @ n) / np.linalg.norm(to_l, axis=-1)
    red = r.polygon_ids == 0
    green = r.polygon_ids == 1
    assert red.sum() > 100 and green.sum() > 20
    if algorithm == "A":
        np.testing.assert_allclose(r.image[red][:, 0], nl[red], rtol=1e-6)
        np.testing.assert_allclose(r.image[green][:, 1], nl[green], rtol=1e-6)
    # no speckle: nowhere is a pixel dark (shadowed) or of the other polygon's colour
    assert (r.image[red][:, 0] > 0.5 * nl[red]).all() and (r.image[red][:, 1] == 0).all()
