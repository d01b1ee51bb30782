"""The paper's four culling tests (section 3.1.2), in its order, cheapest first.

    a. not parallel: the ray's direction is not perpendicular to the polygon's normal;
    b. in front: the polygon's bounding sphere reaches the half-space in front of the ray;
    c. the ray meets the bounding sphere;
    d. the ray's hit point on the plane lies inside the polygon.

Every test is *conservative*: it may keep a polygon the ray misses, never drop one it hits.
Two places where the paper's wording is not, and what is done instead:

* Test b as worded evaluates the plane through the ray's origin (normal: the ray's direction) at
  the sphere's *centre*. A polygon larger than its distance to the ray's origin can have its
  centre behind the origin and still be hit, so the sphere's front-most point is used:
  ``(C - O) . D > -r``. For a segment (shadow rays) the sphere must also start before its end.
* Every comparison carries its own floating-point error bound, relative to the magnitudes
  involved (never an absolute tolerance in scene units), on the side that keeps the polygon.

Test d is done in *ray space*: the polygon's vertices are projected on two axes perpendicular to
the ray, and the crossing-number rule decides whether the ray's line passes inside. This is the
same as testing the hit point on the plane, but two polygons that share an edge compute that
edge from the same vertices with the same arithmetic, so a ray through the edge is inside exactly
one of them (watertight; Woop, Benthin and Wald 2013; Haines, Graphics Gems IV): no ray falls
through a mesh, none counts twice.

One pipeline (``cull``) runs the four tests, in this order, for both searches (search.py), and
keeps the one set of counters (``CullingCounters``): each pair is counted once as tested, and
once by the first test that rejects it. The searches differ only in which pairs they propose
and so in how tests a and b are evaluated: the brute force proposes every ray of a block
against every polygon (``AllPairs``: a and b as matrix products, its speed), the octree a list
of pairs (``ListedPairs``: a and b per pair). The brute force also runs test c over its block
first (``AllPairs.sphere_prefilter``, conservative: it drops only pairs test c drops), so that
only a few pairs are gathered; from test c on, every pair is computed alike, t included.
The polygon a ray leaves (``Rays.skip``: its origin lies on it) is never a candidate and is not
counted as tested.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..geometry.rays import Rays, basis

EPS = np.finfo(np.float64).eps
PAIR_BUDGET = 1 << 20  # elements of a (pairs x vertices) array processed at once


def rows(a: np.ndarray, index) -> np.ndarray:
    """a[index] for an array of rows (vectors, polygons' vertices): np.take along the first
    axis, the same numbers three or more times faster than fancy indexing on rows of three."""
    return np.take(a, index, axis=0)


@dataclass
class CullingCounters:
    """Ray-polygon pairs considered, and how many each test rejected."""

    tested: int = 0
    rejected_a: int = 0
    rejected_b: int = 0
    rejected_c: int = 0
    rejected_d: int = 0
    passed: int = 0

    def add(self, other: CullingCounters) -> None:
        for k, v in asdict(other).items():
            setattr(self, k, getattr(self, k) + v)

    def as_dict(self) -> dict:
        return asdict(self)


def test_a_not_parallel(nd: np.ndarray) -> np.ndarray:
    """a. N . D != 0: a ray parallel to the plane meets it nowhere (or lies in it)."""
    return nd != 0


def test_b_in_front(b, radius, tmax, err) -> np.ndarray:
    """b. The sphere (centre at distance b along the ray) reaches in front of the origin, and,
    for a segment, starts before its end."""
    return (b > -(radius + err)) & (b < tmax + radius + err)


def test_c_sphere(oc: np.ndarray, b: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """c. The ray's line passes within the sphere: squared distance from the centre <= r^2.

    ``oc`` is the centre relative to the ray's origin and ``b = oc . D``. The squared distance
    |oc|^2 - b^2 has an absolute rounding error of a few eps * |oc|^2, allowed for.
    """
    oc2 = np.einsum("ij,ij->i", oc, oc)
    return oc2 - b * b <= radius * radius + 8 * EPS * oc2


def plane_distance(normal, oc, nd, magnitude, origin_norm, origin_error):
    """Distance t along the ray to the polygon's plane, and its error bound.

    ``oc`` is the plane's reference point relative to the ray origin. The bound covers the
    rounding of ``oc`` (relative to the coordinates' magnitude: a scene far from the origin has
    coarser floats) and the error carried by a computed origin (a previous hit point).
    """
    t = np.einsum("ij,ij->i", normal, oc) / nd
    err = (32 * EPS * (magnitude + origin_norm + np.abs(t)) + origin_error) / np.abs(nd)
    return t, err


def crossing_inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Crossing-number rule for rows of 2D vertices (m, K) around the point (0, 0): True where
    the point is inside. The test ray runs along +x; an edge crosses it when its end points lie
    on different sides of y = 0 (half-open: a vertex on the line counts on one side only), at a
    point with x > 0.
    """
    x2 = np.roll(x, -1, axis=1)
    y2 = np.roll(y, -1, axis=1)
    crosses = (y > 0) != (y2 > 0)
    # Where the edge meets y = 0: x = (x*y2 - y*x2) / (y2 - y). Its sign is that of the
    # numerator times that of the denominator. Computed this way an edge walked in the opposite
    # direction (by the neighbour that shares it) gives exactly the opposite numbers: watertight.
    # The numerator's sign is taken exactly (cross_sign): rounded, it is wrong for points within
    # a few ulps of an edge, and the point would fall on the wrong side of its own polygon.
    # Only the edges that cross the line need the sign (two of a convex polygon's K).
    xc, yc, x2c, y2c = x[crosses], y[crosses], x2[crosses], y2[crosses]
    e = cross_sign(xc, y2c, yc, x2c)
    right = np.zeros(crosses.shape, dtype=bool)
    right[crosses] = np.where(y2c > yc, e > 0, e < 0)
    return (np.count_nonzero(right, axis=1) & 1).astype(bool)


_SPLITTER = 134217729.0  # 2^27 + 1, Veltkamp's split of a double into two 26-bit halves


def _two_product(a, b):
    """a * b = p + q exactly (Dekker), barring overflow and underflow."""
    p = a * b
    c = _SPLITTER * a
    a_hi = c - (c - a)
    a_lo = a - a_hi
    c = _SPLITTER * b
    b_hi = c - (c - b)
    b_lo = b - b_hi
    q = a_lo * b_lo - (((p - a_hi * b_hi) - a_lo * b_hi) - a_hi * b_lo)
    return p, q


def _two_sum(a, b):
    """a + b = s + r exactly (Knuth)."""
    s = a + b
    bv = s - a
    av = s - bv
    return s, (a - av) + (b - bv)


def cross_sign(a, b, c, d) -> np.ndarray:
    """The exact sign (-1, 0, 1) of a*b - c*d for arrays of doubles.

    A floating-point filter first (the rounded difference is off by at most 2 ulps of
    |a*b| + |c*d|); where the rounded value is within that bound of 0, the products are taken
    exactly as sums of two doubles and their difference as a four-term non-overlapping
    expansion (Shewchuk, "Adaptive Precision Floating-Point Arithmetic", 1997), whose sign is
    that of its largest nonzero term. Each row of values is first scaled by a power of two
    (exact) so that no product overflows or underflows; the result is exact unless one nonzero
    value is below 2^-450 times the largest of its four (far beyond any scene's detail).
    """
    a, b, c, d = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (a, b, c, d)))
    ab, cd = a * b, c * d
    e = ab - cd
    sign = np.sign(e)
    unsure = np.abs(e) <= 4 * EPS * (np.abs(ab) + np.abs(cd))
    if not unsure.any():
        return sign
    a, b, c, d = a[unsure], b[unsure], c[unsure], d[unsure]
    big = np.maximum(np.maximum(np.abs(a), np.abs(b)), np.maximum(np.abs(c), np.abs(d)))
    _, k = np.frexp(big)  # big = f * 2^k with f in [0.5, 1); 0 gives k = 0
    a, b, c, d = (np.ldexp(v, -k) for v in (a, b, c, d))
    p1, q1 = _two_product(a, b)
    p2, q2 = _two_product(c, d)
    # (p1 + q1) - (p2 + q2) as the expansion x3 + x2 + x1 + x0 (Two_Two_Diff), increasing
    # magnitude from x0, non-overlapping: the sign of the largest nonzero term is the sign.
    i, x0 = _two_sum(q1, -q2)
    j, x1 = _two_sum(p1, i)
    k2, x1b = _two_sum(x1, -p2)
    x3, x2 = _two_sum(j, k2)
    exact = np.zeros(len(a))
    for term in (x0, x1b, x2, x3):  # the largest nonzero term, last wins
        exact = np.where(term != 0, np.sign(term), exact)
    sign[unsure] = exact
    return sign


