"""The octree of Algorithms C and D (the paper's conclusion): the polygons kept in the cells of an
octree over their bounding boxes, so that a ray tests only the polygons of the cells it crosses.

Why an octree, and this one:

* Built level by level in numpy: every node whose cell holds more than ``LEAF_SIZE`` polygons is
  split at its middle into eight; a polygon goes to every child its bounding box touches. A
  node is not split when a child would keep all its polygons (large polygons spanning the
  middle: splitting them only copies them), when its children would hold more than
  ``SPLIT_GROWTH`` times its polygons (cells no larger than the polygons: on a dense mesh the
  references multiply, 19 per polygon at depth 12 on a 70k-polygon scan, and the rays descend
  further for nothing), or at ``MAX_DEPTH``. Empty children are not visited. The cells of an
  octree do not overlap, so the order of the cells along a ray is exact and a ray can stop at
  the first cell holding a hit nearer than the next cell; and it adapts to where the polygons
  are. A uniform grid does not (a small detailed object in a large room gets one cell) and
  walks empty space cell by cell; a BVH holds each polygon once, but its boxes overlap, so
  near-to-far order and early stopping are only approximate.
* Traversal is batched (no Python loop per ray): one breadth-first descent per ray lists every
  non-empty leaf its segment crosses, with the distance at which it enters it (one numpy step
  per level: every (ray, node) pair expands to the children it meets, by the slab test,
  ``crossed_cells``); then each ray's leaves are tested near to far in waves of doubling
  length (``_rounds``, ``_waves``). A ray leaves as soon as the next leaf starts past its best
  hit (``intersect``), or it has an opaque polygon on its segment (``transmittance``), so a
  shadow ray blocked near its origin tests no polygon beyond.
* Boxes inside the cells. On a dense mesh the polygons of a cell are a patch across it, which
  most rays crossing the cell pass by. Every non-empty node keeps the box of the polygons'
  boxes below it (within its cell) and the same box without its largest polygon: the descent
  enters a node only if the ray meets its box (the one without the polygon the ray leaves, if
  that is the largest: rays from a floor skip the floor's cells), and a polygon of a leaf
  reaches the culling tests only if the ray meets the polygon's own box (``_meets_box``).
  Measured on a 70k-polygon scan: half the (ray, node) expansions, and 1 pair in 17 of those
  tested before. The same slab test and slack as the cells', so no polygon the ray meets is
  dropped: its hit point lies in its box as it lies in its cell. A group of rays is bounded in
  (ray, polygon) pairs: the memory does not grow with the polygon count. Uniqueness of pairs
  is by sorting and merging, never by hashing (numpy 2's ``np.unique`` hashes, many times
  slower). The descent's arrays are laid out a row per quantity (numpy is many times faster on
  long rows than on rows of two or three).
* The paper's tests a to d run through the one culling pipeline (culling.cull, with the brute
  force's error bounds), pair by pair (culling.ListedPairs) on the polygons of the visited
  cells, so the counters keep their meaning: ``tested`` counts the (ray, polygon) pairs the
  octree let through (its cells and boxes; each pair once, even when the polygon sits in
  several cells the ray crosses), and each test's rejections among them.

Exactness. The nearest hit is chosen among the candidates found with the same rule as the brute
force (search.nearest_per_key: ties within the error bounds go to the lowest polygon index).
Polygon boxes are padded by their rounding margin and the slab test has a slack (in t and, for
the boxes, in space), so a polygon the ray meets is always in a cell the ray is found to cross
and passes the box tests; a ray goes on while the cells
ahead start within ``TIE_MARGIN`` (relative to the scene's size) of its best hit, so
polygons that tie with the best hit are found too. Hence the same polygon as the brute force
at every ray (test_13), and the same t to the bit: both take t from the same per-pair
arithmetic (culling.AllPairs.nd_of), so the images agree (test_19).

The search protocol (search.py) is the octree's interface; ``MIN_POLYGONS`` lives there and is
re-exported here; ``make_search`` (which search C and D use) is the family's, in __init__.py.
"""

from __future__ import annotations

import time

import numpy as np

from ..geometry.rays import Rays
from .culling import EPS, CullingCounters, ListedPairs, cull, error_magnitude
from .search import MIN_POLYGONS, nearest_per_key

__all__ = ["MIN_POLYGONS", "Octree", "polygon_boxes"]

LEAF_SIZE = 8  # a cell with more polygons than this is split (if splitting helps)
MAX_DEPTH = 12  # levels below the root: cells of 1/4096 of the scene's size at most
RAYS_PER_CHUNK = 1 << 14  # bounds the (ray, cell) and (ray, polygon) arrays of one batch
TIE_MARGIN = 1e-7  # relative to the scene's size: how far past its best hit a ray looks on
DESCENT_RAYS = 1 << 13  # rays per descent batch (measured, crossed_cells); at most 2^15
SPLIT_GROWTH = 2  # a node splits only if its children hold at most this many times its polygons
FIRST_WAVE = 2  # leaves of every ray tested in the first wave; each next wave about doubles
KEYS_PER_STEP = 1 << 21  # polygons in the leaves of one group of rays, at most about
PAIRS_PER_TEST = 1 << 15  # (ray, polygon) pairs given to the culling tests at once: in cache


