"""The search for hits.

* search.py: the protocol every search implements (``Search``: intersect, transmittance, name),
  the nearest-candidate rule (``nearest_per_key``), and ``MIN_POLYGONS``;
* here, ``make_search``: which search C and D use (the octree, or the brute force on scenes
  too small to gain);
* culling.py: the paper's culling tests a to d and the one pipeline that runs them in order and
  counts them (``cull``, ``CullingCounters``), over a block of all pairs (``AllPairs``) or a
  list of pairs (``ListedPairs``);
* brute_force.py: the search of Algorithms A and B (``BruteForce``), every ray against every
  polygon in blocks;
* octree.py: the search of Algorithms C and D (``Octree``), the polygons of the cells a ray
  crosses.
"""

from .brute_force import BruteForce
from .octree import Octree
from .search import MIN_POLYGONS, Search

__all__ = ["MIN_POLYGONS", "BruteForce", "Octree", "Search", "make_search"]


def make_search(polygons, min_polygons: int = MIN_POLYGONS) -> Search:
    """The search of Algorithms C and D: an octree, or the brute force below ``min_polygons``
    (where building and walking a tree costs more than it saves)."""
    if len(polygons) < max(1, min_polygons):
        return BruteForce(polygons)
    return Octree(polygons)
