"""Primary rays only where there is a polygon (section 3.1.1), found line by line through the
polygons' screen envelopes.

For each band of screen lines, the polygons whose envelopes hold those lines are found; each
pixel of each such envelope is tested for containment (the paper's test d, in ray space, so that
pixels on an edge shared by two polygons belong to exactly one). No search over all polygons is
made for a pixel: only the polygons whose envelope holds it are tested.

The paper takes the first polygon in a list sorted by distance to the observer. That is wrong for
interpenetrating polygons and for cyclic overlaps, so by default the polygon seen at a pixel is
the truly nearest along the pixel's ray (``visibility: "nearest"``); ``visibility: "paper"``
keeps the paper's sorted order (by the distance from the eye to the polygon's centroid) for
comparison.
"""

from __future__ import annotations

import numpy as np

from .culling import plane_distance, test_d_inside, test_d_inside_screen
from .intersect import nearest_per_key
from .rays import basis

PAIR_BUDGET = 1 << 20  # (pixel, polygon) candidate pairs tested at once


def primary_visibility(scene, stats=None, monitor=None, band_share=None):
    """Polygon seen at each pixel's centre and the distance to it.

    Returns (ids, t): int64 (H, W) internal polygon index (-1 where no polygon is seen) and
    float64 (H, W) distance along the pixel's unit ray.

    ``band_share = (k, K)`` computes only the bands of screen lines numbered k, k + K, ... (the
    other pixels stay -1): K worker processes (parallel.py) share the image this way. Every band
    is computed alone, so the shares put together are the whole image's result, bit for bit.
    """
    cam, polys = scene.camera, scene.polygons
    H, W = cam.height, cam.width
    ids = np.full(H * W, -1, dtype=np.int64)
    depth = np.full(H * W, np.inf)
    P = len(polys)
    if P == 0:
        return ids.reshape(H, W), depth.reshape(H, W)
    r0, r1, c0, c1 = cam.envelopes(polys)
    cols = np.maximum(c1 - c0 + 1, 0)
    has = r1 >= r0
    rank = None
    if scene.visibility == "paper":
        dist = np.linalg.norm(polys.centroid - cam.eye, axis=1)
        rank = np.empty(P, dtype=np.int64)
        rank[np.argsort(dist, kind="stable")] = np.arange(P)
    # Pairs per screen line, to cut the image into bands of bounded work.
    per_row = np.zeros(H + 1, dtype=np.int64)
    np.add.at(per_row, r0[has], cols[has])
    np.add.at(per_row, r1[has] + 1, -cols[has])
    per_row = np.cumsum(per_row[:H])
    bands = _bands(per_row, PAIR_BUDGET)
    if band_share is not None:
        bands = bands[band_share[0] :: band_share[1]]
    front, screen = cam.screen_vertices(polys)
    mag = polys.magnitude * np.sqrt(3)
    eye_norm = float(np.linalg.norm(cam.eye))
    tested = 0
    for y0, y1 in bands:  # a band of screen lines [y0, y1)
        if monitor is not None:
            monitor.check()
        in_band = np.nonzero(has & (r0 < y1) & (r1 >= y0))[0]
        if len(in_band) == 0:
            continue
        br0 = np.maximum(r0[in_band], y0)
        br1 = np.minimum(r1[in_band], y1 - 1)
        n_rows = br1 - br0 + 1
        n_cols = cols[in_band]
        counts = n_rows * n_cols
        # All (pixel, polygon) pairs of the band, without a loop: pair k of polygon p is pixel
        # (br0 + k // n_cols, c0 + k % n_cols).
        total = int(counts.sum())
        for g0, g1 in _groups(counts, PAIR_BUDGET):
            sub = slice(g0, g1)
            cnt = counts[sub]
            n = int(cnt.sum())
            if n == 0:
                continue
            poly = np.repeat(in_band[sub], cnt)
            k = np.arange(n) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            nc = np.repeat(n_cols[sub], cnt)
            row = np.repeat(br0[sub], cnt) + k // nc
            col = np.repeat(c0[in_band[sub]], cnt) + k % nc
            # d: containment, in screen space for polygons wholly in front of the eye, in ray
            # space for the few that cross the eye's plane (their projection is not defined).
            inside = np.zeros(n, dtype=bool)
            flat_mask = front[poly]
            flat = np.nonzero(flat_mask)[0]
            # Most pixels of a line lie well inside or well outside the polygon: decided by
            # the line's crossings with its edges (_line_spans); the rest get test d, exact.
            sure_in, unsure = _line_spans(polys, screen, poly[flat], row[flat], col[flat])
            inside[flat[sure_in]] = True
            u = flat[unsure]
            inside[u] = test_d_inside_screen(polys, screen, poly[u], row[u], col[u])
            cross = np.nonzero(~flat_mask)[0]
            if len(cross):
                dc = cam.directions(row[cross], col[cross])
                u, w = basis(dc)
                eye = np.broadcast_to(cam.eye, dc.shape)
                inside[cross] = test_d_inside(polys, poly[cross], eye, u, w)
            poly, row, col = poly[inside], row[inside], col[inside]
            # Distance along the pixel's unit ray to the plane of each polygon holding it.
            d = cam.directions(row, col)
            nd = np.einsum("ij,ij->i", d, polys.normal[poly])
            oc = polys.centroid[poly] - cam.eye
            with np.errstate(divide="ignore", invalid="ignore"):
                t, terr = plane_distance(polys.normal[poly], oc, nd, mag[poly], eye_norm, 0.0)
            ahead = (nd != 0) & (t > terr)
            pix = row[ahead] * W + col[ahead]
            poly, t, terr = poly[ahead], t[ahead], terr[ahead]
            _merge(ids, depth, pix, poly, t, terr, rank)
        tested += total
    if stats is not None:
        stats.count("primary_candidate_tests", tested)
    return ids.reshape(H, W), depth.reshape(H, W)


