"""Property-based tests of the geometric predicates (hypothesis): random polygons and rays;
culling never rejects a true hit; containment agrees with an exact reference in rational
arithmetic on points near edges and vertices (docs/stability.md).

Each test runs a fixed number of derandomized examples, so the run is fast and the same every
time. The references are written here in fractions.Fraction, independently of the core.
"""

from fractions import Fraction as F

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from stabkit import exact_even_odd

from raytree_core.accel.brute_force import candidate_hits
from raytree_core.accel.culling import CullingCounters, cross_sign, crossing_inside
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays

FAST = settings(max_examples=60, deadline=None, derandomize=True)


def half_open(poly, px, py):
    """The crossing-number rule the core specifies, in exact arithmetic: the ray from the point
    along +x crosses an edge when its ends lie on different sides of y = py (a vertex on the
    line counts as below) at x > px strictly."""
    px, py = F(px), F(py)
    inside = False
    for k in range(len(poly)):
        (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % len(poly)]
        x1, y1, x2, y2 = F(x1), F(y1), F(x2), F(y2)
        if (y1 > py) != (y2 > py):
            if x1 + (py - y1) * (x2 - x1) / (y2 - y1) > px:
                inside = not inside
    return inside


# Polygons: star-shaped (often concave) outlines of 3 to 12 vertices, or any vertex list
# (self-intersecting), with coordinates of few significant bits scaled by 2^k.
coords = st.integers(-(2**12), 2**12)


@st.composite
def star_polygon(draw, min_n=3, max_n=12, convex=False):
    n = draw(st.integers(min_n, max_n))
    angles = sorted(
        draw(
            st.lists(st.floats(0, 2 * np.pi, exclude_max=True), min_size=n, max_size=n, unique=True)
        )
    )
    if convex:  # on a circle, angles at least 0.05 apart
        angles = [a for k, a in enumerate(angles) if k == 0 or a - angles[k - 1] > 0.05]
        assume(len(angles) >= min_n and 2 * np.pi - angles[-1] + angles[0] > 0.05)
        n = len(angles)
    radii = [1.0] * n if convex else draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    scale = 2.0 ** draw(st.integers(-30, 30))
    pts = [
        (round(r * np.cos(a) * 1024) / 1024, round(r * np.sin(a) * 1024) / 1024)
        for a, r in zip(angles, radii, strict=True)
    ]
    assume(len(set(pts)) == n)
    return [(x * scale, y * scale) for x, y in pts], scale


@st.composite
def near_boundary_point(draw, poly, scale):
    """A point on, or a few ulps to 2^-10 of the size off, an edge or a vertex."""
    k = draw(st.integers(0, len(poly) - 1))
    (x1, y1), (x2, y2) = poly[k], poly[(k + 1) % len(poly)]
    lam = draw(st.sampled_from([0.0, 0.5, 0.25, 1 / 3, 0.999]) | st.floats(0, 1))
    x, y = x1 + lam * (x2 - x1), y1 + lam * (y2 - y1)
    e = draw(st.sampled_from([0.0, 1e-300, 2.0**-52, 2.0**-40, 2.0**-20, 2.0**-10]))
    sx, sy = draw(st.sampled_from([-1, 0, 1])), draw(st.sampled_from([-1, 0, 1]))
    return x + sx * e * scale, y + sy * e * scale


def inside_2d(poly, points):
    """The core's containment of each point (rows) in one polygon, as test d calls it: on the
    vertices relative to the point (one rounded subtraction per coordinate)."""
    p = np.asarray(poly, dtype=float)
    q = np.asarray(points, dtype=float)
    return crossing_inside(p[None, :, 0] - q[:, :1], p[None, :, 1] - q[:, 1:])


def relative(poly, x, y):
    return [(vx - x, vy - y) for vx, vy in poly]  # rounded exactly as the core rounds them


def off_boundary(poly, x, y, tol):
    p = np.asarray(poly, dtype=float)
    seg = np.roll(p, -1, axis=0) - p
    L2 = (seg * seg).sum(1)
    s = np.clip(((np.array([x, y]) - p) * seg).sum(1) / np.where(L2 > 0, L2, 1), 0, 1)
    return np.hypot(*(p + s[:, None] * seg - np.array([x, y])).T).min() > tol


@FAST
@given(st.data())
def test_01_containment_is_the_exact_rule_near_edges_and_vertices(data):
    # Exact on the coordinates test d sees (the vertices relative to the point), and equal to
    # the geometric answer wherever the point is more than 1e-12 of the size from an edge.
    poly, scale = data.draw(star_polygon())
    pts = [data.draw(near_boundary_point(poly, scale)) for _ in range(5)]
    got = inside_2d(poly, pts)
    for (x, y), g in zip(pts, got, strict=True):
        assert g == half_open(relative(poly, x, y), 0, 0)
        truth = exact_even_odd(poly, x, y)
        if truth is not None and off_boundary(poly, x, y, 1e-12 * scale):
            assert g == truth


@FAST
@given(st.lists(st.tuples(coords, coords), min_size=3, max_size=9), st.data())
def test_02_self_intersecting_outlines_follow_even_odd_exactly(verts, data):
    poly = [(x / 64, y / 64) for x, y in verts]
    pts = [data.draw(near_boundary_point(poly, 64.0)) for _ in range(5)]
    got = inside_2d(poly, pts)
    for (x, y), g in zip(pts, got, strict=True):
        assert g == half_open(relative(poly, x, y), 0, 0)