# (8, 3): octant bit k set = upper half on axis k (octant = x + 2 y + 4 z)
_BITS = np.stack([(np.arange(8) >> k) & 1 for k in range(3)], axis=1).astype(bool)
# (64, 8): for a box that reaches the lower half of axis k (bit 2k of the row) and the upper
# half (bit 2k + 1), the octants it touches: one lookup instead of eight three-axis tests
_CODES = np.arange(64)[:, None, None] >> (2 * np.arange(3) + _BITS)  # (64, 8, 3)
_OCTANTS = (_CODES & 1).astype(bool).all(axis=2)
# the same as lists: per code, how many octants, and which (ascending; -1 beyond): a pair's
# children are made by a repeat of the pair (most touch one octant) rather than a nonzero over
# eight flags per pair (the build's slowest step, 2x slower on the 70k scan)
_OCTANT_COUNT = _OCTANTS.sum(axis=1)
_OCTANT_LIST = np.where(
    np.arange(8) < _OCTANT_COUNT[:, None], np.argsort(~_OCTANTS, axis=1, kind="stable"), -1
)


def polygon_boxes(polygons):
    """Axis-aligned bounding box (lo, hi) of every polygon, padded by its rounding margin."""
    starts = polygons.offsets[:-1]
    lo = np.minimum.reduceat(polygons.vertices, starts, axis=0)
    hi = np.maximum.reduceat(polygons.vertices, starts, axis=0)
    pad = (64 * EPS * polygons.magnitude)[:, None]
    return lo - pad, hi + pad


