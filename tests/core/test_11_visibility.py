"""The polygon seen at a pixel is the nearest one at the pixel's centre, also for polygons that
interpenetrate, where the paper's order by distance is wrong."""

import numpy as np
from scenekit import material, scene

from raytree_core import load_scene
from raytree_core.accel import culling
from raytree_core.algorithms import primary
from raytree_core.algorithms.primary import _expand, _line_ranges, primary_visibility


def crossing_pair(visibility):
    # Two squares crossing along the line x = 0: A leans back to the right, B to the left.
    a = {
        "name": "a",
        "vertices": [[-1, -1, -1], [1, 1, -1], [1, 1, 1], [-1, -1, 1]],
        "faces": [[0, 1, 2, 3]],
        "material": 0,
    }
    b = {
        "name": "b",
        "vertices": [[-1, 1.2, -1], [1, -0.8, -1], [1, -0.8, 1], [-1, 1.2, 1]],
        "faces": [[0, 1, 2, 3]],
        "material": 0,
    }
    return load_scene(
        scene(
            [a, b],
            [material()],
            eye=(0, -6, 0),
            look_at=(0, 0, 0),
            fov=30,
            width=32,
            height=24,
            visibility=visibility,
        )
    )


def analytic(s):
    """Per polygon, the pixels whose centre ray passes inside it, and the distance."""
    H, W = s.camera.height, s.camera.width
    rows, cols = np.mgrid[0:H, 0:W]
    d = s.camera.directions(rows.ravel(), cols.ravel())
    eye = s.camera.eye
    out = []
    for p in range(2):
        v = s.polygons.polygon_vertices(p)
        n = np.cross(v[1] - v[0], v[3] - v[0])
        t = ((v[0] - eye) @ n) / (d @ n)
        hit = eye + t[:, None] * d
        # inside the square: within its extent along its two edge directions
        e1, e2 = v[1] - v[0], v[3] - v[0]
        a1 = ((hit - v[0]) @ e1) / (e1 @ e1)
        a2 = ((hit - v[0]) @ e2) / (e2 @ e2)
        out.append(((t > 0) & (a1 > 0) & (a1 < 1) & (a2 > 0) & (a2 < 1), t))
    return out


def test_01_nearest_polygon_wins_at_every_pixel():
    s = crossing_pair("nearest")
    ids, depth = primary_visibility(s)
    best = np.full(ids.size, -1)
    best_t = np.full(ids.size, np.inf)
    for p, (inside, t) in enumerate(analytic(s)):
        closer = inside & (t < best_t)
        best[closer], best_t[closer] = p, t[closer]
    np.testing.assert_array_equal(ids.ravel(), best)
    assert (best == 0).sum() > 20 and (best == 1).sum() > 20  # both really seen
    seen = best >= 0
    np.testing.assert_allclose(depth.ravel()[seen], best_t[seen], rtol=1e-12)


def test_02_nearest_wins_when_the_polygons_of_a_band_come_in_several_groups(monkeypatch):
    """A band whose pairs exceed the budget is done group by group: a later group's polygon
    must beat the winner so far only where it is nearer. With a budget of a few pairs every
    line is a band and every polygon a group of its own."""
    monkeypatch.setattr(primary, "PAIR_BUDGET", 8)
    s = crossing_pair("nearest")
    ids, depth = primary_visibility(s)
    best = np.full(ids.size, -1)
    best_t = np.full(ids.size, np.inf)
    for p, (inside, t) in enumerate(analytic(s)):
        closer = inside & (t < best_t)
        best[closer], best_t[closer] = p, t[closer]
    np.testing.assert_array_equal(ids.ravel(), best)
    seen = best >= 0
    np.testing.assert_allclose(depth.ravel()[seen], best_t[seen], rtol=1e-12)


def test_03_paper_order_lets_the_nearer_centroid_win_everywhere():
    s = crossing_pair("paper")
    ids, _ = primary_visibility(s)
    (in_a, _), (in_b, _) = analytic(s)
    # A's centroid (0, 0, 0) is nearer to the eye than B's (0, 0.2, 0): A wins wherever it is,
    # also where B is in front of it (the paper's error for interpenetrating polygons).
    np.testing.assert_array_equal(ids.ravel()[in_a], 0)
    np.testing.assert_array_equal(ids.ravel()[in_b & ~in_a], 1)
    nearest, _ = primary_visibility(crossing_pair("nearest"))
    assert (ids != nearest).sum() > 20


def test_04_line_ranges_never_contradict_test_d(rng):
    """The shortcut of primary visibility (primary._line_ranges) calls a pixel inside only where
    test d, exact, finds it inside, and leaves out (makes no pair for) only pixels test d finds
    outside; the rest it leaves to test d. Random triangles, convex and concave (arrow-shaped)
    polygons, every pixel of their envelopes."""
    meshes = []
    for k in range(40):
        c = rng.uniform(-2, 2, size=3) * [1, 0.3, 1]
        n = int(rng.integers(3, 8))
        ang = np.sort(rng.uniform(0, 2 * np.pi, n))
        rad = rng.uniform(0.2, 1.2, n)
        if k % 3 == 0:  # concave: every other vertex pulled towards the centre
            rad[::2] *= 0.3
        verts = [
            c + [r * np.cos(a), 0.05 * r * np.sin(3 * a), r * np.sin(a)]
            for r, a in zip(rad, ang, strict=True)
        ]
        meshes.append(
            {
                "name": f"p{k}",
                "vertices": [list(v) for v in verts],
                "faces": [list(range(n))],
                "material": 0,
            }
        )
    s = load_scene(
        scene(meshes, [material()], eye=(0, -8, 0), look_at=(0, 0, 0), fov=50, width=64, height=48)
    )
    polys, cam = s.polygons, s.camera
    front, screen = cam.screen_vertices(polys)
    r0, r1, c0, c1 = cam.envelopes(polys)
    lp, lr = [], []
    for p in np.nonzero(front & (r1 >= r0))[0]:
        lr.append(np.arange(r0[p], r1[p] + 1))
        lp.append(np.full(len(lr[-1]), p))
    lp, lr = np.concatenate(lp), np.concatenate(lr)
    inner, edge = _line_ranges(polys, screen, lp, lr, c0[lp], c1[lp])
    W = cam.width
    key = lp.astype(np.int64) * cam.height * W + lr * W  # (polygon, line) -> pixel keys

    def keys(ranges):
        line, col = _expand(*ranges)
        return key[line] + col

    k_in, k_edge = keys(inner), keys(edge)
    assert len(np.intersect1d(k_in, k_edge)) == 0 and len(np.unique(k_edge)) == len(k_edge)
    # every pixel of every envelope line, and what test d says of it
    line = np.repeat(np.arange(len(lp)), c1[lp] - c0[lp] + 1)
    col = np.concatenate([np.arange(c0[p], c1[p] + 1) for p in lp])
    exact = culling.test_d_inside_screen(polys, screen, lp[line], lr[line], col)
    k_all = key[line] + col
    sure_in = np.isin(k_all, k_in)
    left_out = ~sure_in & ~np.isin(k_all, k_edge)
    assert exact[sure_in].all()
    assert not exact[left_out].any()
    # and it is a shortcut: most pixels are decided without test d
    assert len(k_edge) < 0.5 * len(k_all) and sure_in.sum() > 0.2 * exact.sum()
