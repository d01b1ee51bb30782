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

from ..geometry.rays import Rays
from .algorithm_a import trace_pixels, visible_ids
from .primary import plane_depth
from .raytree import trace
from .surface_cells import region_margin, render_surface_cells

DEFAULT_TOLERANCE = 0.02  # adaptive B: largest corner colour difference left to interpolation


def blend(c1, c2, c3, c4, u, w):
    """The paper's bilinear blend: C1 top-left, C2 top-right, C3 bottom-left, C4 bottom-right;
    u runs along the line (x), w down the lines (y), both in [0, 1]."""
    u = np.asarray(u)[..., None]
    w = np.asarray(w)[..., None]
    return (1 - u) * ((1 - w) * c1 + w * c3) + u * ((1 - w) * c2 + w * c4)


def blend_cells(corner_colour, cells, cell, offset):
    """``blend`` for every visible pixel at once, in two steps: down the cell's left and right
    sides, (1-w) C1 + w C3 and (1-w) C2 + w C4, once per line of a cell; then along each pixel's
    line, (1-u) left + u right. The same operations in the same order as ``blend``, so the same
    numbers, with a quarter of the work for n = 4. ``corner_colour``: (4, cells, 3), C1..C4;
    ``offset``: each pixel's (dy, dx) in its cell. Returns (3, pixels): channels first, so that
    every operation runs along one long axis."""
    dy, dx = offset
    height = cells[:, 2] - cells[:, 1] + 1
    first_line = np.cumsum(height) - height
    line_cell = np.repeat(np.arange(len(cells)), height)
    j = np.arange(len(line_cell)) - first_line[line_cell]  # line within its cell
    w = j / np.maximum(height - 1, 1)[line_cell]  # (0 in a cell one line high)
    # (np.take gathers rows several times faster than fancy indexing does)
    per_cell = np.ascontiguousarray(corner_colour.transpose(0, 2, 1))  # (4, 3, cells)
    c1, c2, c3, c4 = np.take(per_cell, line_cell, axis=2)
    left = (1 - w) * c1 + w * c3  # (3, lines)
    right = (1 - w) * c2 + w * c4
    line = first_line[cell] + dy
    u = dx / np.maximum(cells[:, 4] - cells[:, 3], 1)[cell]  # (0 in a cell one pixel wide)
    out = np.take(left, line, axis=1)
    out *= 1 - u
    part = np.take(right, line, axis=1)
    part *= u
    out += part
    return out


class _Corners:
    """Colours of the corner rays, keyed by (polygon, pixel).

    Plain B asks once, for corners that are all different (cells of one polygon never share
    a pixel, and a cell one pixel wide or high blends from C1 (and C3 or C2) alone): they are
    traced in the order asked. Adaptive B (``reuse``) keeps what it traced, so that a corner
    needed again after a split is traced once."""

    def __init__(self, ctx, ids, reuse=False):
        self.ctx, self.ids, self.reuse = ctx, ids.ravel(), reuse
        cam = ctx.scene.camera
        self.npix = cam.width * cam.height
        self.keys = np.zeros(0, dtype=np.int64)
        self.colour = np.zeros((0, 3))
        self.signature = np.zeros(0, dtype=np.uint64)
        self.valid = np.zeros(0, dtype=bool)

    def lookup(self, poly, pix):
        keys = poly.astype(np.int64) * self.npix + pix
        if not self.reuse:
            return self._trace(keys)
        new, _, _ = _sorted_unique(keys)
        if len(self.keys):  # those not kept already (the kept keys are sorted)
            at = np.minimum(np.searchsorted(self.keys, new), len(self.keys) - 1)
            new = new[self.keys[at] != new]
        if len(new):
            self._keep(new, *self._trace(new))
        at = np.searchsorted(self.keys, keys)
        return np.take(self.colour, at, axis=0), self.signature[at], self.valid[at]

    def _trace(self, keys):
        ctx = self.ctx
        scene, cam = ctx.scene, ctx.scene.camera
        poly, pix = np.divmod(keys, self.npix)
        rows, cols = np.divmod(pix, cam.width)
        d = cam.directions(rows, cols)
        # The corner ray meets the polygon's plane: where the polygon is the one seen, that is
        # exactly A's primary hit (the same formula on the same ray); elsewhere the tree grows
        # from the plane, as if the polygon went on.
        seen = self.ids[pix] == poly
        t = plane_depth(scene, d, poly)
        valid = seen | (np.isfinite(t) & (t > 0))
        colour = np.zeros((len(keys), 3))
        signature = np.zeros(len(keys), dtype=np.uint64)
        idx = np.nonzero(valid)[0]
        step = 1 << 14
        if ctx.pool is not None:  # tile by tile on the worker processes
            colour[idx], signature[idx] = ctx.pool.trace(ctx, cam.eye, d[idx], poly[idx], t[idx])
        else:
            for s in range(0, len(idx), step):
                ctx.monitor.check()
                sel = idx[s : s + step]
                rays = Rays.make(cam.eye, d[sel])
                colour[sel], signature[sel] = trace(ctx, rays, poly[sel], t[sel])
        ctx.stats.rays["primary"] += len(idx)
        ctx.stats.count("corner_rays_off_polygon", int(np.count_nonzero(valid & ~seen)))
        return colour, signature, valid

    def _keep(self, keys, colour, signature, valid):
        merged = np.concatenate([self.keys, keys])
        order = np.argsort(merged, kind="stable")
        self.keys = merged[order]
        self.colour = np.concatenate([self.colour, colour])[order]
        self.signature = np.concatenate([self.signature, signature])[order]
        self.valid = np.concatenate([self.valid, valid])[order]


