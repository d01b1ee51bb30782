"""The search for hits, written down once: what the ray tree and the shading ask of it, and which
search serves which algorithm.

A *search* answers two queries on a batch of rays (geometry.rays.Rays), kept apart as pbrt keeps
Intersect and IntersectP:

* ``intersect(rays, counters) -> (polygon int64 or -1, t)``: the nearest hit of every ray;
* ``transmittance(rays, kt_of_polygon, counters) -> S``: for shadow rays (section 3.1.3), the
  product of the kt of every polygon each segment crosses (1 unobstructed, 0 behind an opaque
  polygon).

Both run the paper's culling tests a to d (culling.cull) on the ray-polygon pairs the search
proposes, and add to the same culling.CullingCounters. Two searches implement it:
brute_force.BruteForce (Algorithms A and B: every ray against every polygon, the paper's way)
and octree.Octree (Algorithms C and D: the polygons of the cells a ray crosses). The nearest
candidate is chosen by one rule for both (``nearest_per_key``), so they return the same polygon
for every ray.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ..geometry.rays import Rays
from .culling import CullingCounters

# Fewer polygons than this and Algorithms C and D use the brute force: building and walking a
# tree costs more than it saves (chosen by measurement, docs/performance.md;
# scripts/benchmark.py measures the crossover again). Re-exported as octree.MIN_POLYGONS.
MIN_POLYGONS = 64


@runtime_checkable
class Search(Protocol):
    """The protocol of every search; a search may also offer ``info() -> dict`` (the octree's
    size and build time, reported in the render's stats)."""

    name: str

    def intersect(self, rays: Rays, counters: CullingCounters) -> tuple[np.ndarray, np.ndarray]:
        """Nearest hit of every ray: (polygon index or -1, t)."""
        ...

    def transmittance(
        self, rays: Rays, kt_of_polygon: np.ndarray, counters: CullingCounters
    ) -> np.ndarray:
        """The product of the kt of every polygon each segment crosses."""
        ...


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
