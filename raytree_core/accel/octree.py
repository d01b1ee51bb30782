"""The octree of Algorithms C and D (the paper's conclusion): the polygons kept in the cells of an
octree over their bounding boxes, so that a ray tests only the polygons of the cells it crosses.

Why an octree, and this one:

* Built level by level in numpy: every node whose cell holds more than ``LEAF_SIZE`` polygons is
  split at its middle into eight; a polygon goes to every child its bounding box touches. A
  node is not split when a child would keep all its polygons (large polygons spanning the
  middle: splitting them only copies them) or at ``MAX_DEPTH``. Empty children are not
  visited. The cells of an octree do not overlap, so the order of the cells along a ray is
  exact and a ray can stop at the first cell holding a hit nearer than the next cell; and it
  adapts to where the polygons are. A uniform grid does not (a small detailed object in a large
  room gets one cell) and walks empty space cell by cell; a BVH holds each polygon once, but
  its boxes overlap, so near-to-far order and early stopping are only approximate.
* Traversal is batched (no Python loop per ray): the cells a batch of rays crosses are found by
  a breadth-first descent (one numpy step per level: every (ray, node) pair expands to the
  children the ray's segment meets, by the slab test), then sorted by entry distance per ray.
  The rays then visit their cells near to far in *rounds* (1, 2, 4, ... cells per ray per round,
  so a few numpy steps cover a ray's whole path); a ray leaves the batch as soon as it has a hit
  nearer than the entry of its next cell (``intersect``), or an opaque polygon on its segment
  (``transmittance``).
* The paper's tests a to d (culling.py, with the brute force's error bounds) run, pair by pair,
  on the polygons of the visited cells, so the counters keep their meaning: ``tested``
  counts the (ray, polygon) pairs the octree let through (each pair once, even when the polygon
  sits in several cells the ray crosses), and each test's rejections among them.

Exactness. The nearest hit is chosen among the candidates found with the same rule as the brute
force (intersect.nearest_per_key: ties within the error bounds go to the lowest polygon index).
Polygon boxes are padded by their rounding margin and the slab test has a slack, so a polygon
the ray meets is always in a cell the ray is found to cross; a ray goes on to its next cell
while that cell starts within ``TIE_MARGIN`` (relative to the scene's size) of its best hit, so
polygons that tie with the best hit are found too. Hence the same polygon as the brute force
at every ray (test_13). The one possible difference: t comes from a pairwise dot product
instead of a matrix product, which may round differently in the last bit.
"""

from __future__ import annotations

import time

import numpy as np

from ..geometry.rays import Rays, basis
from .brute_force import nearest_per_key
from .culling import (
    EPS,
    CullingCounters,
    plane_distance,
    test_a_not_parallel,
    test_b_in_front,
    test_c_sphere,
    test_d_inside,
)

LEAF_SIZE = 8  # a cell with more polygons than this is split (if splitting helps)
MAX_DEPTH = 12  # levels below the root: cells of 1/4096 of the scene's size at most
# Fewer polygons than this and no tree is built: the brute force is faster (chosen by
# measurement, docs/performance.md; scripts/benchmark.py measures the crossover again).
MIN_POLYGONS = 64
RAYS_PER_CHUNK = 1 << 14  # bounds the (ray, cell) and (ray, polygon) arrays of one batch
TIE_MARGIN = 1e-7  # relative to the scene's size: how far past its best hit a ray looks on
MAX_CELLS_PER_ROUND = 32


_OCTANT_BITS = np.stack([(np.arange(8) >> k) & 1 for k in range(3)], axis=1)  # (8, 3)


def polygon_boxes(polygons):
    """Axis-aligned bounding box (lo, hi) of every polygon, padded by its rounding margin."""
    starts = polygons.offsets[:-1]
    lo = np.minimum.reduceat(polygons.vertices, starts, axis=0)
    hi = np.maximum.reduceat(polygons.vertices, starts, axis=0)
    pad = (64 * EPS * polygons.magnitude)[:, None]
    return lo - pad, hi + pad