def _cells_of_pixels(p, rows, cols, r0, c0, r1, c1, n):
    """The initial n x n cell of every visible pixel: (cells (p, y0, y1, x0, x1), cell of each
    pixel, (dy, dx) each pixel's place in its cell).

    Each polygon's envelope is a grid of cells numbered one after the other, polygon after
    polygon, so a pixel's cell is found by arithmetic alone; only the cells some visible pixel
    falls in are kept."""
    ncx = (c1 - c0) // n + 1  # cells per row of each polygon's envelope (envelope >= 1 pixel)
    ncy = (r1 - r0) // n + 1
    size = np.where(r1 >= r0, ncx.astype(np.int64) * ncy, 0)
    base = np.concatenate([[0], np.cumsum(size)])
    if base[-1] < 2**31:  # the cells are numbered in the pixels' integer type where they fit
        base = base.astype(p.dtype)
    n = p.dtype.type(n)
    cy, dy = np.divmod(rows - r0[p], n)
    cx, dx = np.divmod(cols - c0[p], n)
    dense = base[p] + cy * ncx[p] + cx
    used = np.bincount(dense, minlength=base[-1]) > 0
    number = (np.cumsum(used) - 1).astype(p.dtype)  # dense cell -> kept cell
    kept = np.flatnonzero(used)
    cp = np.searchsorted(base, kept, side="right") - 1
    cy, cx = np.divmod(kept - base[cp], ncx[cp])
    y0, x0 = r0[cp] + cy * n, c0[cp] + cx * n
    y1 = np.minimum(y0 + n - 1, r1[cp])
    x1 = np.minimum(x0 + n - 1, c1[cp])
    return np.stack([cp, y0, y1, x0, x1], axis=1), number[dense], (dy, dx)


