"""Primary rays only where there is a polygon (section 3.1.1), found line by line through the
polygons' screen envelopes.

For each band of screen lines, the polygons whose envelopes hold those lines are found, and on
each of their lines the pixels inside the polygon: by the line's crossings with the polygon's
edges where that is certain, by the paper's test d (watertight, so that pixels on an edge shared
by two polygons belong to exactly one) near the crossings. No search over all polygons is made
for a pixel: only the polygons whose envelope holds it are tested. A pixel that one polygon
alone holds takes it with no distance computed; only where several polygons hold a pixel are
their distances compared.

The paper takes the first polygon in a list sorted by distance to the observer. That is wrong for
interpenetrating polygons and for cyclic overlaps, so by default the polygon seen at a pixel is
the truly nearest along the pixel's ray (``visibility: "nearest"``); ``visibility: "paper"``
keeps the paper's sorted order (by the distance from the eye to the polygon's centroid) for
comparison.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..accel.brute_force import nearest_per_key
from ..accel.culling import test_d_inside, test_d_inside_screen
from ..geometry.rays import EPS, basis

PAIR_BUDGET = 1 << 20  # (pixel, polygon) candidate pairs tested at once


def primary_visibility(scene, stats=None, monitor=None, band_share=None):
    """Polygon seen at each pixel's centre and the distance to it along the pixel's unit ray.

    Returns (ids, t): int64 (H, W) internal polygon index (-1 where no polygon is seen) and
    float64 (H, W) distance (inf where no polygon is seen). The renderers call
    ``visible_polygons`` and take the distance only at the pixels they trace (``plane_depth``):
    Algorithm B needs it at its cell corners alone.
    """
    cam = scene.camera
    ids = visible_polygons(scene, stats, monitor, band_share)
    depth = np.full(ids.size, np.inf)
    pix = np.flatnonzero(ids >= 0)
    if len(pix):
        rows, cols = np.divmod(pix, cam.width)
        depth[pix] = plane_depth(scene, cam.directions(rows, cols), ids.ravel()[pix])
    return ids, depth.reshape(ids.shape)


def plane_depth(scene, d, poly):
    """Distance along the unit rays ``d`` from the eye to the planes of the polygons ``poly``.

    The one formula for a primary hit's distance: A's pixels, B's cell corners (on or off their
    polygon) and B's pixels traced one by one all use it, so a corner that is also a pixel of A
    gets the same ray tree, bit for bit."""
    polys = scene.polygons
    normal = np.take(polys.normal, poly, axis=0)  # (np.take: fancy indexing of rows is slower)
    nd = np.einsum("ij,ij->i", d, normal)
    oc = np.take(polys.centroid, poly, axis=0) - scene.camera.eye
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.einsum("ij,ij->i", normal, oc) / nd


@dataclass
class Screen:
    """What every band of ``visible_polygons`` needs, from the scene and its camera alone: the
    polygons' screen envelopes (rows r0..r1, columns c0 and their count), the candidate pairs
    per screen line, the projected vertices, the distance formula and the paper's order. A
    process that finds the visible polygons of several shares of the bands computes it once
    (parallel.run_task's ``memo``): for each of eight shares it cost as much again as the
    shares' bands on a 70k-polygon mesh at 640x480."""

    r0: np.ndarray
    r1: np.ndarray
    c0: np.ndarray
    cols: np.ndarray
    has: np.ndarray
    per_row: np.ndarray
    front: np.ndarray
    screen: np.ndarray
    depth: _Depth
    rank: np.ndarray | None


def screen_setup(scene) -> Screen:
    cam, polys = scene.camera, scene.polygons
    P = len(polys)
    r0, r1, c0, c1 = cam.envelopes(polys)
    cols = np.maximum(c1 - c0 + 1, 0)
    has = r1 >= r0
    rank = None
    if scene.visibility == "paper":
        dist = np.linalg.norm(polys.centroid - cam.eye, axis=1)
        rank = np.empty(P, dtype=np.int64)
        rank[np.argsort(dist, kind="stable")] = np.arange(P)
    # Pairs per screen line, to cut the image into bands of bounded work.
    H = cam.height
    per_row = np.zeros(H + 1, dtype=np.int64)
    np.add.at(per_row, r0[has], cols[has])
    np.add.at(per_row, r1[has] + 1, -cols[has])
    per_row = np.cumsum(per_row[:H])
    front, screen = cam.screen_vertices(polys)
    return Screen(r0, r1, c0, cols, has, per_row, front, screen, _Depth(scene, front), rank)


def visible_polygons(
    scene, stats=None, monitor=None, band_share=None, rows=None, budget=None, setup=None
):
    """Polygon seen at each pixel's centre: int64 (H, W) internal index, -1 where none.

    ``band_share = (k, K)`` computes only the bands of screen lines numbered k, k + K, ... (the
    other pixels stay -1): K worker processes (parallel.py) share the image this way. Every band
    is computed alone, so the shares put together are the whole image's result, bit for bit.
    ``rows = (y0, y1)`` likewise computes only the bands that hold some of those lines.
    ``budget``: a band's pairs (PAIR_BUDGET by default; the workers ask for smaller bands).
    ``setup``: the scene's ``screen_setup``, when the caller keeps it from an earlier share.
    """
    cam = scene.camera
    H, W = cam.height, cam.width
    ids = np.full(H * W, -1, dtype=np.int64)
    for _ in _bands_seen(scene, stats, monitor, band_share, rows, budget, setup, ids):
        pass  # (each band filled in place)
    return ids.reshape(H, W)


def visible_pixels(
    scene, stats=None, monitor=None, band_share=None, rows=None, budget=None, setup=None
):
    """visible_polygons' answer on its bands only, as (pixels, polygon): the flat indices of
    the pixels of those bands that see a polygon, ascending, and the polygon each sees. A
    worker's share of the bands (parallel.py) needs no image of its own: at 1920 x 1080 each
    of eight shares filled and searched a 16 MB image of which it computed an eighth."""
    W = scene.camera.width
    pix, poly = [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
    for y0, _, band_ids in _bands_seen(scene, stats, monitor, band_share, rows, budget, setup):
        seen = np.flatnonzero(band_ids >= 0)
        pix.append(seen + y0 * W)
        poly.append(band_ids[seen])
    return np.concatenate(pix), np.concatenate(poly)  # (the bands come in order: ascending)


def _bands_seen(scene, stats, monitor, band_share, rows, budget, setup, ids=None):
    """The bands of screen lines to compute (all, a share k of K, or those holding ``rows``),
    each as (y0, y1, the polygon seen at each of its pixels, -1 for none), in order: the
    band's part of ``ids`` (the whole image's, -1 everywhere before) when given, else an array
    of its own."""
    cam = scene.camera
    W = cam.width
    if len(scene.polygons) == 0:
        return
    sc = setup or screen_setup(scene)
    r0, r1, has = sc.r0, sc.r1, sc.has
    bands = _runs(sc.per_row, budget or PAIR_BUDGET)
    if band_share is not None:
        bands = bands[band_share[0] :: band_share[1]]
    if rows is not None:
        bands = [(y0, y1) for y0, y1 in bands if y0 < rows[1] and y1 > rows[0]]
    tested = 0
    for y0, y1 in bands:  # a band of screen lines [y0, y1)
        if monitor is not None:
            monitor.check()
        if ids is None:
            band_ids = np.full((y1 - y0) * W, -1, dtype=np.int64)
        else:
            band_ids = ids[y0 * W : y1 * W]  # (a view)
        in_band = np.nonzero(has & (r0 < y1) & (r1 >= y0))[0]
        if len(in_band):
            br0 = np.maximum(r0[in_band], y0)
            br1 = np.minimum(r1[in_band], y1 - 1)
            n_rows = br1 - br0 + 1
            counts = n_rows * sc.cols[in_band]
            tested += int(counts.sum())
            for g0, g1 in _runs(counts, PAIR_BUDGET):
                group = in_band[g0:g1]
                spans, pairs = _inside_pairs(
                    scene, sc.screen, sc.front, group, br0[g0:g1], n_rows[g0:g1], sc.c0, sc.cols
                )
                _merge(band_ids, spans, pairs, sc.depth, sc.rank, y0 * W)
        yield y0, y1, band_ids
    if stats is not None:
        stats.count("primary_candidate_tests", tested)


def _inside_pairs(scene, screen, front, group, br0, n_rows, c0, cols):
    """Where a group of polygons holds pixel centres (test d), over the group's lines
    ``br0 .. br0 + n_rows - 1``: (spans, pairs). ``spans`` (polygon, row, first column,
    length) are runs of pixels inside for sure; ``pairs`` (polygon, row, column) are the
    pixels found inside one by one."""
    cam, polys = scene.camera, scene.polygons
    out = []
    spans = (np.zeros(0, dtype=np.int64),) * 4
    # Polygons wholly in front of the eye: line by line, from the edges' crossings.
    fg = np.nonzero(front[group])[0]
    if len(fg):
        lp = np.repeat(group[fg], n_rows[fg])
        lr = np.repeat(br0[fg], n_rows[fg]) + _ramp(n_rows[fg])
        lc0 = c0[lp]
        lc1 = lc0 + cols[lp] - 1
        inner, edge = _line_ranges(polys, screen, lp, lr, lc0, lc1)
        line, first, length = inner
        spans = (lp[line], lr[line], first, length)
        line, col = _expand(*edge)
        p, r = lp[line], lr[line]
        keep = test_d_inside_screen(polys, screen, p, r, col)
        out.append((p[keep], r[keep], col[keep]))
    # The few polygons that cross the eye's plane (their projection is not defined): every
    # pixel of their envelope, with test d in ray space.
    cg = np.nonzero(~front[group])[0]
    if len(cg):
        cnt = n_rows[cg] * cols[group[cg]]
        p = np.repeat(group[cg], cnt)
        k = _ramp(cnt)
        nc = np.repeat(cols[group[cg]], cnt)
        r = np.repeat(br0[cg], cnt) + k // nc
        col = c0[p] + k % nc
        dc = cam.directions(r, col)
        u, w = basis(dc)
        keep = test_d_inside(polys, p, np.broadcast_to(cam.eye, dc.shape), u, w)
        out.append((p[keep], r[keep], col[keep]))
    if not out:
        return spans, (np.zeros(0, dtype=np.int64),) * 3
    return spans, tuple(np.concatenate([o[i] for o in out]) for i in range(3))


def _ramp(counts):
    """0, 1, .., c - 1 for each count c, concatenated."""
    n = int(counts.sum())
    return np.arange(n) - np.repeat(np.cumsum(counts) - counts, counts)


def _expand(line, start, length):
    """The pixels of ranges of columns: (line of each, column of each)."""
    length = np.maximum(length, 0)
    return np.repeat(line, length), np.repeat(start, length) + _ramp(length)


def _line_ranges(polys, screen, lp, lr, lc0, lc1):
    """Columns of each line (polygon ``lp``, screen line ``lr``, envelope ``lc0 .. lc1``) that
    test d would find inside, where that is certain, and those left to test d.

    Returns two sets of ranges of columns (line, first column, length): ``inner``, inside for
    sure, and ``edge``, to be tested. The edges that cross the line through the pixel centres
    are found with test d's own half-open rule (an end point exactly on the line counts above
    it), and where they meet the line. With no crossing every pixel of the line is outside;
    with two, at xl <= xr, a pixel is inside exactly when xl < col < xr, and test d (which
    counts the crossings to the right of the pixel) gives the same answer wherever col is
    further than ``tol`` from both: a half pixel, far beyond the rounding of the crossings,
    plus a relative term for huge coordinates. Pixels within ``tol`` of a crossing, and lines
    crossed more than twice (concave polygons) or at coordinates out of range, are left to
    test d, so the image is the one test d alone would give; no pair is made for the pixels
    outside for sure.
    """
    count, xl, xr, tol = _line_crossings(polys, screen, lp, lr)
    lines = np.arange(len(lp))
    with np.errstate(invalid="ignore", over="ignore"):
        two = (count == 2) & np.isfinite(xl) & np.isfinite(xr) & np.isfinite(tol)
        # Columns within [lo, hi] are clipped to the envelope in floating point first, so
        # that huge or infinite crossings never overflow the conversion to integers.
        lo_f = np.clip(xl - tol, lc0 - 1, lc1 + 1)
        hi_f = np.clip(xr + tol, lc0 - 1, lc1 + 1)
        in_lo_f = np.clip(xl + tol, lc0 - 1, lc1 + 1)
        in_hi_f = np.clip(xr - tol, lc0 - 1, lc1 + 1)
    a = np.where(two, np.maximum(np.ceil(lo_f), lc0), 0).astype(np.int64)  # c >= xl - tol
    b = np.where(two, np.minimum(np.floor(hi_f), lc1), -1).astype(np.int64)  # c <= xr + tol
    ia = np.where(two, np.maximum(np.floor(in_lo_f) + 1, lc0), 0).astype(np.int64)  # c > xl + tol
    ib = np.where(two, np.minimum(np.ceil(in_hi_f) - 1, lc1), -1).astype(np.int64)  # c < xr - tol
    has_inner = ia <= ib
    inner = (lines[has_inner], ia[has_inner], ib[has_inner] - ia[has_inner] + 1)
    # Edge ranges: [a, b] less the inner range; the whole envelope where undecided.
    other = (count != 0) & ~two
    left_end = np.where(has_inner, ia - 1, b)
    right_start = np.where(has_inner, ib + 1, b + 1)
    edge = (
        np.concatenate([lines, lines[has_inner], lines[other]]),
        np.concatenate([a, right_start[has_inner], lc0[other]]),
        np.concatenate(
            [
                np.where(two, left_end - a + 1, 0),
                b[has_inner] - right_start[has_inner] + 1,
                lc1[other] - lc0[other] + 1,
            ]
        ),
    )
    return inner, edge


def _line_crossings(polys, screen, lp, lr):
    """Per line (polygon ``lp``, screen line ``lr``): how many edges cross it, the leftmost
    and rightmost crossing columns, and the tolerance of _line_ranges."""
    lr = lr.astype(np.float64)
    count = np.zeros(len(lp), dtype=np.int64)
    xl = np.full(len(lp), np.inf)
    xr = np.full(len(lp), -np.inf)
    tol = np.full(len(lp), np.inf)
    bucket = polys.bucket_of[lp]
    for b in np.unique(bucket):
        sel = np.nonzero(bucket == b)[0]
        proj = screen[b][polys.slot[lp[sel]]]  # (m, K, 2) projected (row, col)
        y, x = proj[..., 0], proj[..., 1]
        y2, x2 = np.roll(y, -1, axis=1), np.roll(x, -1, axis=1)
        r = lr[sel, None]
        crosses = (y > r) != (y2 > r)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            xc = x + (r - y) * (x2 - x) / (y2 - y)
            tol[sel] = 0.5 + 1e-9 * np.abs(x).max(axis=1)
        count[sel] = np.count_nonzero(crosses, axis=1)
        xl[sel] = np.where(crosses, xc, np.inf).min(axis=1)
        xr[sel] = np.where(crosses, xc, -np.inf).max(axis=1)
    return count, xl, xr, tol


class _Depth:
    """Distances to compare where several polygons hold a pixel, with their error bounds.

    The unnormalised ray through pixel (r, c) is D = forward + x(c) right + y(r) up, so
    N . D is linear in x and y and |D| = sqrt(1 + x^2 + y^2) (the camera's axes are
    orthonormal): t = (N . (C - eye)) |D| / (N . D) costs a few operations per pair, with no
    (pairs x 3) arrays. The bound is culling.plane_distance's.
    """

    def __init__(self, scene, front):
        cam, polys = scene.camera, scene.polygons
        self.x, _ = cam.screen_xy(np.zeros(cam.width), np.arange(cam.width))
        _, self.y = cam.screen_xy(np.arange(cam.height), np.zeros(cam.height))
        n = polys.normal
        self.nf, self.nr, self.nu = n @ cam.forward, n @ cam.right, n @ cam.up
        self.num = np.einsum("ij,ij->i", n, polys.centroid - cam.eye)
        self.mag = polys.magnitude * np.sqrt(3)
        self.eye_norm = float(np.linalg.norm(cam.eye))
        # A polygon wholly in front of the eye whose plane passes far enough from it is ahead
        # at every pixel inside it: there 0 < t <= (farthest vertex), so |N . (C - eye)| =
        # t |N . d| beats plane_distance's bound by a wide margin, and N . d cannot round to
        # 0. Such a polygon alone at a pixel needs no distance at all.
        far = np.linalg.norm(polys.vertices - cam.eye, axis=1)
        reach = np.maximum.reduceat(far, polys.offsets[:-1]) if len(far) else np.zeros(0)
        with np.errstate(invalid="ignore", over="ignore"):
            bound = 1024 * EPS * (self.mag + self.eye_norm + reach)
            self.sure_ahead = front & (np.abs(self.num) > bound)

    def __call__(self, poly, row, col):
        """(t, error bound, ahead) of the pairs."""
        x, y = self.x[col], self.y[row]
        nD = self.nf[poly] + x * self.nr[poly] + y * self.nu[poly]
        norm = np.sqrt(1 + x * x + y * y)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = self.num[poly] * norm / nD
            terr = 32 * EPS * (self.mag[poly] + self.eye_norm + np.abs(t)) * norm / np.abs(nD)
            ahead = (nD != 0) & (t > terr)
        return t, terr, ahead


def _merge(band_ids, spans, pairs, depth, rank, lo):
    """Folds one group's spans and pairs into the polygon seen per pixel of its band
    (``band_ids``, whose first pixel is the image's pixel ``lo``).

    A pixel of the band held by one polygon of the group alone (one span or one pair), ahead
    for sure and with no winner yet, takes it with no distance computed and no pair made: the
    spans are counted over the band by their ends (a running sum), most pixels end here, and B
    needs no distance there at all. Where several polygons hold a pixel, or the winner so far
    must be beaten, the candidates are made pixel by pixel and their distances compared."""
    W = len(depth.x)
    sp, sr, sc, sl = spans
    pp, pr, pc = pairs
    if len(sp) == 0 and len(pp) == 0:
        return
    start = sr * W + sc - lo
    end = start + sl
    local = pr * W + pc - lo
    held, owner = _holders(start, end, sp, local, pp, len(band_ids))
    one = held == 1
    alone = one & (band_ids < 0)
    alone[alone] = depth.sure_ahead[owner[alone]]
    band_ids[alone] = owner[alone]
    contested = (held > 0) & ~alone
    if not contested.any():
        return
    # The candidates at the contested pixels: the pairs there, and each span's pixels there
    # (found among the contested pixels, in order, between the span's ends).
    keep = contested[local]
    at = np.flatnonzero(contested)
    a = np.searchsorted(at, start)
    span_of, k = _expand(np.arange(len(sp)), a, np.searchsorted(at, end) - a)
    pix = np.concatenate([local[keep], at[k]])
    poly = np.concatenate([pp[keep], sp[span_of]])
    row = np.concatenate([pr[keep], sr[span_of]])
    _nearest(band_ids, lo, pix, poly, row, depth, rank)


def _holders(start, end, sp, local, pp, n):
    """Per pixel of a band of ``n`` pixels: how many spans (``start`` .. ``end``, polygons
    ``sp``) and pairs (pixel ``local``, polygon ``pp``) hold it, and the sum of their polygons
    (the one polygon where only one holds it). Integers all the way, so the sums are exact."""
    held = np.cumsum(np.bincount(start, minlength=n + 1) - np.bincount(end, minlength=n + 1))
    owner = np.zeros(n + 1, dtype=np.int64)
    np.add.at(owner, start, sp)
    np.add.at(owner, end, -sp)
    owner = np.cumsum(owner)[:n]
    held = held[:n]
    if len(pp):
        held = held + np.bincount(local, minlength=n)
        np.add.at(owner, local, pp)
    return held, owner


def _nearest(band_ids, lo, pix, poly, row, depth, rank):
    """The nearest candidate (polygon ``poly`` at the band's pixel ``pix`` on screen line
    ``row``) ahead of the eye at each pixel, into ``band_ids`` (the band's part of the ids)."""
    W = len(depth.x)
    n = len(band_ids)
    col = pix + (lo - row * W)
    t, terr, ahead = depth(poly, row, col)
    pix, poly, t, terr = pix[ahead], poly[ahead], t[ahead], terr[ahead]
    if len(pix) == 0:
        return
    # Keys are the band's pixels themselves: no sort. The pixel's current winner (from an
    # earlier group of the band) competes as one more candidate, at its distance and with no
    # error of its own.
    involved = np.zeros(n, dtype=bool)
    involved[pix] = True
    had = np.flatnonzero(involved & (band_ids >= 0))
    kr, kc = np.divmod(had + lo, W)
    cur_t, _, _ = depth(band_ids[had], kr, kc)
    all_keys = np.concatenate([pix, had])
    all_poly = np.concatenate([poly, band_ids[had]])
    all_t = np.concatenate([t, cur_t])
    all_err = np.concatenate([terr, np.zeros(len(had))])
    bp, _ = nearest_per_key(all_keys, all_poly, all_t, all_err, n, rank)
    band_ids[involved] = bp[involved]


def _runs(cost: np.ndarray, budget: int):
    """Consecutive items (screen lines for the bands, polygons of a band for the groups) in
    runs [i, j) that hold about ``budget`` pairs each, by the items' ``cost`` in pairs; a run
    holds at least one item."""
    runs = []
    csum = np.concatenate([[0], np.cumsum(cost)])
    i, n = 0, len(cost)
    while i < n:
        # the last item j such that the run [i, j) stays within budget (at least one item)
        j = int(np.searchsorted(csum, csum[i] + budget, side="right")) - 1
        j = min(n, max(i + 1, j))
        runs.append((i, j))
        i = j
    return runs
