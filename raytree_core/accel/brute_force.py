"""The brute force of Algorithms A and B (the paper's search): every secondary and shadow ray
against every polygon, as the search protocol of search.py.

The work is done in blocks of rays x all polygons (culling.AllPairs) so that the cheap tests a
and b run as matrix products; the culling pipeline (culling.cull) gathers only the pairs that
survive them for tests c and d.
"""

from __future__ import annotations

import numpy as np

from ..geometry.rays import Rays
from .culling import AllPairs, CullingCounters, cull, error_magnitude
from .search import nearest_per_key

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
    mag = error_magnitude(polygons)
    rb = max(1, BLOCK // P)
    for s in range(0, N, rb):
        block = rays.take(slice(s, min(N, s + rb)))
        pairs = AllPairs(block, polygons)  # lives until the next block's is made (AllPairs)
        ri, pi, t, terr = cull(block, polygons, pairs, counters, mag)
        yield ri + s, pi, t, terr


def intersect(rays: Rays, polygons, counters: CullingCounters):
    """Nearest hit of every ray: (polygon index or -1, t)."""
    N = len(rays)
    hit_p = np.full(N, -1, dtype=np.int64)
    hit_t = np.full(N, np.inf)
    for ri, pi, t, terr in candidate_hits(rays, polygons, counters):
        # ri is sorted (the block's pairs come row by row): its distinct rays by a mask, not
        # np.unique (hash-based in numpy 2, and a sort in 1.x, for what is already in order)
        first = np.ones(len(ri), dtype=bool)
        np.not_equal(ri[1:], ri[:-1], out=first[1:])
        rows = ri[first]
        local = np.cumsum(first) - 1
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

    A search.Search: the ray tree and the shading ask it for hits, so that another search (the
    octree of Algorithms C and D) can take its place without changing them.
    """

    name = "brute force"

    def __init__(self, polygons):
        self.polygons = polygons

    def intersect(self, rays: Rays, counters: CullingCounters):
        return intersect(rays, self.polygons, counters)

    def transmittance(self, rays: Rays, kt_of_polygon: np.ndarray, counters: CullingCounters):
        return transmittance(rays, self.polygons, kt_of_polygon, counters)