def render_b(ctx, n: int, adaptive: bool = False, tolerance=DEFAULT_TOLERANCE):
    """Algorithm B (or adaptive B) with cells of n x n pixels: (image (H, W, 3), ids)."""
    scene, stats = ctx.scene, ctx.stats
    cam = scene.camera
    H, W = cam.height, cam.width
    surface = scene.coherence == "surface"
    # In a render region, the lines of every cell that reaches into it (_cells_in_region; a
    # surface cell's last line is the next cell's first, and its splits read the cells beside
    # it: surface_cells.region_margin).
    side = min(n, max(H, W))
    ids = visible_ids(ctx, margin=region_margin(side) if surface else side - 1)
    image = np.empty((3, H * W))  # channels first (blend_cells); the caller's copy transposes
    image[:] = np.asarray(scene.background, dtype=np.float64)[:, None]
    pix = np.flatnonzero(ids >= 0)
    if len(pix) == 0:
        return image.T.reshape(H, W, 3), ids
    if surface:  # (a cell never reaches past the image: any n beyond its size is one cell)
        n = min(n, max(H, W))
        render_surface_cells(ctx, ids, image, pix, n, blend_cells, tolerance if adaptive else None)
        stats.count("primary_rays_saved", len(pix) - stats.rays["primary"])
        return image.T.reshape(H, W, 3), ids
    pix, rows, cols, cells, pix_cell, offset = _initial_cells(scene, ids, pix, n)
    if ctx.region is not None:
        pix, rows, cols, cells, pix_cell, offset = _cells_in_region(
            ctx.region, pix, rows, cols, cells, pix_cell, offset
        )
    corners = _Corners(ctx, ids, reuse=adaptive)
    exact = np.zeros(len(pix), dtype=bool)  # pixels traced one by one
    level = 0
    while True:
        ctx.monitor.progress(0.1 + 0.8 * (1 - 0.5**level), "tracing cell corners")
        need, col, sig, ok = _corner_colours(corners, cells, pix_cell, offset, W)
        # Cells with a corner whose plane is not in front of the eye: their pixels exactly.
        bad_cell = ~ok
        if bad_cell.any():
            exact |= bad_cell[pix_cell]
        if not adaptive:
            break
        col, split = _to_split(cells, need, col, sig, ok, tolerance)
        if not split.any():
            break
        cells, pix_cell = _split(cells, pix_cell, split, rows, cols, exact, H, W)
        offset = (rows - cells[:, 1][pix_cell], cols - cells[:, 3][pix_cell])
        level += 1
    stats.count("cells", len(cells))
    # Blend every pixel from its cell's corners. The corner colours of the final cells were
    # looked up by the loop's last pass (``col``): no search per pixel.
    image[:, pix] = blend_cells(col, cells, pix_cell, offset)
    if exact.any():
        ex = pix[exact]
        colour, _ = trace_pixels(ctx, ids, ex)
        image[:, ex] = colour.T
        stats.rays["primary"] += len(ex)
    stats.count("pixels_traced_exactly", int(exact.sum()))
    stats.count("primary_rays_saved", len(pix) - stats.rays["primary"])
    return image.T.reshape(H, W, 3), ids


def _initial_cells(scene, ids, pix, n):
    """The visible pixels (``pix``, their rows and columns) and their initial cells
    (_cells_of_pixels): (pix, rows, cols, cells, cell of each pixel, offset in its cell)."""
    cam = scene.camera
    H, W = cam.height, cam.width
    # Per-pixel integers in 32 bits where they fit: half the memory traffic of the cell
    # bookkeeping, which runs over every visible pixel.
    small = np.int32 if H * W < 2**31 and len(scene.polygons) < 2**31 else np.int64
    pix = pix.astype(small)
    p = ids.ravel()[pix].astype(small)
    rows, cols = np.divmod(pix, small(W))
    r0, r1, c0, c1 = (e.astype(small) for e in cam.envelopes(scene.polygons))
    # A cell never reaches past its polygon's envelope, so a mesh larger than the image makes
    # the same cells as one the image's size (and stays within the pixels' integer type).
    n = min(n, max(H, W))
    cells, pix_cell, offset = _cells_of_pixels(p, rows, cols, r0, c0, r1, c1, n)
    return pix, rows, cols, cells, pix_cell, offset


def _cells_in_region(region, pix, rows, cols, cells, pix_cell, offset):
    """A render region: the full frame's cells that hold some of its pixels, whole (with their
    pixels outside it, so that each cell is blended and split exactly as in the full frame),
    and their pixels; the other cells are left out."""
    row0, row1, col0, col1 = region
    _, y0, y1, x0, x1 = cells.T
    keep = (y0 < row1) & (y1 >= row0) & (x0 < col1) & (x1 >= col0)
    number = (np.cumsum(keep) - 1).astype(pix_cell.dtype)
    mine = keep[pix_cell]
    dy, dx = offset
    return (
        pix[mine],
        rows[mine],
        cols[mine],
        cells[keep],
        number[pix_cell[mine]],
        (dy[mine], dx[mine]),
    )


def _corner_colours(corners, cells, pix_cell, offset, W):
    """Colours and signatures of the cells' corners C1..C4, (4, cells, 3) and (4, cells), with
    ``need`` (4, cells), the corners some pixel is blended from (the others are not traced:
    colour 0), and ``ok`` (cells,), the cells whose corners all have a plane in front."""
    cp, y0, y1, x0, x1 = cells.T
    corner_pix = np.stack([y0 * W + x0, y0 * W + x1, y1 * W + x0, y1 * W + x1])
    need = _blended_corners(cells, pix_cell, offset)
    m = need.ravel()
    nc = len(cells)
    col = np.zeros((4 * nc, 3))
    sig = np.zeros(4 * nc, dtype=np.uint64)
    ok = np.ones(4 * nc, dtype=bool)
    col[m], sig[m], ok[m] = corners.lookup(np.tile(cp, 4)[m], corner_pix.ravel()[m])
    col, sig = col.reshape(4, nc, 3), sig.reshape(4, nc)
    return need, col, sig, ok.reshape(4, nc).all(axis=0)


