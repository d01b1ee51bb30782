"""Algorithm B and adaptive B (section 4.2)."""

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core import render
from raytree_core.algorithms.algorithm_b import DEFAULT_TOLERANCE, blend, blend_cells


def test_01_blend_formula_on_one_cell():
    c1, c2, c3, c4 = (np.array(c, float) for c in ([1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]))
    # (1-u)[(1-w)C1 + w C3] + u[(1-w)C2 + w C4] at u = 1/4, w = 1/2:
    # 3/4 * (1/2, 0, 1/2) + 1/4 * (1/2, 1, 1/2) = (1/2, 1/4, 1/2)
    np.testing.assert_array_equal(blend(c1, c2, c3, c4, 0.25, 0.5), [0.5, 0.25, 0.5])
    for (u, w), c in {(0, 0): c1, (1, 0): c2, (0, 1): c3, (1, 1): c4}.items():
        np.testing.assert_array_equal(blend(c1, c2, c3, c4, u, w), c)


def test_01b_every_pixel_of_a_cell_gets_the_blend_formula_exactly(rng):
    """blend_cells (all pixels at once, in two steps) gives the numbers of blend, the paper's
    formula, bit for bit: on random cells of every shape, one pixel wide or high included."""
    cells, cell, dy, dx = [], [], [], []
    for k, (h, w) in enumerate([(4, 4), (1, 4), (4, 1), (1, 1), (3, 5), (2, 2), (7, 3)]):
        cells.append([0, 10, 10 + h - 1, 20, 20 + w - 1])
        yy, xx = np.mgrid[0:h, 0:w]
        cell += [k] * (h * w)
        dy += list(yy.ravel())
        dx += list(xx.ravel())
    cells, cell, dy, dx = (np.array(a) for a in (cells, cell, dy, dx))
    colour = rng.uniform(0, 2, size=(4, len(cells), 3))
    got = blend_cells(colour, cells, cell, (dy, dx)).T
    span_y = cells[cell, 2] - cells[cell, 1]
    span_x = cells[cell, 4] - cells[cell, 3]
    u = np.where(span_x > 0, dx / np.maximum(span_x, 1), 0.0)
    w = np.where(span_y > 0, dy / np.maximum(span_y, 1), 0.0)
    c1, c2, c3, c4 = colour[:, cell]
    np.testing.assert_array_equal(got, blend(c1, c2, c3, c4, u, w))
    # a corner pixel is its corner's colour
    corner = (dx == 0) & (dy == 0)
    np.testing.assert_array_equal(got[corner], colour[0, cell[corner]])


WALL = quad("wall", [(-50, 5, -50), (50, 5, -50), (50, 5, 50), (-50, 5, 50)])