class Octree:
    """Search of Algorithms C and D: the interface of intersect.BruteForce over an octree."""

    name = "octree"

    def __init__(self, polygons, leaf_size: int = LEAF_SIZE, max_depth: int = MAX_DEPTH):
        t0 = time.perf_counter()
        self.polygons = polygons
        P = len(polygons)
        self.P = P
        plo, phi = polygon_boxes(polygons)
        root_lo, root_hi = plo.min(axis=0), phi.max(axis=0)
        # A flat scene (all polygons in one plane) still gets a box of some thickness.
        size = float((root_hi - root_lo).max())
        self.scale = size + float(np.abs(np.concatenate([root_lo, root_hi])).max())
        root_lo = root_lo - 1e-9 * self.scale
        root_hi = root_hi + 1e-9 * self.scale
        los, his, first_child, leaf_start, leaf_count = [root_lo[None]], [root_hi[None]], [], [], []
        leaf_polys = []
        n_nodes = 1
        level_nodes = np.array([0])  # global ids of this level's nodes
        level_lo, level_hi = root_lo[None], root_hi[None]
        pn = np.zeros(P, dtype=np.int64)  # (node within level, polygon) pairs
        pp = np.arange(P, dtype=np.int64)
        n_leaf_polys = 0
        depth = 0
        bits = _OCTANT_BITS.astype(bool)  # (8, 3): octant bit k set = upper half on axis k
        while len(level_nodes):
            n_level = len(level_nodes)
            counts = np.bincount(pn, minlength=n_level)
            split = counts > leaf_size if depth < max_depth else np.zeros(n_level, bool)
            child_pn = child_pp = None
            if split.any():
                mid = (level_lo + level_hi) / 2
                sel = split[pn]
                spn, spp = pn[sel], pp[sel]
                m = mid[spn]
                low = plo[spp] <= m  # (pairs, 3): the box reaches the lower half on each axis
                high = phi[spp] >= m
                # pair x octant: octant bit k set = upper half on axis k
                inside = np.where(bits[None], high[:, None, :], low[:, None, :]).all(axis=2)
                rows, octs = np.nonzero(inside)
                split_rank = np.cumsum(split) - 1
                child_pn = split_rank[spn[rows]] * 8 + octs
                child_pp = spp[rows]
                # No progress: a child keeps every polygon of its parent. Such a node stays a
                # leaf (its polygons all cross the middle; splitting would only copy them).
                per_child = np.bincount(child_pn, minlength=8 * int(split.sum())).reshape(-1, 8)
                stuck = per_child.max(axis=1) >= counts[split]
                if stuck.any():
                    split_ids = np.nonzero(split)[0]
                    split[split_ids[stuck]] = False
                    keep_rows = ~stuck[child_pn // 8]
                    child_pn, child_pp = child_pn[keep_rows], child_pp[keep_rows]
                    new_rank = np.cumsum(~stuck) - 1
                    child_pn = new_rank[child_pn // 8] * 8 + child_pn % 8
            # This level's leaves: their polygons, grouped by node.
            leaf = ~split
            fc = np.full(n_level, -1, dtype=np.int64)
            ls = np.zeros(n_level, dtype=np.int64)
            lc = np.where(leaf, counts, 0)
            lsel = leaf[pn]
            order = np.argsort(pn[lsel], kind="stable")
            leaf_polys.append(pp[lsel][order])
            ls[leaf] = n_leaf_polys + (np.cumsum(lc) - lc)[leaf]
            n_leaf_polys += int(lc.sum())
            n_split = int(split.sum())
            fc[split] = n_nodes + 8 * np.arange(n_split)
            first_child.append(fc)
            leaf_start.append(ls)
            leaf_count.append(lc)
            if n_split == 0:
                break
            # Children's cells, eight per split node, in octant order.
            slo, shi = level_lo[split], level_hi[split]
            smid = (slo + shi) / 2
            clo = np.where(bits[None], smid[:, None, :], slo[:, None, :]).reshape(-1, 3)
            chi = np.where(bits[None], shi[:, None, :], smid[:, None, :]).reshape(-1, 3)
            los.append(clo)
            his.append(chi)
            level_nodes = n_nodes + np.arange(8 * n_split)
            n_nodes += 8 * n_split
            level_lo, level_hi = clo, chi
            pn, pp = child_pn, child_pp
            depth += 1
        self.lo = np.concatenate(los)
        self.hi = np.concatenate(his)
        self.mid = (self.lo + self.hi) / 2  # the same numbers the children's cells are made of
        self.first_child = np.concatenate(first_child)
        self.leaf_start = np.concatenate(leaf_start)
        self.leaf_count = np.concatenate(leaf_count)
        self.leaf_polys = np.concatenate(leaf_polys) if leaf_polys else np.zeros(0, np.int64)
        # A node is worth visiting when some polygon is below it.
        self.nonempty = _propagate_nonempty(self.first_child, self.leaf_count > 0, depth)
        self.depth = depth
        self.build_seconds = time.perf_counter() - t0
        # constants of the culling tests, as in intersect.candidate_hits
        self._mag = polygons.magnitude * np.sqrt(3)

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

    def crossed_cells(self, rays: Rays):
        """The non-empty leaf cells each ray's segment crosses, near to far: CSR arrays
        (start (N + 1,), cell ids, entry distance).

        Breadth-first: per level, every (ray, inner node) pair takes the distances to the node's
        three planes per axis (low side, middle, high side); each of the eight children's slab
        interval is made of two of them, so the children cost no box lookups of their own.
        """
        N = len(rays)
        o, d, tmax = rays.origin, rays.direction, rays.tmax
        with np.errstate(divide="ignore"):
            inv = 1.0 / d
        slack = 1e-9 * (self.scale + np.abs(o).max(axis=1))
        with np.errstate(invalid="ignore", over="ignore"):
            t1 = (self.lo[0] - o) * inv
            t2 = (self.hi[0] - o) * inv
        # A direction component of 0 gives +-inf, or nan (0 * inf) for a ray in the slab's own
        # plane. np.minimum and np.maximum keep the nan, and fmax and fmin across the axes skip
        # it: a ray in a plane of the slab has no bound on that axis (it is in the slab).
        tn = np.fmax.reduce(np.minimum(t1, t2), axis=1)
        tf = np.fmin.reduce(np.maximum(t1, t2), axis=1)
        ray = np.arange(N)
        node = np.zeros(N, dtype=np.int64)
        out_r, out_c, out_t = [], [], []
        while len(ray):
            sl = slack[ray]
            ok = (tn <= tf + sl) & (tf >= -sl) & (tn <= tmax[ray] + sl)
            ray, node, tn = ray[ok], node[ok], tn[ok]
            fc = self.first_child[node]
            is_leaf = fc < 0
            out_r.append(ray[is_leaf])
            out_c.append(node[is_leaf])
            out_t.append(np.maximum(tn[is_leaf], 0.0))
            inner = ~is_leaf
            ray, node, fc = ray[inner], node[inner], fc[inner]
            if len(ray) == 0:
                break
            planes = np.stack([self.lo[node], self.mid[node], self.hi[node]], axis=2)  # (n,3,3)
            with np.errstate(invalid="ignore", over="ignore"):
                T = (planes - o[ray][:, :, None]) * inv[ray][:, :, None]
            lo_t = np.minimum(T[:, :, :2], T[:, :, 1:])  # (n, axis, half); nan: no bound
            hi_t = np.maximum(T[:, :, :2], T[:, :, 1:])
            # octant = x + 2 y + 4 z (its bit k: the upper half on axis k), by broadcasting
            tn = np.fmax(
                np.fmax(lo_t[:, 2, :, None, None], lo_t[:, 1, None, :, None]),
                lo_t[:, 0, None, None, :],
            ).reshape(-1, 8)
            tf = np.fmin(
                np.fmin(hi_t[:, 2, :, None, None], hi_t[:, 1, None, :, None]),
                hi_t[:, 0, None, None, :],
            ).reshape(-1, 8)
            child = fc[:, None] + np.arange(8)
            keep = self.nonempty[child]
            rows, octs = np.nonzero(keep)
            ray, node = ray[rows], child[rows, octs]
            tn, tf = tn[rows, octs], tf[rows, octs]
        r = np.concatenate(out_r)
        c = np.concatenate(out_c)
        t = np.concatenate(out_t)
        order = np.lexsort((t, r))
        r, c, t = r[order], c[order], t[order]
        start = np.searchsorted(r, np.arange(N + 1))
        return start, c, t

    def _rounds(self, rays: Rays, counters: CullingCounters, stop):
        """Visits the cells of every ray near to far in rounds; yields the candidate hits of
        each round (ray, polygon, t, t's error) after the culling tests. ``stop(active rays,
        entry distance of their next cell)`` says which rays are done."""
        start, cells, entry = self.crossed_cells(rays)
        cur = start[:-1].copy()
        end = start[1:]
        active = np.nonzero(end > cur)[0]
        seen = np.zeros(0, dtype=np.int64)  # (ray, polygon) keys tested so far
        per_ray = 1
        P = self.P
        while len(active):
            n = np.minimum(per_ray, end[active] - cur[active])
            ar = np.repeat(active, n)
            k = np.arange(len(ar)) - np.repeat(np.cumsum(n) - n, n)
            cell = cells[np.repeat(cur[active], n) + k]
            cur[active] += n
            cnt = self.leaf_count[cell]
            ri = np.repeat(ar, cnt)
            k = np.arange(len(ri)) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            pi = self.leaf_polys[np.repeat(self.leaf_start[cell], cnt) + k]
            keys = np.unique(ri * P + pi)
            if len(seen):
                keys = keys[~_sorted_isin(keys, seen)]
            seen = np.union1d(seen, keys) if len(seen) else keys
            ri, pi = np.divmod(keys, P)
            yield self._test_pairs(rays, ri, pi, counters)
            more = active[cur[active] < end[active]]
            if len(more):
                done = stop(more, entry[cur[more]])
                more = more[~done]
            if len(more) < len(active) and len(seen):
                # forget the keys of rays that left, so the set stays small
                seen = seen[np.isin(seen // P, more, assume_unique=False)]
            active = more
            per_ray = min(2 * per_ray, MAX_CELLS_PER_ROUND)

    def _test_pairs(self, rays: Rays, ri, pi, counters: CullingCounters):
        """Tests a to d on (ray, polygon) pairs, as intersect.candidate_hits does on a block."""
        polys = self.polygons
        skip = rays.skip[ri] == pi
        ri, pi = ri[~skip], pi[~skip]
        counters.tested += len(ri)
        o, d = rays.origin[ri], rays.direction[ri]
        normal = polys.normal[pi]
        # a, b and c are cheap: all three on every pair, then one compaction (the counts are
        # those of the paper's order: each test counts what the earlier ones let through).
        nd = np.einsum("ij,ij->i", d, normal)
        pass_a = test_a_not_parallel(nd)
        # b = (C - O) . D per pair; the same b serves test c.
        oc = polys.center[pi] - o
        o_norm = np.linalg.norm(o, axis=1)
        b = np.einsum("ij,ij->i", oc, d)
        err_b = 8 * EPS * (self._mag[pi] + o_norm)
        radius = polys.radius[pi]
        pass_b = pass_a & test_b_in_front(b, radius, rays.tmax[ri], err_b)
        pass_c = pass_b & test_c_sphere(oc, b, radius)
        n_a, n_b, n_c = (int(np.count_nonzero(m)) for m in (pass_a, pass_b, pass_c))
        counters.rejected_a += len(ri) - n_a
        counters.rejected_b += n_a - n_b
        counters.rejected_c += n_b - n_c
        ri, pi, o, d, nd, normal, oc, o_norm = (
            v[pass_c] for v in (ri, pi, o, d, nd, normal, oc, o_norm)
        )
        # d.
        t, terr = plane_distance(normal, oc, nd, self._mag[pi], o_norm, rays.origin_error[ri])
        on_ray = (t > terr) & (t < rays.tmax[ri] - terr)
        ri, pi, o, d, t, terr = (
            ri[on_ray],
            pi[on_ray],
            o[on_ray],
            d[on_ray],
            t[on_ray],
            terr[on_ray],
        )
        u, w = basis(d)
        inside = test_d_inside(polys, pi, o, u, w)
        counters.rejected_d += int(len(on_ray) - np.count_nonzero(inside))
        counters.passed += int(np.count_nonzero(inside))
        return ri[inside], pi[inside], t[inside], terr[inside]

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

        def stop(active, next_entry):
            return next_entry > best_t[active] + margin[active]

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

        def stop(active, next_entry):
            return S[active] == 0

        for ri, pi, _t, _terr in self._rounds(rays, counters, stop):
            np.multiply.at(S, ri, kt_of_polygon[pi])
        return S


def _propagate_nonempty(first_child, nonempty, depth):
    """A node is non-empty when it is a leaf with polygons or has a non-empty child: one
    vectorized step per level, from the leaves up."""
    nonempty = nonempty.copy()
    inner = np.nonzero(first_child >= 0)[0]
    children = first_child[inner][:, None] + np.arange(8)
    for _ in range(depth):
        nonempty[inner] = nonempty[children].any(axis=1)
    return nonempty


def _sorted_isin(keys, sorted_set):
    """np.isin for a sorted array of unique keys (one binary search each)."""
    at = np.searchsorted(sorted_set, keys)
    at = np.minimum(at, len(sorted_set) - 1)
    return sorted_set[at] == keys


def make_search(polygons, min_polygons: int = MIN_POLYGONS):
    """The search of Algorithms C and D: an octree, or the brute force below ``min_polygons``
    (where building and walking a tree costs more than it saves)."""
    from .brute_force import BruteForce

    if len(polygons) < max(1, min_polygons):
        return BruteForce(polygons)
    return Octree(polygons)
