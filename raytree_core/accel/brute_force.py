"""Ray-polygon intersection: the nearest hit (``intersect``) and the light that passes a segment
(``transmittance``, the any-hit query of shadow rays), kept apart as pbrt keeps Intersect and
IntersectP.

Algorithms A and B test every polygon against every secondary and shadow ray (the paper's way);
the work is done in blocks of rays x all polygons so that the cheap tests a and b run as matrix
products, and only the pairs that survive them are gathered for tests c and d.
"""

from __future__ import annotations

import numpy as np

from ..geometry.rays import Rays, basis
from .culling import (
    EPS,
    CullingCounters,
    plane_distance,
    test_a_not_parallel,
    test_b_in_front,
    test_c_sphere,
    test_d_inside,
)

# Ray-polygon pairs per block of the brute-force search: the (rays x polygons) arrays of a block
# (512 KiB each) stay in a core's L2 cache. Measured (docs/performance.md): 1 << 16 grows
# the trees 20-30% faster than 1 << 20 on the bundled scenes, and 1 << 15 to 1 << 17 are alike.
BLOCK = 1 << 16


def candidate_hits(rays: Rays, polygons, counters: CullingCounters):
    """Yields (ray index, polygon index, t, t's error bound) for every pair that passes the
    four tests and lies on the ray (t in (tmin, tmax)), block by block."""
    P = len(polygons)
    N = len(rays)
    if P == 0 or N == 0:
        return
    normal, center, radius = polygons.normal, polygons.center, polygons.radius
    mag = polygons.magnitude * np.sqrt(3)
    rb = max(1, BLOCK // P)
    for s in range(0, N, rb):
        e = min(N, s + rb)
        o, d = rays.origin[s:e], rays.direction[s:e]
        tmax, skip = rays.tmax[s:e], rays.skip[s:e]
        o_norm = np.linalg.norm(o, axis=1)
        # a. (skipping the polygon a ray leaves: it is never a candidate, and not counted)
        nd = d @ normal.T
        pass_a = test_a_not_parallel(nd)
        rows = np.nonzero(skip >= 0)[0]
        pass_a[rows, skip[rows]] = False
        n_skip = len(rows)
        counters.tested += (e - s) * P - n_skip
        counters.rejected_a += int(np.count_nonzero(~pass_a)) - n_skip
        # b. b = (C - O) . D as a matrix product; error bound relative to the magnitudes.
        b = d @ center.T - np.einsum("ij,ij->i", d, o)[:, None]
        err_b = 8 * EPS * (mag[None, :] + o_norm[:, None])
        keep = pass_a & test_b_in_front(b, radius[None, :], tmax[:, None], err_b)
        counters.rejected_b += int(np.count_nonzero(pass_a)) - int(np.count_nonzero(keep))
        ri, pi = np.nonzero(keep)
        # c. exact per pair from here on
        oc = center[pi] - o[ri]
        bb = np.einsum("ij,ij->i", oc, d[ri])
        ok = test_c_sphere(oc, bb, radius[pi])
        counters.rejected_c += int(len(ok) - np.count_nonzero(ok))
        ri, pi, oc = ri[ok], pi[ok], oc[ok]
        # d. on the plane, on the ray, inside the polygon
        ndp = nd[ri, pi]
        # the sphere's centre is the centroid, the plane's reference point
        t, terr = plane_distance(
            normal[pi], oc, ndp, mag[pi], o_norm[ri], rays.origin_error[s:e][ri]
        )
        on_ray = (t > terr) & (t < tmax[ri] - terr)
        ri, pi, t, terr = ri[on_ray], pi[on_ray], t[on_ray], terr[on_ray]
        u, w = basis(d[ri])
        inside = test_d_inside(polygons, pi, o[ri], u, w)
        counters.rejected_d += int(len(on_ray) - np.count_nonzero(inside))
        counters.passed += int(np.count_nonzero(inside))
        yield ri[inside] + s, pi[inside], t[inside], terr[inside]


def nearest_per_key(keys, polys, t, terr, n_keys, rank=None):
    """For each key (a ray, or a pixel) the nearest candidate: (polygon or -1, t).

    Candidates whose distances agree within their error bounds are a tie (coplanar overlapping
    polygons), settled by the lowest polygon index: one deterministic choice, not a pattern of
    rounding noise. With ``rank`` (the paper's order by distance to the observer) the candidate
    of lowest rank wins instead of the nearest.
    """
    best_p = np.full(n_keys, -1, dtype=np.int64)
    best_t = np.full(n_keys, np.inf)
    if len(keys) == 0:
        return best_p, best_t
    if rank is not None:
        big = np.iinfo(np.int64).max
        r = np.full(n_keys, big, dtype=np.int64)
        np.minimum.at(r, keys, rank[polys])
        win = rank[polys] == r[keys]
    else:
        np.minimum.at(best_t, keys, t)
        win = t <= best_t[keys] + 2 * terr
    big = np.iinfo(np.int64).max
    p = np.full(n_keys, big, dtype=np.int64)
    np.minimum.at(p, keys[win], polys[win])
    chosen = win & (polys == p[keys])
    best_p[keys[chosen]] = polys[chosen]
    best_t[keys[chosen]] = t[chosen]
    return best_p, best_t


def intersect(rays: Rays, polygons, counters: CullingCounters):
    """Nearest hit of every ray: (polygon index or -1, t)."""
    N = len(rays)
    hit_p = np.full(N, -1, dtype=np.int64)
    hit_t = np.full(N, np.inf)
    for ri, pi, t, terr in candidate_hits(rays, polygons, counters):
        rows = np.unique(ri)
        local = np.searchsorted(rows, ri)
        bp, bt = nearest_per_key(local, pi, t, terr, len(rows))
        hit_p[rows], hit_t[rows] = bp, bt
    return hit_p, hit_t


def transmittance(rays: Rays, polygons, kt_of_polygon: np.ndarray, counters: CullingCounters):
    """Shadow rays: the product of the kt of every polygon each segment crosses (section
    3.1.3). 1 for an unobstructed segment, 0 if it crosses any opaque polygon."""
    S = np.ones(len(rays))
    for ri, pi, _t, _terr in candidate_hits(rays, polygons, counters):
        np.multiply.at(S, ri, kt_of_polygon[pi])
    return S


class BruteForce:
    """The paper's search (Algorithms A and B): every ray against every polygon.

    The ray tree and the shading ask a *search* object for hits, so that another search (the
    octree of Algorithms C and D) can take its place without changing them.
    """

    name = "brute force"

    def __init__(self, polygons):
        self.polygons = polygons

    def intersect(self, rays: Rays, counters: CullingCounters):
        return intersect(rays, self.polygons, counters)

    def transmittance(self, rays: Rays, kt_of_polygon: np.ndarray, counters: CullingCounters):
        return transmittance(rays, self.polygons, kt_of_polygon, counters)
