"""The polygon seen at a pixel is the nearest one at the pixel's centre, also for polygons that
interpenetrate, where the paper's order by distance is wrong."""

import numpy as np
from scenekit import material, scene

from raytree_core import load_scene
from raytree_core.primary import primary_visibility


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


def test_02_paper_order_lets_the_nearer_centroid_win_everywhere():
    s = crossing_pair("paper")
    ids, _ = primary_visibility(s)
    (in_a, _), (in_b, _) = analytic(s)
    # A's centroid (0, 0, 0) is nearer to the eye than B's (0, 0.2, 0): A wins wherever it is,
    # also where B is in front of it (the paper's error for interpenetrating polygons).
    np.testing.assert_array_equal(ids.ravel()[in_a], 0)
    np.testing.assert_array_equal(ids.ravel()[in_b & ~in_a], 1)
    nearest, _ = primary_visibility(crossing_pair("nearest"))
    assert (ids != nearest).sum() > 20