@pytest.mark.parametrize("n", [2, 4, 8])
def test_02_one_polygon_over_the_whole_image_takes_four_rays_per_cell(n):
    spec = scene(
        [WALL],
        [material(ka=1)],
        eye=(0, 0, 0),
        look_at=(0, 1, 0),
        width=48,
        height=32,
        ambient=(0.3, 0.3, 0.3),
    )
    spec["coherence"] = "polygon"  # the paper's cells, one polygon each
    a = render(spec, "A")
    b = render(spec, "B", mesh=n)
    assert a.stats["rays"]["primary"] == 48 * 32
    # 48 x 32 pixels in (48 / n) x (32 / n) cells, four corner rays each: the paper's n^2 / 4
    assert b.stats["rays"]["primary"] == 4 * (48 // n) * (32 // n)
    assert a.stats["rays"]["primary"] / b.stats["rays"]["primary"] == n * n / 4
    assert b.stats["primary_rays_saved"] == 48 * 32 - 4 * (48 // n) * (32 // n)


def flat_scene(width=37, height=29):
    """Polygons of one flat colour each (ambient light only), some smaller than a cell, some
    cut by the image's borders."""
    mats = [
        material(f"m{k}", color=c, ka=1.0, kd=0.0)
        for k, c in enumerate([(0.9, 0.1, 0.1), (0.1, 0.9, 0.1), (0.1, 0.1, 0.9), (0.7, 0.7, 0.2)])
    ]
    meshes = [
        quad("back", [(-3, 4, -3), (3, 4, -3), (3, 4, 3), (-3, 4, 3)], 0),
        quad("tiny", [(0.0, 0, 0.0), (0.3, 0, 0.0), (0.3, 0, 0.25), (0.0, 0, 0.25)], 1),
        {
            "name": "tri",
            "vertices": [[-1.5, 1, -1], [-0.2, 1, -0.9], [-1.0, 1, 0.2]],
            "faces": [[0, 1, 2]],
            "material": 2,
        },
        quad("border", [(1.0, 0.5, -5), (9, 0.5, -5), (9, 0.5, -0.8), (1.0, 0.5, -0.8)], 3),
    ]
    return scene(
        meshes,
        mats,
        eye=(0, -4, 0),
        look_at=(0, 0, 0),
        fov=60,
        width=width,
        height=height,
        ambient=(1, 1, 1),
        background=(0, 0, 0),
    )


@pytest.mark.parametrize("n", [2, 3, 4, 7, 8])
@pytest.mark.parametrize("algorithm", ["B", "B-adaptive"])
def test_03_b_equals_a_on_flat_colours_and_leaves_no_pixel_uncoloured(n, algorithm):
    spec = flat_scene()
    a = render(spec, "A")
    b = render(spec, algorithm, mesh=n)
    np.testing.assert_array_equal(a.polygon_ids, b.polygon_ids)
    tiny = a.polygon_ids == 1
    assert 0 < tiny.sum() < n * n or n <= 3  # the tiny polygon is smaller than a cell
    np.testing.assert_allclose(b.image, a.image, atol=1e-12)
    seen = a.polygon_ids >= 0
    assert (b.image[seen].max(axis=1) > 0).all()  # every visible pixel got its colour


def shadow_scene():
    floor = quad("floor", [(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)])
    # a blocker that shadows the floor's half x < 0.3 from the light above
    blocker = quad("blocker", [(-30, -30, 3), (0.3 / 2, -30, 3), (0.3 / 2, 30, 3), (-30, 30, 3)])
    return scene(
        [floor, blocker],
        [material(ka=1.0, kd=0.8, color=(0.8, 0.8, 0.8))],
        [point_light((0, 0, 6))],
        eye=(0, -5, 2.5),
        look_at=(0, 0, 0),
        fov=50,
        width=64,
        height=48,
        ambient=(0.1, 0.1, 0.1),
    )


def test_04_adaptive_refines_across_a_shadow_edge_and_leaves_flat_areas_alone():
    spec = shadow_scene()
    spec["coherence"] = "polygon"  # the paper's cells, which interpolate across shadow edges
    a = render(spec, "A")
    b = render(spec, "B", mesh=8)
    ad = render(spec, "B-adaptive", mesh=8)
    err_b = np.abs(b.image - a.image).max()
    err_ad = np.abs(ad.image - a.image).max()
    # B interpolates across the shadow's edge: light leaks by a large part of the lit value
    assert err_b > 0.2
    # A straight edge in a cell always separates its corners (the cell is convex), so adaptive
    # B splits every cell the edge crosses down to 2 x 2 pixels, where every pixel is a corner:
    # what is left is interpolation error in smooth light, below the colour tolerance.
    assert err_ad <= DEFAULT_TOLERANCE
    in_shadow = (a.image[..., 0] < 0.1 + 1e-9) & (a.polygon_ids == 0)
    np.testing.assert_allclose(ad.image[in_shadow], a.image[in_shadow], atol=1e-12)
    # the flat shadowed area is left in big cells: far fewer rays than A
    assert ad.stats["rays"]["primary"] < 0.5 * a.stats["rays"]["primary"]
    assert ad.stats["rays"]["primary"] > b.stats["rays"]["primary"]


def test_05_mesh_one_is_algorithm_a_and_bad_mesh_is_refused():
    spec = shadow_scene()
    a = render(spec, "A")
    b1 = render(spec, "B", mesh=1)
    np.testing.assert_array_equal(a.image, b1.image)
    assert b1.stats["rays"] == a.stats["rays"]
    for bad in (0, -2, 2.5, True):
        with pytest.raises(ValueError, match="mesh"):
            render(spec, "B", mesh=bad)


@pytest.mark.parametrize("algorithm", ["B", "B-adaptive"])
def test_06_a_mesh_larger_than_the_image_is_one_cell_per_polygon(algorithm):
    """Cells are cut at their polygon's envelope, so any mesh at least the image's size makes
    one cell per polygon: a huge n (past 32-bit integers) gives that same image."""
    spec = shadow_scene()
    spec["coherence"] = "polygon"  # the paper's cells, one polygon each
    side = max(spec["camera"]["width"], spec["camera"]["height"])
    whole = render(spec, algorithm, mesh=side)
    huge = render(spec, algorithm, mesh=10**12)
    np.testing.assert_array_equal(huge.image, whole.image)
    assert huge.stats["rays"] == whole.stats["rays"]
    if algorithm == "B":  # (adaptive B splits the one cell where its corners disagree)
        assert whole.stats["cells"] == len(np.unique(whole.polygon_ids[whole.polygon_ids >= 0]))
