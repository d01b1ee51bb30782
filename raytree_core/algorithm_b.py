"""Algorithm B (section 4.2): image coherence. A's ray trees only at the corners of n x n pixel
cells, the bilinear blend of the paper in between; and adaptive B, which splits the cells whose
corners disagree.

How the paper's description is read, and how its gaps are closed:

* Cells. The paper groups the screen lines in sets of n and divides each polygon's envelope
  along X likewise: a mesh of n x n pixels ("pontos") whose four corner *pixels* get rays, so a
  cell saves n^2 - 4 rays, as the paper says, and one polygon covering the image takes exactly
  4 rays per n^2 pixels. Cells belong to one polygon: each pixel takes its colour from the
  polygon visible there (the same primary visibility as A) and from that polygon's cell.
* Polygons that begin inside a band of lines. Every polygon's cells start at its own envelope
  (its first line and first column), so no polygon is missed because it starts below the first
  line of a set.
* The image's borders and polygons narrower than a cell. A cell is cut at the polygon's
  envelope (and so at the image's border): its last row or column of corners is the
  envelope's last. A cell one pixel wide has coinciding corners, traced once.
* Corners outside the polygon. A corner pixel where the polygon is not visible (outside it, or
  hidden behind another polygon) is evaluated on the polygon's *plane*: the corner's ray meets
  the plane and a full ray tree grows from there, as if the polygon went on. If the plane is
  not in front of the eye at that corner, the cell's visible pixels are traced one by one (as
  in A). So no pixel of a visible polygon is left without a colour. A corner that no visible
  pixel of the cell is blended from (all its weights 0) is not traced at all.
* Adaptive B (beyond the paper): a cell whose corners disagree (their trees saw different
  polygons, a light reached some corners and not others, or their colours differ by more than
  ``tolerance`` in some channel) is split in four, down to cells of 2 x 2 pixels, where every
  pixel is a corner and the image is A's.
"""

from __future__ import annotations

import numpy as np

from .algorithm_a import trace_pixels
from .primary import primary_visibility
from .rays import Rays
from .raytree import trace

DEFAULT_TOLERANCE = 0.02  # adaptive B: largest corner colour difference left to interpolation


def blend(c1, c2, c3, c4, u, w):
    """The paper's bilinear blend: C1 top-left, C2 top-right, C3 bottom-left, C4 bottom-right;
    u runs along the line (x), w down the lines (y), both in [0, 1]."""
    u = np.asarray(u)[..., None]
    w = np.asarray(w)[..., None]
    return (1 - u) * ((1 - w) * c1 + w * c3) + u * ((1 - w) * c2 + w * c4)


class _Corners:
    """Colours of the corner rays traced so far, keyed by (polygon, pixel): a corner shared by
    two cells of the same polygon, or needed again after a split, is traced once."""

    def __init__(self, scene, ids, depth, stats, monitor, search, pool=None):
        self.scene, self.ids, self.depth = scene, ids.ravel(), depth.ravel()
        self.stats, self.monitor, self.search = stats, monitor, search
        self.pool = pool  # worker processes (parallel.py), or None: this process
        cam = scene.camera
        self.npix = cam.width * cam.height
        self.keys = np.zeros(0, dtype=np.int64)
        self.colour = np.zeros((0, 3))
        self.signature = np.zeros(0, dtype=np.uint64)
        self.valid = np.zeros(0, dtype=bool)

    def lookup(self, poly, pix):
        keys = poly * self.npix + pix
        new = np.setdiff1d(np.unique(keys), self.keys, assume_unique=True)
        if len(new):
            self._trace(new)
        at = np.searchsorted(self.keys, keys)
        return self.colour[at], self.signature[at], self.valid[at]

    def _trace(self, keys):
        scene, cam = self.scene, self.scene.camera
        poly, pix = np.divmod(keys, self.npix)
        rows, cols = np.divmod(pix, cam.width)
        d = cam.directions(rows, cols)
        polys = scene.polygons
        # Where the polygon is the one seen, its corner is exactly A's primary hit; elsewhere
        # the corner ray meets the polygon's plane.
        seen = self.ids[pix] == poly
        nd = np.einsum("ij,ij->i", d, polys.normal[poly])
        with np.errstate(divide="ignore", invalid="ignore"):
            t_plane = np.einsum("ij,ij->i", polys.normal[poly], polys.centroid[poly] - cam.eye) / nd
        t = np.where(seen, self.depth[pix], t_plane)
        valid = seen | (np.isfinite(t) & (t > 0))
        colour = np.zeros((len(keys), 3))
        signature = np.zeros(len(keys), dtype=np.uint64)
        idx = np.nonzero(valid)[0]
        step = 1 << 14
        if self.pool is not None:  # tile by tile on the worker processes
            colour[idx], signature[idx] = self.pool.trace(
                cam.eye, d[idx], poly[idx], t[idx], self.stats, self.monitor
            )
        else:
            for s in range(0, len(idx), step):
                self.monitor.check()
                sel = idx[s : s + step]
                rays = Rays.make(cam.eye, d[sel])
                colour[sel], signature[sel] = trace(
                    scene, rays, poly[sel], t[sel], self.stats, self.monitor, self.search
                )
        self.stats.rays["primary"] += len(idx)
        self.stats.count("corner_rays_off_polygon", int(np.count_nonzero(valid & ~seen)))
        merged = np.concatenate([self.keys, keys])
        order = np.argsort(merged, kind="stable")
        self.keys = merged[order]
        self.colour = np.concatenate([self.colour, colour])[order]
        self.signature = np.concatenate([self.signature, signature])[order]
        self.valid = np.concatenate([self.valid, valid])[order]