def _to_split(cells, need, col, sig, ok, tolerance):
    """Adaptive B: the cells whose corners disagree (their signatures differ or a channel
    spreads beyond ``tolerance``), larger than 2 x 2 and with every corner valid.

    A corner no pixel is blended from (its weight is 0 at every pixel, and its colour 0) takes
    the values of a corner that is traced, so that it never makes a cell split; the colours
    returned are those (the blend gives such a corner no weight)."""
    nc = len(cells)
    _, y0, y1, x0, x1 = cells.T
    first = need.argmax(axis=0)
    col = np.where(need[..., None], col, col[first, np.arange(nc)][None])
    sig = np.where(need, sig, sig[first, np.arange(nc)][None])
    big = (y1 - y0 > 1) | (x1 - x0 > 1)
    spread = (col.max(axis=0) - col.min(axis=0)).max(axis=1)
    disagree = (sig != sig[0]).any(axis=0) | (spread > tolerance)
    return col, ok & big & disagree


def _blended_corners(cells, pix_cell, offset):
    """(4, cells) mask of the corners C1..C4 that some visible pixel of the cell is blended
    from, with a weight above 0. A corner where the polygon is not seen can have none: with
    n = 2 every pixel is a corner and is blended from itself alone, so a corner off the polygon
    would be traced for nothing (and B with n = 2 would shoot more rays than A).

    In a full cell (every pixel visible) each corner is blended from its own pixel, so only
    the cells with pixels missing are looked at pixel by pixel."""
    n = len(cells)
    span_y = cells[:, 2] - cells[:, 1]
    span_x = cells[:, 4] - cells[:, 3]
    # C2 and C4 have weight u = 0 at every pixel of a cell one pixel wide; C3, C4 likewise w.
    need = np.stack([np.ones(n, bool), span_x > 0, span_y > 0, (span_x > 0) & (span_y > 0)])
    partial = np.bincount(pix_cell, minlength=n) < (span_y + 1) * (span_x + 1)
    if not partial.any():
        return need
    sel = partial[pix_cell]
    cell = pix_cell[sel]
    dy, dx = offset[0][sel], offset[1][sel]
    # u > 0 where dx > 0; u < 1 where dx < x1 - x0, or in a cell one pixel wide (u = 0)
    last_x = np.maximum(span_x, 1)[cell]
    last_y = np.maximum(span_y, 1)[cell]
    # The signs of u, 1 - u, w and 1 - w as one code of 4 bits per pixel, counted per cell.
    code = (dx > 0) + 2 * (dx < last_x) + 4 * (dy > 0) + 8 * (dy < last_y)
    key = cell.astype(np.int64) * 16 + code  # (64 bits: cells x 16 may not fit in 32)
    per_code = np.bincount(key, minlength=16 * n).reshape(n, 16)[partial] > 0
    c = np.arange(16)
    u_pos, u_lt1, w_pos, w_lt1 = c & 1 > 0, c & 2 > 0, c & 4 > 0, c & 8 > 0
    weight = np.stack([u_lt1 & w_lt1, u_pos & w_lt1, u_lt1 & w_pos, u_pos & w_pos], axis=1)
    need[:, partial] = (per_code.astype(np.int64) @ weight.astype(np.int64)).T > 0
    return need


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
    c64 = all_cells.astype(np.int64)
    key = (c64[:, 0] * H + c64[:, 1]) * W + c64[:, 3]
    _, first, inv = _sorted_unique(key)
    uniq = all_cells[first]
    new_pix_cell = np.empty_like(pix_cell)
    new_pix_cell[np.nonzero(keep)[0]] = inv[: len(kc)]
    new_pix_cell[np.nonzero(moving)[0]] = inv[len(kc) :]
    return uniq, new_pix_cell


def _sorted_unique(keys):
    """np.unique(keys, return_index=True, return_inverse=True) by a stable sort and a mask:
    numpy 2's unique hashes, several times slower on these int64 keys than a sort."""
    order = np.argsort(keys, kind="stable")
    ordered = keys[order]
    head = np.ones(len(keys), dtype=bool)
    head[1:] = ordered[1:] != ordered[:-1]
    inverse = np.empty(len(keys), dtype=np.int64)
    inverse[order] = np.cumsum(head) - 1
    return ordered[head], order[head], inverse