@FAST
@given(star_polygon(min_n=4, convex=True), st.data())
def test_03_a_shared_diagonal_gives_each_point_to_one_side_exactly(shape, data):
    # Cut the polygon along a diagonal into two polygons sharing that edge: every point is in
    # the whole polygon iff it is in exactly one half, points on the diagonal included.
    poly, scale = shape
    n = len(poly)
    # a diagonal stays inside a convex polygon only: keep the strictly convex outlines
    for k in range(n):
        (x0, y0), (x1, y1), (x2, y2) = (poly[(k + m) % n] for m in range(3))
        assume((F(x1) - F(x0)) * (F(y2) - F(y1)) - (F(y1) - F(y0)) * (F(x2) - F(x1)) > 0)
    i = data.draw(st.integers(0, n - 1))
    j = (i + data.draw(st.integers(2, n - 2))) % n
    a = [poly[(i + k) % n] for k in range((j - i) % n + 1)]
    b = [poly[(j + k) % n] for k in range((i - j) % n + 1)]
    diag = [poly[i], poly[j]]
    pts = [data.draw(near_boundary_point(diag + diag[:1], scale)) for _ in range(6)]
    pts += [data.draw(near_boundary_point(poly, scale)) for _ in range(4)]
    whole, in_a, in_b = inside_2d(poly, pts), inside_2d(a, pts), inside_2d(b, pts)
    np.testing.assert_array_equal(in_a ^ in_b, whole)
    assert not (in_a & in_b).any()


small = st.integers(-(2**20), 2**20).map(lambda v: float(v) * 2.0**-10)


@FAST
@given(small, small, small, small)
def test_04_cross_sign_is_the_exact_sign(a, b, c, d):
    # and near-cancelling products: (a, b, c, d) scaled to make a*b ~ c*d
    want = (F(a) * F(b) > F(c) * F(d)) - (F(a) * F(b) < F(c) * F(d))
    assert cross_sign(np.array([a]), np.array([b]), np.array([c]), np.array([d]))[0] == want
    c2 = a * (1 + 2.0**-52)
    d2 = b
    want = (F(a) * F(b) > F(c2) * F(d2)) - (F(a) * F(b) < F(c2) * F(d2))
    assert cross_sign(np.array([a]), np.array([b]), np.array([c2]), np.array([d2]))[0] == want


@st.composite
def planar_polygon_and_ray(draw):
    """An exactly planar polygon (a x + b y + c z = e, c a power of two, dyadic vertices), and a
    ray from a random origin aimed at a point near one of its edges or vertices."""
    poly2, scale = draw(star_polygon())
    a, b = draw(st.integers(-3, 3)), draw(st.integers(-3, 3))
    c = draw(st.sampled_from([1.0, 2.0, 4.0, -1.0, -2.0]))
    e = draw(st.integers(-4, 4)) * scale
    verts = np.array([(x, y, (e - a * x - b * y) / c) for x, y in poly2])
    tx, ty = draw(near_boundary_point(poly2, scale))
    target = np.array([tx, ty, (e - a * tx - b * ty) / c])
    o = np.array([draw(st.integers(-8, 8)) for _ in range(3)], dtype=float) * scale
    o[2] += draw(st.sampled_from([3.0, -3.0, 0.5])) * scale
    d = target - o
    assume(np.linalg.norm(d) > 1e-3 * scale)
    d = d / np.linalg.norm(d)
    return verts, (a, b, c, e), o, d, poly2, scale


def exact_hit(plane, o, d, poly2):
    """The ray's hit on the polygon in exact arithmetic: (t, inside or None on the boundary)."""
    a, b, c, e = (F(v) for v in plane)
    O, D = [F(v) for v in o], [F(v) for v in d]
    nd = a * D[0] + b * D[1] + c * D[2]
    if nd == 0:
        return None, False
    t = (e - (a * O[0] + b * O[1] + c * O[2])) / nd
    x, y = O[0] + t * D[0], O[1] + t * D[1]
    return t, exact_even_odd(poly2, x, y)


@FAST
@given(planar_polygon_and_ray())
def test_05_culling_never_rejects_a_true_hit(case):
    verts, plane, o, d, poly2, scale = case
    t, inside = exact_hit(plane, o, d, poly2)
    assume(t is not None and t > 1e-6 * scale)
    polys = Polygons.from_meshes([verts], [[list(range(len(verts)))]], [[0]])
    counters = CullingCounters()
    rays = Rays.make(o, d[None, :])
    hits = np.concatenate([pi for _ri, pi, _t, _e in candidate_hits(rays, polys, counters)] + [[]])
    if inside is None or inside:
        # tests a, b and c are only cheap filters: they never drop a ray that meets the
        # polygon (boundary included)
        assert counters.rejected_a == counters.rejected_b == counters.rejected_c == 0
    # Test d decides containment in ray space from rounded projections: it agrees with the
    # exact answer except within a few ulps of the edges (where either answer is the polygon's
    # or its neighbour's, the same for both: test_03 and test_04_shared_edges).
    x, y = (float(v) for v in (F(o[0]) + t * F(d[0]), F(o[1]) + t * F(d[1])))
    if inside is not None and off_boundary(poly2, x, y, 1e-9 * scale):
        assert (len(hits) == 1) == inside