def _cells_of_pixels(p, rows, cols, r0, c0, r1, c1, n, W, H):
    """The initial n x n cell of every visible pixel: (cells (p, y0, y1, x0, x1), cell of each
    pixel). A cell is named by its polygon and top-left pixel."""
    y0 = r0[p] + (rows - r0[p]) // n * n
    x0 = c0[p] + (cols - c0[p]) // n * n
    key = p * (H * W) + y0 * W + x0
    uniq, pix_cell = np.unique(key, return_inverse=True)
    cp, top_left = np.divmod(uniq, H * W)
    y0, x0 = np.divmod(top_left, W)
    y1 = np.minimum(y0 + n - 1, r1[cp])
    x1 = np.minimum(x0 + n - 1, c1[cp])
    return np.stack([cp, y0, y1, x0, x1], axis=1), pix_cell.ravel()


def render_b(
    scene,
    stats,
    monitor,
    search,
    n: int,
    adaptive: bool = False,
    tolerance=DEFAULT_TOLERANCE,
    pool=None,
):
    cam = scene.camera
    H, W = cam.height, cam.width
    with stats.phase("shooting_rays"):
        if pool is not None:  # the bands of screen lines shared among the workers
            ids, depth = pool.primary(stats, monitor)
        else:
            ids, depth = primary_visibility(scene, stats, monitor)
    image = np.empty((H * W, 3))
    image[:] = scene.background
    pix = np.flatnonzero(ids >= 0)
    if len(pix) == 0:
        return image.reshape(H, W, 3), ids
    p = ids.ravel()[pix]
    rows, cols = np.divmod(pix, W)
    r0, r1, c0, c1 = cam.envelopes(scene.polygons)
    cells, pix_cell = _cells_of_pixels(p, rows, cols, r0, c0, r1, c1, n, W, H)
    corners = _Corners(scene, ids, depth, stats, monitor, search, pool)
    exact = np.zeros(len(pix), dtype=bool)  # pixels traced one by one
    level = 0
    while True:
        monitor.progress(0.1 + 0.8 * (1 - 0.5**level), "tracing cell corners")
        cp, y0, y1, x0, x1 = cells.T
        corner_pix = np.stack([y0 * W + x0, y0 * W + x1, y1 * W + x0, y1 * W + x1])
        need = _blended_corners(cells, pix_cell, rows, cols)
        m = need.ravel()
        nc = len(cells)
        col = np.zeros((4 * nc, 3))
        sig = np.zeros(4 * nc, dtype=np.uint64)
        ok = np.ones(4 * nc, dtype=bool)
        col[m], sig[m], ok[m] = corners.lookup(np.tile(cp, 4)[m], corner_pix.ravel()[m])
        col, sig = col.reshape(4, nc, 3), sig.reshape(4, nc)
        ok = ok.reshape(4, nc).all(axis=0)
        # A corner no pixel is blended from is not traced; it takes the values of one that is,
        # so that it never makes adaptive B split a cell.
        first = need.argmax(axis=0)
        col = np.where(need[..., None], col, col[first, np.arange(nc)][None])
        sig = np.where(need, sig, sig[first, np.arange(nc)][None])
        # Cells with a corner whose plane is not in front of the eye: their pixels exactly.
        bad_cell = ~ok
        if bad_cell.any():
            exact |= bad_cell[pix_cell]
        if not adaptive:
            break
        big = (y1 - y0 > 1) | (x1 - x0 > 1)
        spread = (col.max(axis=0) - col.min(axis=0)).max(axis=1)
        disagree = (sig != sig[0]).any(axis=0) | (spread > tolerance)
        split = ok & big & disagree
        if not split.any():
            break
        cells, pix_cell = _split(cells, pix_cell, split, rows, cols, exact, H, W)
        level += 1
    stats.count("cells", len(cells))
    # Blend every pixel from its cell's corners.
    cp, y0, y1, x0, x1 = cells[pix_cell].T
    u = np.where(x1 > x0, (cols - x0) / np.maximum(x1 - x0, 1), 0.0)
    w = np.where(y1 > y0, (rows - y0) / np.maximum(y1 - y0, 1), 0.0)
    # The corner colours of the final cells were looked up by the loop's last pass (``col``):
    # each pixel takes its own cell's four, without a search per pixel.
    c = col[:, pix_cell]
    image[pix] = blend(c[0], c[1], c[2], c[3], u, w)
    if exact.any():
        ex = pix[exact]
        image[ex], _ = trace_pixels(scene, ids, depth, ex, stats, monitor, search, pool=pool)
        stats.rays["primary"] += len(ex)
    stats.count("pixels_traced_exactly", int(exact.sum()))
    stats.count("primary_rays_saved", len(pix) - stats.rays["primary"])
    return image.reshape(H, W, 3), ids


