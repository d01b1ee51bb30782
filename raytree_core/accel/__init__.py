"""The search for hits.

* search.py: the protocol every search implements (``Search``: intersect, transmittance, name),
  the nearest-candidate rule (``nearest_per_key``), and which search C and D use
  (``make_search``, ``MIN_POLYGONS``);
* culling.py: the paper's culling tests a to d and the one pipeline that runs them in order and
  counts them (``cull``, ``CullingCounters``), over a block of all pairs (``AllPairs``) or a
  list of pairs (``ListedPairs``);
* brute_force.py: the search of Algorithms A and B (``BruteForce``), every ray against every
  polygon in blocks;
* octree.py: the search of Algorithms C and D (``Octree``), the polygons of the cells a ray
  crosses.
"""