def _line_spans(polys, screen, poly, row, col):
    """Which (polygon, pixel) pairs test d would find inside, decided without it where that is
    certain: (sure_in, unsure) masks.

    Pairs come polygon by polygon, line by line. For each polygon and screen line, the edges
    that cross the line through the pixel centres are found with test d's own half-open rule
    (an end point exactly on the line counts above it), and where they meet the line. With no
    crossing every pixel of the line is outside; with two, at xl <= xr, a pixel is inside
    exactly when xl < col < xr, and test d (which counts the crossings to the right of the
    pixel) gives the same answer wherever col is further than ``tol`` from both: a half pixel,
    far beyond the rounding of the crossings, plus a relative term for huge coordinates. Pixels
    within ``tol`` of a crossing, and lines crossed more than twice (concave polygons), are
    left to test d, so the image is the one test d alone would give.
    """
    n = len(poly)
    if n == 0:
        return np.zeros(0, dtype=bool), np.zeros(0, dtype=bool)
    H = int(row.max()) + 1
    key = poly * H + row  # non-decreasing: pairs are made polygon by polygon, line by line
    start = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    line_of = np.cumsum(np.concatenate([[0], (key[1:] != key[:-1]).astype(np.int64)]))
    lp, lr = poly[start], row[start].astype(np.float64)
    count = np.zeros(len(start), dtype=np.int64)
    xl = np.full(len(start), np.inf)
    xr = np.full(len(start), -np.inf)
    tol = np.full(len(start), np.inf)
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
        count[sel] = np.count_nonzero(crosses, axis=1)
        xl[sel] = np.where(crosses, xc, np.inf).min(axis=1)
        xr[sel] = np.where(crosses, xc, -np.inf).max(axis=1)
        tol[sel] = 0.5 + 1e-9 * np.abs(x).max(axis=1)
    c = col.astype(np.float64)
    cnt, lo, hi, tl = count[line_of], xl[line_of], xr[line_of], tol[line_of]
    two = cnt == 2
    sure_in = two & (c > lo + tl) & (c < hi - tl)
    sure_out = (cnt == 0) | (two & ((c < lo - tl) | (c > hi + tl)))
    # NaN or inf anywhere (a coordinate out of range) leaves the pair to test d.
    return sure_in, ~(sure_in | sure_out)


def _merge(ids, depth, pix, poly, t, terr, rank):
    """Folds one group's candidates into the image-wide nearest polygon per pixel."""
    if len(pix) == 0:
        return
    keys, local = np.unique(pix, return_inverse=True)
    # The pixel's current winner competes as one more candidate.
    cur = ids[keys]
    had = cur >= 0
    all_keys = np.concatenate([local, np.nonzero(had)[0]])
    all_poly = np.concatenate([poly, cur[had]])
    all_t = np.concatenate([t, depth[keys][had]])
    all_err = np.concatenate([terr, np.zeros(int(had.sum()))])
    bp, bt = nearest_per_key(all_keys, all_poly, all_t, all_err, len(keys), rank)
    ids[keys] = bp
    depth[keys] = bt


def _bands(per_row: np.ndarray, budget: int):
    """Consecutive screen lines grouped so that each band holds about ``budget`` pairs."""
    bands = []
    H = len(per_row)
    y = 0
    csum = np.concatenate([[0], np.cumsum(per_row)])
    while y < H:
        # the last line y1 such that the band [y, y1) stays within budget (at least one line)
        y1 = int(np.searchsorted(csum, csum[y] + budget, side="right")) - 1
        y1 = min(H, max(y + 1, y1))
        bands.append((y, y1))
        y = y1
    return bands


def _groups(counts: np.ndarray, budget: int):
    """Consecutive polygons of a band grouped so that each group holds about ``budget`` pairs."""
    groups = []
    csum = np.concatenate([[0], np.cumsum(counts)])
    i, n = 0, len(counts)
    while i < n:
        j = int(np.searchsorted(csum, csum[i] + budget, side="right")) - 1
        j = min(n, max(i + 1, j))
        groups.append((i, j))
        i = j
    return groups