def _blended_corners(cells, pix_cell, rows, cols):
    """(4, cells) mask of the corners C1..C4 that some visible pixel of the cell is blended
    from, with a weight above 0. A corner where the polygon is not seen can have none: with
    n = 2 every pixel is a corner and is blended from itself alone, so a corner off the polygon
    would be traced for nothing (and B with n = 2 would shoot more rays than A)."""
    _, y0, y1, x0, x1 = cells[pix_cell].T
    u_pos = cols > x0  # u > 0 (u is 0 in a cell one pixel wide)
    u_lt1 = (x1 == x0) | (cols < x1)  # u < 1
    w_pos = rows > y0
    w_lt1 = (y1 == y0) | (rows < y1)
    flags = (u_lt1 & w_lt1, u_pos & w_lt1, u_lt1 & w_pos, u_pos & w_pos)  # C1, C2, C3, C4
    n = len(cells)
    return np.stack([np.bincount(pix_cell, weights=f, minlength=n) > 0 for f in flags])


def _split(cells, pix_cell, split, rows, cols, exact, H, W):
    """Splits the marked cells in four at their middle line and column (a side of at most two
    pixels is not split: all its pixels are corners already)."""
    cp, y0, y1, x0, x1 = cells.T
    ym = np.where(y1 - y0 > 1, (y0 + y1) // 2, y1)
    xm = np.where(x1 - x0 > 1, (x0 + x1) // 2, x1)
    # Each pixel of a split cell goes to the quadrant holding it.
    moving = split[pix_cell] & ~exact
    c = pix_cell[moving]
    top = rows[moving] <= ym[c]
    left = cols[moving] <= xm[c]
    ny0 = np.where(top, y0[c], ym[c] + 1)
    ny1 = np.where(top, ym[c], y1[c])
    nx0 = np.where(left, x0[c], xm[c] + 1)
    nx1 = np.where(left, xm[c], x1[c])
    keep = ~split[pix_cell] | exact
    kc = pix_cell[keep]
    all_cells = np.concatenate(
        [
            np.stack([cp[kc], y0[kc], y1[kc], x0[kc], x1[kc]], axis=1),
            np.stack([cp[c], ny0, ny1, nx0, nx1], axis=1),
        ]
    )
    # The cells of one polygon never overlap, so a cell is named by its polygon and top-left
    # pixel: one int64 key (a row-wise unique over the 5 columns sorts far more slowly).
    key = (all_cells[:, 0] * H + all_cells[:, 1]) * W + all_cells[:, 3]
    _, first, inv = np.unique(key, return_index=True, return_inverse=True)
    uniq = all_cells[first]
    inv = inv.ravel()
    new_pix_cell = np.empty_like(pix_cell)
    new_pix_cell[np.nonzero(keep)[0]] = inv[: len(kc)]
    new_pix_cell[np.nonzero(moving)[0]] = inv[len(kc) :]
    return uniq, new_pix_cell