def _by_bucket(polygons, pi):
    """Pairs grouped by their polygon's bucket, in slices of bounded size:
    (bucket number, bucket, selection)."""
    if len(polygons.buckets) == 1:
        bk = polygons.buckets[0]
        step = max(1, PAIR_BUDGET // bk.width)
        for s in range(0, len(pi), step):
            yield 0, bk, slice(s, min(len(pi), s + step))
        return
    bucket = polygons.bucket_of[pi]
    order = np.argsort(bucket, kind="stable")
    sorted_b = bucket[order]
    for b, bk in enumerate(polygons.buckets):
        lo, hi = np.searchsorted(sorted_b, [b, b + 1])
        step = max(1, PAIR_BUDGET // bk.width)
        for s in range(lo, hi, step):
            yield b, bk, order[s : min(hi, s + step)]


def test_d_inside(polygons, pi, origin, u, w) -> np.ndarray:
    """d. The ray's line passes inside polygon ``pi`` (pairs), decided in ray space.

    ``u`` and ``w`` span the plane perpendicular to each pair's ray (rays.basis); the polygon's
    vertices, relative to the ray's origin, are projected on them and the crossing-number rule
    applied around the ray's line. Cost: a few flops per vertex, as the paper says.
    """
    inside = np.zeros(len(pi), dtype=bool)
    for _, bk, sel in _by_bucket(polygons, pi):
        verts = rows(bk.vertices, polygons.slot[pi[sel]])  # (m, K, 3)
        rel = verts - origin[sel, None, :]
        x = np.einsum("mkj,mj->mk", rel, u[sel])
        y = np.einsum("mkj,mj->mk", rel, w[sel])
        inside[sel] = crossing_inside(x, y)
    return inside


def test_d_inside_screen(polygons, screen, pi, row, col) -> np.ndarray:
    """d for primary rays, in screen space: pixel (row, col)'s centre inside the projection of
    polygon ``pi``. ``screen`` holds, per bucket, the (m, K, 2) projected vertices (row, col) of
    polygons wholly in front of the eye. A central projection keeps insideness, and shared
    vertices project to the same numbers, so this is test d, watertight, at 2D cost."""
    inside = np.zeros(len(pi), dtype=bool)
    for b, _, sel in _by_bucket(polygons, pi):
        proj = screen[b][polygons.slot[pi[sel]]]  # (m, K, 2)
        x = proj[..., 1] - col[sel, None]
        y = proj[..., 0] - row[sel, None]
        inside[sel] = crossing_inside(x, y)
    return inside


def error_magnitude(polygons) -> np.ndarray:
    """sqrt(3) times each polygon's largest coordinate: a bound on its vertices' and centre's
    norms, the magnitude the error bounds of tests b and d are relative to."""
    return polygons.magnitude * np.sqrt(3)


class PairLayout:
    """How ``cull`` sees the ray-polygon pairs it tests. A layout holds ``nd`` (N . D) and ``b``
    ((C - O) . D, test b's) over the pairs' positions (``size`` of them), spreads per-ray and
    per-polygon values over those positions (``per_ray``, ``per_polygon``), and from a mask of
    positions kept gives the positions (``select``: a tuple of index arrays into nd), their
    (ray, polygon) (``pairs_of``) and test c's oc = C - O and b per pair (``sphere_terms``)."""

    @staticmethod
    def select(mask):
        """The positions of the pairs kept: a tuple of index arrays into the layout's arrays."""
        return np.nonzero(mask)


class AllPairs(PairLayout):
    """Every ray of a block against every polygon (the brute force): arrays (rays, polygons),
    tests a and b as matrix products, N . D and b = (C - O) . D = D . C - D . O.

    The block's working arrays (tests a and b's, and the pairs gathered for test c) are kept as
    attributes, and brute_force.candidate_hits keeps the block until the next one is made. Freed
    at the end of every block, they would leave the top of the heap free: glibc hands it back to
    the system, and the next block faults the same memory in again (measured: Algorithm A 10 to
    15% slower, for page faults alone).
    """

    def __init__(self, rays: Rays, polygons):
        d, o = rays.direction, rays.origin
        self.nd = d @ polygons.normal.T
        self.b = d @ polygons.center.T - np.einsum("ij,ij->i", d, o)[:, None]
        self.size = self.nd.size

    def sphere_prefilter(self, rays: Rays, polygons, keep):
        """Test c over the whole block, before any pair is gathered: |C - O|^2 as
        |C|^2 - 2 C.O + |O|^2 (a matrix product) and b from the block. Both differ from the
        per-pair values test c takes by rounding: by about 30 eps * (|C| + |O|)^2 at most (the
        products' magnitudes: the cancellation of a polygon near a ray far from the origin is
        in there), and the bound allowed is 64 eps * (|C| + |O|)^2 and 4 eps * r^2 on top of
        the per-pair test's own (unit directions). So it
        drops only pairs the per-pair test c drops too; test c proper then runs on the few
        pairs left, and the counters are those of test c alone."""
        o, c = rays.origin, polygons.center
        c_norm, o_norm = np.linalg.norm(c, axis=1), np.linalg.norm(o, axis=1)
        oc2 = (c_norm * c_norm)[None, :] - 2 * (o @ c.T) + (o_norm * o_norm)[:, None]
        m = o_norm[:, None] + c_norm[None, :]
        r = polygons.radius[None, :]
        return keep & (oc2 - self.b * self.b <= r * r * (1 + 4 * EPS) + 64 * EPS * m * m)

    @staticmethod
    def per_ray(v):
        return v[:, None]

    @staticmethod
    def per_polygon(v):
        return v[None, :]

    @staticmethod
    def skipped(skip):
        """Where the pairs of a ray and the polygon it leaves are, and how many."""
        rows = np.nonzero(skip >= 0)[0]
        return (rows, skip[rows]), len(rows)

    def select(self, mask):
        """The positions of the pairs kept: (ray, polygon) index arrays."""
        self.kept = np.nonzero(mask)
        return self.kept

    @staticmethod
    def pairs_of(at):
        """(ray, polygon) of the pairs at positions ``at``."""
        return at

    @staticmethod
    def nd_of(rays: Rays, polygons, at, ri, pi):
        """N . D of the pairs (ri, pi), for t: per pair, in ListedPairs' arithmetic. The
        block's (a matrix product) may round differently in the last bit, and t, the hit point
        and every ray after it with it: the brute force and the octree would then differ by a
        shadow ray grazing an edge. Test a takes the block's (only its sign matters there)."""
        return np.einsum("ij,ij->i", rows(rays.direction, ri), rows(polygons.normal, pi))

    def sphere_terms(self, rays: Rays, polygons, at, ri, pi):
        """oc = C - O and b = oc . D per pair, for test c. The block's b (a difference of two
        products) rounds differently: test c takes the per-pair one."""
        self.oc = rows(polygons.center, pi) - rows(rays.origin, ri)
        self.b_pairs = np.einsum("ij,ij->i", self.oc, rows(rays.direction, ri))
        return self.oc, self.b_pairs


class ListedPairs(PairLayout):
    """Given (ray, polygon) pairs (the octree's): N . D, oc = C - O and b = oc . D per pair; the
    same b serves tests b and c."""

    def __init__(self, rays: Rays, polygons, ri, pi):
        self.ri, self.pi = ri, pi
        d = rows(rays.direction, ri)
        self.nd = np.einsum("ij,ij->i", d, rows(polygons.normal, pi))
        self.oc = rows(polygons.center, pi) - rows(rays.origin, ri)
        self.b = np.einsum("ij,ij->i", self.oc, d)
        self.size = len(ri)

    def per_ray(self, v):
        return v[self.ri]

    def per_polygon(self, v):
        return v[self.pi]

    @staticmethod
    def sphere_prefilter(rays: Rays, polygons, keep):
        """Nothing to gain before test c: the pairs are listed, not a block."""
        return keep

    def skipped(self, skip):
        """Where the pairs of a ray and the polygon it leaves are, and how many."""
        at = skip[self.ri] == self.pi
        return at, int(np.count_nonzero(at))

    def pairs_of(self, at):
        """(ray, polygon) of the pairs at positions ``at``."""
        return self.ri[at], self.pi[at]

    def nd_of(self, rays: Rays, polygons, at, ri, pi):
        """N . D of the pairs at ``at``, for t."""
        return self.nd[at]

    def sphere_terms(self, rays: Rays, polygons, at, ri, pi):
        """oc and b of the pairs at ``at``, for test c."""
        return rows(self.oc, at[0]), self.b[at]


def cull(rays: Rays, polygons, pairs, counters: CullingCounters, mag: np.ndarray, o_norm=None):
    """The paper's tests a, b, c, d, in its order, on the pairs of ``rays`` and ``polygons``
    that ``pairs`` (a PairLayout: AllPairs or ListedPairs) lays out; ``mag`` is
    error_magnitude(polygons); ``o_norm``, if given, the norms of the rays' origins (a caller
    that culls the same rays many times computes them once). Adds each pair to ``counters``
    once: as tested, then as rejected by the first test that rejects it, or as passed.

    Returns (ray index in ``rays``, polygon index, t, t's error bound) of the pairs that pass
    all four and whose plane lies on the ray (t in (tmin, tmax); that check counts with d).
    """
    if o_norm is None:
        o_norm = np.linalg.norm(rays.origin, axis=1)
    # a. (the polygon a ray leaves is never a candidate, and not counted)
    pass_a = test_a_not_parallel(pairs.nd)
    skipped, n_skip = pairs.skipped(rays.skip)
    pass_a[skipped] = False
    counters.tested += pairs.size - n_skip
    counters.rejected_a += int(np.count_nonzero(~pass_a)) - n_skip
    # b. error bound relative to the magnitudes
    err_b = 8 * EPS * (pairs.per_polygon(mag) + pairs.per_ray(o_norm))
    radius, tmax = pairs.per_polygon(polygons.radius), pairs.per_ray(rays.tmax)
    keep = pass_a & test_b_in_front(pairs.b, radius, tmax, err_b)
    counters.rejected_b += int(np.count_nonzero(pass_a)) - int(np.count_nonzero(keep))
    # c. per pair from here on (after the block's conservative prefilter, if the layout has one)
    n_keep = int(np.count_nonzero(keep))
    at = pairs.select(pairs.sphere_prefilter(rays, polygons, keep))
    ri, pi = pairs.pairs_of(at)
    oc, b = pairs.sphere_terms(rays, polygons, at, ri, pi)
    ok = test_c_sphere(oc, b, polygons.radius[pi])
    counters.rejected_c += n_keep - int(np.count_nonzero(ok))
    at = tuple(a[ok] for a in at)
    ri, pi = pairs.pairs_of(at)
    oc = oc[ok]
    # d. on the plane (the sphere's centre is the centroid, the plane's reference point), on
    # the ray, inside the polygon
    nd = pairs.nd_of(rays, polygons, at, ri, pi)
    t, terr = plane_distance(
        rows(polygons.normal, pi), oc, nd, mag[pi], o_norm[ri], rays.origin_error[ri]
    )
    on_ray = (t > terr) & (t < rays.tmax[ri] - terr)
    ri, pi, t, terr = ri[on_ray], pi[on_ray], t[on_ray], terr[on_ray]
    u, w = basis(rows(rays.direction, ri))
    inside = test_d_inside(polygons, pi, rows(rays.origin, ri), u, w)
    counters.rejected_d += int(len(on_ray) - np.count_nonzero(inside))
    counters.passed += int(np.count_nonzero(inside))
    return ri[inside], pi[inside], t[inside], terr[inside]