class Octree:
    """Search of Algorithms C and D (a search.Search): the brute force's answers, found among
    the polygons of the cells each ray crosses."""

    name = "octree"

    def __init__(
        self,
        polygons,
        leaf_size: int = LEAF_SIZE,
        max_depth: int = MAX_DEPTH,
        split_growth: float = SPLIT_GROWTH,
    ):
        t0 = time.perf_counter()
        self.polygons = polygons
        self.P = len(polygons)
        # (ray, polygon) keys: ray << _shift | polygon (_waves)
        self._shift = max(1, (self.P - 1).bit_length())
        self._mask = (1 << self._shift) - 1
        plo, phi = polygon_boxes(polygons)
        self.box_rows = np.ascontiguousarray(np.concatenate([plo, phi], axis=1).T)
        root_lo, root_hi, self.scale = _root_cell(plo, phi)
        tree = _Builder(plo, phi, leaf_size, max_depth, split_growth)
        self.depth = tree.build(root_lo, root_hi)
        # per node, the planes of its cell per axis (low side, middle, high side): row 3 k + j is
        # plane j on axis k, a node per column, what the descent gathers (node-major rows: the
        # descent works on long rows, where numpy is fast, not on rows of three); lo, mid and
        # hi, (nodes, 3), are views of it
        lo, hi = np.concatenate(tree.los), np.concatenate(tree.his)
        del tree.los, tree.his
        self.planes = np.ascontiguousarray(
            np.stack([lo, (lo + hi) / 2, hi], axis=2).reshape(-1, 9).T
        )
        # the middle: the same numbers the children's cells are made of
        self.lo, self.mid, self.hi = (self.planes[k::3].T for k in range(3))
        self.first_child = np.concatenate(tree.first_child)
        self.leaf_start = np.concatenate(tree.leaf_start)
        self.leaf_count = np.concatenate(tree.leaf_count)
        self.leaf_polys = np.concatenate(tree.leaf_polys)
        # A node is worth visiting when some polygon is below it.
        self.nonempty = _propagate_nonempty(self.first_child, self.leaf_count > 0, self.depth)
        # per non-empty node, the box of the polygons' boxes below it, within its cell (rows as
        # box_rows, a column per such node, ``node_box`` its column, -1 for an empty node): the
        # descent enters a node only if the ray meets that box (_descend)
        sizes = [len(fc) for fc in tree.first_child]
        self.node_box, rows, self.node_big = _node_boxes(self, sizes, plo, phi)
        # a column per box: the nodes' boxes, then the same without their largest polygon
        # (``node_big``: a ray leaving that polygon, as from a floor, takes that one)
        self.node_box_rows = np.ascontiguousarray(np.concatenate([rows[:6], rows[6:]], axis=1))
        without_empty = (rows[6:9] > rows[9:12]).any(axis=0)
        self.node_box_empty = np.concatenate([np.zeros(rows.shape[1], bool), without_empty])
        self.build_seconds = time.perf_counter() - t0
        self._mag = error_magnitude(polygons)  # the culling pipeline's, as the brute force's

    def __getstate__(self):
        # lo, mid and hi are views of planes: a pickle (to a worker process) would copy them
        # as arrays of their own, a fifth of its bytes (70k scan: 22.8 -> 17.8 MB)
        state = dict(self.__dict__)
        for name in ("lo", "mid", "hi"):
            state.pop(name, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self.lo, self.mid, self.hi = (self.planes[k::3].T for k in range(3))

    def info(self) -> dict:
        leaves = (self.first_child < 0) & (self.leaf_count > 0)
        return {
            "nodes": int(len(self.lo)),
            "leaves": int(leaves.sum()),
            "depth": int(self.depth),
            "polygon_references": int(len(self.leaf_polys)),
            "build_seconds": round(self.build_seconds, 4),
        }

    # ------------------------------------------------------------------ traversal

    def crossed_cells(self, rays: Rays, ray, t_lo, t_hi):
        """The non-empty leaf cells that the stretch [t_lo, t_hi] of each ray of ``ray`` (indices
        into ``rays``, increasing) crosses: (ray index, cell id, distance at which the ray
        enters the cell, or t_lo if it starts inside) triples, sorted by ray, then distance,
        then cell (the order in which ``_waves`` tests a ray's leaves).

        In batches of ``DESCENT_RAYS`` rays (measured on a 70k-polygon mesh: 16,384 rays at
        once made the descent 1.5x slower when every ray entered every cell it crossed, so
        2048; since the boxes prune the cells (``node_box``) 8192 are 4 to 8% faster than
        2048 over the whole traversal, 16,384 alike).
        Each batch is sorted on its own (its rays follow the previous batch's), on the ray's
        rank within the batch as a 16-bit key, which numpy sorts by radix: 2.7x faster than
        one lexsort of the whole group (numpy 1.26).
        """
        parts = []
        for s in range(0, len(ray), DESCENT_RAYS):
            part = slice(s, s + DESCENT_RAYS)
            local, cell, enter = self._descend(rays, ray[part], t_lo[part], t_hi[part])
            order = np.lexsort((cell, enter, local.astype(np.int16)))
            parts.append((ray[part][local[order]], cell[order], enter[order]))
        if not parts:
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        return tuple(np.concatenate(v) for v in zip(*parts, strict=True))

    def _descend(self, rays: Rays, ray, t_lo, t_hi):
        """crossed_cells for one batch, unsorted, the rays by their rank in ``ray``.
        Breadth-first: per level, every (stretch, node) pair crossing its node's cell and the
        box of the polygons below it (``node_box``: on a dense mesh a patch across the cell,
        which most rays pass by) is kept; a leaf's pair is an answer, an inner node's expands
        to those of its non-empty children that the stretch crosses (``_child_slabs``)."""
        o = rays.origin[ray]
        with np.errstate(divide="ignore"):
            inv = 1.0 / rays.direction[ray]
        sl = 1e-9 * (self.scale + np.abs(o).max(axis=1))
        lo_b, hi_b = t_lo - sl, t_hi + sl
        tn, tf = self._root_slab(o, inv)
        ok = (tn <= tf + sl) & (tf >= lo_b) & (tn <= hi_b) & self.nonempty[0]
        sel = np.nonzero(ok)[0]  # which stretch each (stretch, node) pair belongs to
        node = np.zeros(len(sel), dtype=np.int64)
        enter = np.maximum(tn[sel], lo_b[sel])
        # per ray, what _child_slabs needs, a row each: origin, 1 / direction, the stretch's
        # start and end widened by the slack, the slack
        per_ray = np.concatenate([o.T, inv.T, lo_b[None], hi_b[None], sl[None]])
        box_ray = _box_rows_of_rays(o, inv, lo_b, hi_b, sl)
        skip = rays.skip[ray]
        out_r, out_c, out_t = [], [], []
        while len(sel):
            fc = self.first_child[node]
            is_leaf = fc < 0
            out_r.append(sel[is_leaf])
            out_c.append(node[is_leaf])
            out_t.append(enter[is_leaf])
            inner = ~is_leaf
            sel, node, fc = sel[inner], node[inner], fc[inner]
            if len(sel) == 0:
                break
            rows, octs, enter = self._child_slabs(node, np.take(per_ray, sel, axis=1))
            child = fc[rows] + octs
            col = self.node_box[child]
            keep = np.nonzero(col >= 0)[0]  # the non-empty children
            sel, node, enter = sel[rows[keep]], child[keep], enter[keep]
            col = col[keep]
            # a ray never meets the polygon it leaves: the box without it, if it is ``big``
            col = np.where(skip[sel] == self.node_big[col], col + len(self.node_big), col)
            keep = _meets_boxes(box_ray, sel, self.node_box_rows, col)
            keep &= ~self.node_box_empty[col]
            sel, node, enter = sel[keep], node[keep], enter[keep]
        return np.concatenate(out_r), np.concatenate(out_c), np.concatenate(out_t)

    def _root_slab(self, o, inv):
        """Slab interval (tn, tf) of the root's cell for rays (o, 1 / direction)."""
        with np.errstate(invalid="ignore", over="ignore"):
            t1 = (self.lo[0] - o) * inv
            t2 = (self.hi[0] - o) * inv
        # A direction component of 0 gives +-inf, or nan (0 * inf) for a ray in the slab's own
        # plane. np.minimum and np.maximum keep the nan, and fmax and fmin across the axes skip
        # it: a ray in a plane of the slab has no bound on that axis (it is in the slab).
        tn = np.fmax.reduce(np.minimum(t1, t2), axis=1)
        tf = np.fmin.reduce(np.maximum(t1, t2), axis=1)
        return tn, tf

    def _child_slabs(self, node, per_ray):
        """Which of the eight children of each (ray, inner node) pair the ray's stretch crosses:
        (pair, octant, distance at which the ray enters the child's cell). ``per_ray`` holds a
        row per quantity, a column per pair: origin (3), 1 / direction (3), the stretch's start
        and end widened by the slack, and the slack (_descend).

        The distances to the node's three planes per axis (low side, middle, high side) give
        each half's interval per axis, clipped to the stretch there, before the eight children
        are formed: a child's interval is the intersection of three of them, and it is crossed
        when not empty (up to the slack). The clipping at the halves makes the test
        ``max(tn, start) <= min(tf, end) + slack``, a superset by one slack of the unclipped
        test's children, in a third of its passes over (child, pair) arrays. Every array is
        laid out a row per quantity (numpy runs long rows many times faster than rows of
        two or three: measured 20x on the broadcasts of this step).
        """
        n = len(node)
        planes = np.take(self.planes, node, axis=1)  # (9, n)
        lo_t = np.empty((3, 2, n))  # (axis, half, pair); nan: no bound
        hi_t = np.empty((3, 2, n))
        with np.errstate(invalid="ignore", over="ignore"):
            for k in range(3):
                T = planes[3 * k : 3 * k + 3]
                T -= per_ray[k]
                T *= per_ray[3 + k]
                np.minimum(T[:2], T[1:], out=lo_t[k])
                np.maximum(T[:2], T[1:], out=hi_t[k])
        # nan (a ray in the plane of a slab) stays out of the clipping: fmax / fmin skip it
        np.fmax(lo_t, per_ray[6], out=lo_t)
        np.fmin(hi_t, per_ray[7], out=hi_t)
        hi_t += per_ray[8]
        # octant = x + 2 y + 4 z (its bit k: the upper half on axis k): (z, y, x, pair)
        tn = np.empty((2, 2, 2, n))
        tf = np.empty((2, 2, 2, n))
        np.fmax(lo_t[2][:, None, None], lo_t[1][None, :, None], out=tn)
        np.fmax(tn, lo_t[0][None, None], out=tn)
        np.fmin(hi_t[2][:, None, None], hi_t[1][None, :, None], out=tf)
        np.fmin(tf, hi_t[0][None, None], out=tf)
        at = np.flatnonzero(tn <= tf)
        octs, rows = np.divmod(at, n)
        return rows, octs, tn.reshape(-1)[at]

    def _rounds(self, rays: Rays, counters: CullingCounters, stop):
        """Walks every ray near to far; yields the candidate hits (ray, polygon, t, t's error)
        after the culling tests, wave by wave. ``stop(active rays, distance walked)`` says which
        rays are done: every cell entered before ``walked`` has been tested.

        One descent per ray lists every leaf its whole segment crosses, with the distance at
        which the ray enters it (``crossed_cells``); the leaves of each ray are then tested in
        the order the ray enters them, in waves of doubling length (``_waves``), so a ray whose
        answer is near (a shadow ray blocked by the next bump of its own surface, a reflected
        ray meeting the mesh again) stops testing polygons there. Measured on a 70k-polygon
        scanned mesh: one descent per ray costs less than a descent per stretch of the segment
        (which restarts at the root every time), though it lists the leaves beyond a near hit.
        Rays go in groups, halved while a group's leaves hold more than ``KEYS_PER_STEP``
        polygons: the memory does not grow with the polygon count.
        """
        with np.errstate(divide="ignore"):
            tn, tf = self._root_slab(rays.origin, 1.0 / rays.direction)
        slack = 1e-9 * (self.scale + np.abs(rays.origin).max(axis=1))
        end = np.minimum(tf, rays.tmax)  # past it the ray is outside the root's cell
        start = np.maximum(tn, 0.0)
        active = np.nonzero((tn <= tf + slack) & (start <= end + slack))[0]
        with np.errstate(divide="ignore"):
            inv = 1.0 / rays.direction
        ray_rows = _box_rows_of_rays(rays.origin, inv, start - slack, end + slack, slack)
        group = len(rays)  # rays per step: halved while a step's pairs exceed KEYS_PER_STEP
        s = 0
        while s < len(active):
            part = active[s : s + group]
            s += group  # before ``group`` changes
            ri, cell, enter = self.crossed_cells(rays, part, start[part], end[part])
            if int(self.leaf_count[cell].sum()) > KEYS_PER_STEP:
                group = max(1, group // 2)  # bounds the memory, whatever the polygon count
            yield from self._waves(rays, ray_rows, (ri, cell, enter), counters, stop)

    def _waves(self, rays: Rays, ray_rows, leaves, counters, stop):
        """The culling tests on the polygons of the (ray, leaf) pairs, each ray's leaves in the
        order it enters them: the first ``FIRST_WAVE`` leaves of every ray, then twice as many,
        and so on, until ``stop`` or the last leaf. A polygon in several leaves of a ray is
        tested once (``seen``). The pairs come sorted (``crossed_cells``), so each ray's leaves
        are one run (``head``, ``count``): a wave gathers its leaves from the runs of the rays
        still going, and the rays that stop leave the short per-ray arrays (compaction), not
        masks over every pair left. A (ray, polygon) key is ray << ``_shift`` | polygon, the
        order of (ray, polygon), unpacked by a shift and a mask (an integer division by P cost
        more than the sort of the keys). Only the pairs whose polygon's box the ray's segment
        meets (``_meets_box``) are keys."""
        ri, cell, enter = leaves
        o_norm = np.linalg.norm(rays.origin, axis=1)  # cull's, once per group, not per call
        first = np.ones(len(ri), dtype=bool)
        np.not_equal(ri[1:], ri[:-1], out=first[1:])
        head = np.nonzero(first)[0]
        count = np.diff(np.append(head, len(ri)))
        going = ri[head]  # the rays still going, with the run of their leaves (head, count)
        seen = np.zeros(0, dtype=np.int64)  # sorted (ray, polygon) keys tested so far
        lo, hi = 0, FIRST_WAVE
        while len(going):
            n_now = np.minimum(count, hi) - lo  # >= 1: every going ray has a leaf at rank lo
            at = np.repeat(head + lo - (np.cumsum(n_now) - n_now), n_now)
            at += np.arange(len(at))
            r, p = self._leaf_pairs(np.repeat(going, n_now), cell[at])
            meets = self._meets_box(ray_rows, r, p)
            keys = _sorted_unique((r[meets] << self._shift) | p[meets])
            keys, seen = _new_keys(keys, seen)
            for k in range(0, len(keys), PAIRS_PER_TEST):
                part = keys[k : k + PAIRS_PER_TEST]
                pri, ppi = part >> self._shift, part & self._mask
                pairs = ListedPairs(rays, self.polygons, pri, ppi)
                yield cull(rays, self.polygons, pairs, counters, self._mag, o_norm)
            more = np.nonzero(count > hi)[0]  # the rays with a leaf at rank hi, their next
            more = more[~stop(going[more], enter[head[more] + hi])]
            if len(more) < len(going):
                head, count, going = head[more], count[more], going[more]
                alive = np.zeros(len(rays), dtype=bool)
                alive[going] = True
                seen = seen[alive[seen >> self._shift]]  # forget the keys of rays that left
            lo, hi = hi, 2 * hi + FIRST_WAVE

    def _leaf_pairs(self, ri, cell):
        """(ray, polygon) for every polygon of every (ray, cell) pair."""
        cnt = self.leaf_count[cell]
        # the position in leaf_polys: the leaf's start plus the rank within its run
        at = np.repeat(self.leaf_start[cell] - (np.cumsum(cnt) - cnt), cnt)
        at += np.arange(len(at))
        return np.repeat(ri, cnt), self.leaf_polys[at]

    def _meets_box(self, ray_rows, r, p):
        """Whether the segment of ray ``r`` meets the padded box of polygon ``p`` (pairs;
        ``_meets_boxes``). On a dense mesh a leaf's polygons are a patch across its cell, which
        most rays crossing the cell pass by: measured on the 70k scan, 1 pair in 7 of those
        listed passes, for a fraction of the culling tests' cost per pair. The hit point of a
        polygon that culling.cull finds on the segment lies in its box, as it lies in a leaf
        the ray crosses: the test drops no candidate."""
        return _meets_boxes(ray_rows, r, self.box_rows, p)

    # ------------------------------------------------------------------ the search interface

    def intersect(self, rays: Rays, counters: CullingCounters):
        """Nearest hit of every ray: (polygon index or -1, t), as BruteForce.intersect."""
        N = len(rays)
        hit_p = np.full(N, -1, dtype=np.int64)
        hit_t = np.full(N, np.inf)
        for s in range(0, N, RAYS_PER_CHUNK):
            e = min(N, s + RAYS_PER_CHUNK)
            hit_p[s:e], hit_t[s:e] = self._intersect_chunk(rays.take(slice(s, e)), counters)
        return hit_p, hit_t

    def _intersect_chunk(self, rays: Rays, counters):
        N = len(rays)
        best_t = np.full(N, np.inf)
        margin = TIE_MARGIN * (self.scale + np.abs(rays.origin).max(axis=1))
        found = []

        def stop(active, walked):
            # every cell that starts before ``walked`` is visited: none nearer is left
            return walked > best_t[active] + margin[active]

        for ri, pi, t, terr in self._rounds(rays, counters, stop):
            np.minimum.at(best_t, ri, t)
            found.append((ri, pi, t, terr))
        if not found:
            return np.full(N, -1, dtype=np.int64), best_t
        ri, pi, t, terr = (np.concatenate(v) for v in zip(*found, strict=True))
        return nearest_per_key(ri, pi, t, terr, N)

    def transmittance(self, rays: Rays, kt_of_polygon: np.ndarray, counters: CullingCounters):
        """Shadow rays: the product of the kt of every polygon each segment crosses; a segment
        stops at its first opaque polygon (S = 0 whatever else it crosses)."""
        N = len(rays)
        S = np.ones(N)
        for s in range(0, N, RAYS_PER_CHUNK):
            e = min(N, s + RAYS_PER_CHUNK)
            S[s:e] = self._transmittance_chunk(rays.take(slice(s, e)), kt_of_polygon, counters)
        return S

    def _transmittance_chunk(self, rays: Rays, kt_of_polygon, counters):
        S = np.ones(len(rays))

        def stop(active, walked):
            return S[active] == 0

        for ri, pi, _t, _terr in self._rounds(rays, counters, stop):
            np.multiply.at(S, ri, kt_of_polygon[pi])
        return S


def _root_cell(plo, phi):
    """The root's cell (lo, hi) around every polygon box, and the scene's scale (its size plus
    its distance from the origin, what the slacks are relative to)."""
    root_lo, root_hi = plo.min(axis=0), phi.max(axis=0)
    size = float((root_hi - root_lo).max())
    scale = size + float(np.abs(np.concatenate([root_lo, root_hi])).max())
    # A flat scene (all polygons in one plane) still gets a box of some thickness.
    return root_lo - 1e-9 * scale, root_hi + 1e-9 * scale, scale


class _Builder:
    """The octree built level by level, in numpy: per level, which nodes split (``_split_level``),
    the leaves' polygons and the split nodes' first child (``_leaves``), the children's cells
    (``_child_cells``). Node arrays are appended per level, in the order of the node ids."""

    def __init__(self, plo, phi, leaf_size: int, max_depth: int, split_growth: float):
        self.plo, self.phi = plo, phi
        # per axis, contiguous: a gather of one coordinate of many boxes reads one row
        self.plo_axes, self.phi_axes = np.ascontiguousarray(plo.T), np.ascontiguousarray(phi.T)
        self.leaf_size, self.max_depth, self.split_growth = leaf_size, max_depth, split_growth
        self.los, self.his, self.first_child = [], [], []
        self.leaf_start, self.leaf_count, self.leaf_polys = [], [], []
        self.n_nodes = 1
        self.n_leaf_polys = 0

    def build(self, root_lo, root_hi) -> int:
        """Builds every level from the root's cell; returns the depth."""
        P = len(self.plo)
        lo, hi = root_lo[None], root_hi[None]
        self.los.append(lo)
        self.his.append(hi)
        pn = np.zeros(P, dtype=np.int64)  # (node within level, polygon) pairs
        pp = np.arange(P, dtype=np.int64)
        depth = 0
        while True:
            counts = np.bincount(pn, minlength=len(lo))
            if depth < self.max_depth:
                split = counts > self.leaf_size
            else:
                split = np.zeros(len(lo), bool)
            child_pn = child_pp = None
            if split.any():
                child_pn, child_pp = self._split_level(lo, hi, pn, pp, counts, split)
            n_split = self._leaves(split, counts, pn, pp)
            if n_split == 0:
                return depth
            lo, hi = self._child_cells(lo[split], hi[split])
            pn, pp = child_pn, child_pp
            depth += 1

    def _split_level(self, lo, hi, pn, pp, counts, split):
        """The (child, polygon) pairs of the nodes that ``split`` (changed in place: a node
        that would not progress stays a leaf). A polygon goes to every child its box touches;
        children are numbered 8 x (rank among split nodes) + octant."""
        mid = (lo + hi) / 2
        sel = split[pn]
        spn, spp = pn[sel], pp[sel]
        # per pair, six bits: on axis k, the box reaches the lower half (bit 2k), the upper
        # half (bit 2k + 1)
        code = np.zeros(len(spn), dtype=np.int64)
        for k in range(3):
            m = mid[:, k][spn]
            code |= (self.plo_axes[k][spp] <= m).astype(np.int64) << (2 * k)
            code |= (self.phi_axes[k][spp] >= m).astype(np.int64) << (2 * k + 1)
        # pair x octant, in the order of pairs then octants (_OCTANTS' rows, as lists)
        count = _OCTANT_COUNT[code]
        rows = np.repeat(np.arange(len(code)), count)
        within = np.arange(len(rows)) - np.repeat(np.cumsum(count) - count, count)
        octs = _OCTANT_LIST[code[rows], within]
        split_rank = np.cumsum(split) - 1
        child_pn = split_rank[spn[rows]] * 8 + octs
        child_pp = spp[rows]
        # No progress: a child keeps every polygon of its parent. Such a node stays a leaf (its
        # polygons all cross the middle; splitting would only copy them).
        per_child = np.bincount(child_pn, minlength=8 * int(split.sum())).reshape(-1, 8)
        stuck = per_child.max(axis=1) >= counts[split]
        # Cells no larger than their polygons: each polygon would go to several children, the
        # references multiply and the rays descend further for little gain.
        stuck |= per_child.sum(axis=1) > self.split_growth * counts[split]
        if stuck.any():
            split_ids = np.nonzero(split)[0]
            split[split_ids[stuck]] = False
            keep_rows = ~stuck[child_pn // 8]
            child_pn, child_pp = child_pn[keep_rows], child_pp[keep_rows]
            new_rank = np.cumsum(~stuck) - 1
            child_pn = new_rank[child_pn // 8] * 8 + child_pn % 8
        return child_pn, child_pp

    def _leaves(self, split, counts, pn, pp) -> int:
        """Records this level's nodes: the leaves' polygons, grouped by node, and the first
        child of every split node (eight children each, numbered after every node so far).
        Returns how many nodes split."""
        n_level = len(split)
        leaf = ~split
        fc = np.full(n_level, -1, dtype=np.int64)
        ls = np.zeros(n_level, dtype=np.int64)
        lc = np.where(leaf, counts, 0)
        lsel = leaf[pn]
        order = np.argsort(pn[lsel], kind="stable")
        self.leaf_polys.append(pp[lsel][order])
        ls[leaf] = self.n_leaf_polys + (np.cumsum(lc) - lc)[leaf]
        self.n_leaf_polys += int(lc.sum())
        n_split = int(split.sum())
        fc[split] = self.n_nodes + 8 * np.arange(n_split)
        self.n_nodes += 8 * n_split
        self.first_child.append(fc)
        self.leaf_start.append(ls)
        self.leaf_count.append(lc)
        return n_split

    def _child_cells(self, slo, shi):
        """The children's cells of the split nodes' cells (slo, shi), eight per node in octant
        order; recorded, and returned as the next level's."""
        smid = (slo + shi) / 2
        clo = np.where(_BITS[None], smid[:, None, :], slo[:, None, :]).reshape(-1, 3)
        chi = np.where(_BITS[None], shi[:, None, :], smid[:, None, :]).reshape(-1, 3)
        self.los.append(clo)
        self.his.append(chi)
        return clo, chi


def _node_boxes(tree, sizes, plo, phi):
    """Per non-empty node, the box of the polygons' boxes (plo, phi) below it, clipped to its
    cell, and the same box without the largest of those polygons (``big``, the largest box,
    ties to the highest index): (column per node or -1 if empty, (12, columns) rows of low x,
    y, z and high x, y, z of the box, then of the box without ``big`` (empty: low > high),
    ``big`` per column). Level by level from the deepest (``sizes``: the nodes per level, in
    id order): a leaf's from its polygons, an inner node's from its children's (a child holds
    the node's ``big`` only if it is its own ``big`` too)."""
    order = np.lexsort((np.arange(len(plo)), (phi - plo).sum(axis=1)))
    rank = np.empty(len(plo), dtype=np.int64)
    rank[order] = np.arange(len(plo))
    col = np.full(len(tree.first_child), -1, dtype=np.int64)
    parts, bigs, n_cols = [], [], 0
    empty = np.array([[np.inf] * 3 + [-np.inf] * 3] * 2).reshape(12, 1)
    below, below_big = empty, np.array([-1])  # the level below's, and a column for empty
    ends = np.cumsum(sizes)
    for end, size in zip(ends[::-1], sizes[::-1], strict=True):
        ids = np.arange(end - size, end)
        ids = ids[tree.nonempty[ids]]
        rows, big = np.empty((12, len(ids))), np.empty(len(ids), dtype=np.int64)
        inner = tree.first_child[ids] >= 0
        rows[:, ~inner], big[~inner] = _leaf_boxes(tree, ids[~inner], plo, phi, (order, rank))
        kids = col[tree.first_child[ids[inner]][:, None] + np.arange(8)]  # (inner, 8)
        last = below.shape[1] - 1
        kids = np.where(kids >= 0, kids - (n_cols - last), last)
        kid_big = below_big[kids]
        kid_rank = np.where(kid_big >= 0, rank[kid_big], -1)  # -1: an empty child
        big[inner] = kid_big[np.arange(len(kids)), np.argmax(kid_rank, axis=1)]
        got = below[:, kids]  # (12, inner, 8)
        # without ``big``: a child's box without it where the child holds it, else its box
        got[6:] = np.where(kid_big == big[inner][:, None], got[6:], got[:6])
        rows[0:3, inner], rows[6:9, inner] = got[0:3].min(axis=2), got[6:9].min(axis=2)
        rows[3:6, inner], rows[9:12, inner] = got[3:6].max(axis=2), got[9:12].max(axis=2)
        col[ids] = n_cols + np.arange(len(ids))
        n_cols += len(ids)
        parts.append(rows)
        bigs.append(big)
        below = np.concatenate([rows, empty], axis=1)
        below_big = np.append(big, -1)
    return col, np.concatenate(parts, axis=1), np.concatenate(bigs)


def _leaf_boxes(tree, leaves, plo, phi, ranked):
    """_node_boxes for ``leaves`` (leaves with polygons, in node order: their runs of
    leaf_polys follow each other; ``ranked``: the polygons in order of size, and their rank):
    (12, leaves) rows, big per leaf. In blocks of leaves (bounded memory)."""
    order, rank = ranked
    out, big = np.empty((12, len(leaves))), np.empty(len(leaves), dtype=np.int64)
    step = 1 << 16
    for s in range(0, len(leaves), step):
        part = leaves[s : s + step]
        first = tree.leaf_start[part]
        end = first[-1] + tree.leaf_count[part[-1]]
        polys = tree.leaf_polys[first[0] : end]
        at = first - first[0]
        big[s : s + step] = order[np.maximum.reduceat(rank[polys], at)]
        lo, hi = np.take(plo, polys, axis=0), np.take(phi, polys, axis=0)
        for k, (a, b) in enumerate(((lo, hi), (lo, hi))):
            if k:  # the box without ``big``
                mine = polys == np.repeat(big[s : s + step], tree.leaf_count[part])
                a[mine], b[mine] = np.inf, -np.inf
            box_lo = np.minimum.reduceat(a, at, axis=0)
            box_hi = np.maximum.reduceat(b, at, axis=0)
            out[6 * k : 6 * k + 3, s : s + step] = np.maximum(box_lo, tree.lo[part]).T
            out[6 * k + 3 : 6 * k + 6, s : s + step] = np.minimum(box_hi, tree.hi[part]).T
    return out, big


def _propagate_nonempty(first_child, nonempty, depth):
    """A node is non-empty when it is a leaf with polygons or has a non-empty child: one
    vectorized step per level, from the leaves up."""
    nonempty = nonempty.copy()
    inner = np.nonzero(first_child >= 0)[0]
    children = first_child[inner][:, None] + np.arange(8)
    for _ in range(depth):
        nonempty[inner] = nonempty[children].any(axis=1)
    return nonempty


def _sorted_unique(keys):
    """np.unique by a sort and a mask (np.unique of numpy 2 hashes, many times slower here)."""
    keys = np.sort(keys)
    if len(keys) < 2:
        return keys
    keep = np.empty(len(keys), dtype=bool)
    keep[0] = True
    np.not_equal(keys[1:], keys[:-1], out=keep[1:])
    return keys[keep]


def _new_keys(keys, seen):
    """The sorted unique ``keys`` not in the sorted set ``seen``, and the set with them."""
    if len(seen) == 0:
        return keys, keys
    keys = keys[~_sorted_isin(keys, seen)]
    seen = np.concatenate([seen, keys])
    seen.sort(kind="stable")  # two sorted runs: timsort merges them
    return keys, seen


def _sorted_isin(keys, sorted_set):
    """np.isin for a sorted array of unique keys (one binary search each)."""
    at = np.searchsorted(sorted_set, keys)
    at = np.minimum(at, len(sorted_set) - 1)
    return sorted_set[at] == keys


def _box_rows_of_rays(o, inv, lo_b, hi_b, sl):
    """What _meets_boxes needs of each ray (origin ``o``, 1 / direction, the segment's start
    and end widened by the slack ``sl``), a row per quantity: the origin plus and minus the
    slack (a box's low side minus the first is its low side grown by the slack, relative to
    the origin: one subtraction for both), 1 / direction, the start, the end plus the
    slack."""
    return np.concatenate([(o + sl[:, None]).T, (o - sl[:, None]).T, inv.T, [lo_b, hi_b + sl]])


def _meets_boxes(ray_rows, r, box_rows, b):
    """Whether the segment of ray ``r`` meets box ``b`` (pairs): the descent's slab test, with
    its slack both in t and in space (each box grown by it). ``ray_rows`` is
    _box_rows_of_rays' (a column per ray), ``box_rows`` the boxes' low x, y, z and high x, y,
    z, a column per box. In slices of ``PAIRS_PER_TEST`` pairs, whose arrays stay in cache
    (one slice of millions ran 2x slower)."""
    meets = np.empty(len(r), dtype=bool)
    for s in range(0, len(r), PAIRS_PER_TEST):
        part = slice(s, s + PAIRS_PER_TEST)
        R = np.take(ray_rows, r[part], axis=1)
        B = np.take(box_rows, b[part], axis=1)
        with np.errstate(invalid="ignore", over="ignore"):
            B -= R[:6]
            B[:3] *= R[6:9]
            B[3:] *= R[6:9]
        # nan (a ray in the plane of a side) stays out, as in _child_slabs: fmax / fmin skip it
        lo = np.minimum(B[:3], B[3:])
        hi = np.maximum(B[:3], B[3:])
        tn = np.fmax(np.fmax(lo[0], lo[1]), np.fmax(lo[2], R[9]))
        tf = np.fmin(np.fmin(hi[0], hi[1]), np.fmin(hi[2], R[10]))
        meets[part] = tn <= tf
    return meets
