"""Algorithm B across polygons (``coherence: "surface"``, the default): object-identity
coherence, as in pixel-selected ray tracing.

* Cells. One grid of n x n pixels over the whole image: corners at every n-th line and column
  (and at the image's last line and column), shared by the neighbouring cells, so a cell whose
  corners agree costs one ray per n^2 pixels. A corner is a pixel traced exactly as A traces
  it (its primary hit, its tree): its colour is A's colour there.
* Agreement. A cell is blended when its four corners see one surface (geometry/surfaces.py:
  one mesh, one material, a continuous shading normal), every covered pixel of the cell sees
  that surface too (a thin object or an edge crossing the cell without touching a corner still
  splits it), and the corners' trees agree (their signatures: the surfaces every node hit and
  which lights reached each node; so a shadow edge, or a reflection of another object, splits
  the cell). And on smooth-shaded polygons every covered pixel's *preview* (its local colour
  with no shadow: the shading model's lights, shading normals and highlights, with no shadow
  ray cast, a fraction of a tree's cost) is the blend of the corners' previews to within
  PREVIEW_TOLERANCE, so a highlight or a bump narrower than the cell, which no corner saw,
  splits it too. Adaptive B also splits where the corner colours spread beyond its tolerance.
* Splitting. A cell that does not agree is split in four at its middle line and column, whose
  new corners are traced, down to cells of 2 x 2 pixels, where every pixel is a corner. So
  silhouettes, creases between surfaces and shadow edges are A's pixels. A cell that two
  surfaces share along a straight line or column (a crease, or a silhouette, seen square on)
  is split there in two instead (_creases): each part is one surface, and the crease is not
  left inside a quadrant to be split down to pixels.
* Midpoints (beyond the paper's cells, which have no sides of their own). Where a split cell's
  sides are even, its centre is traced first, and a new corner halfway along a side whose two
  ends and the centre agree (one surface with the midpoint, one signature) takes the mean of
  the ends instead of a ray: the blend of a cell one pixel high, checked across the cell
  (_halfway). Most of a split cell's new corners lie along the edge that split it but away
  from it, where the side's ends agree; this saves 16-24% of B n = 4's rays on the benchmark's
  held-out scenes with the same max error against A.
* A pixel traced as a corner keeps its traced colour; every other covered pixel takes the
  bilinear blend (algorithm_b.blend_cells) of the corners of the cell it falls in. Uncovered
  pixels are the background, as in A.

The cells and their splits depend on the image's pixels alone, so the workers or a Dask
cluster give the same pixels, and a render region, whose cells are read a few cells further
(region_margin), the full frame's.
"""

from __future__ import annotations

import numpy as np

from ..geometry.rays import Rays
from ..geometry.surfaces import surface_ids
from .algorithm_a import trace_pixels
from .primary import plane_depth
from .raytree import Level, hit_points
from .stats import RenderStats

# Largest difference, in a channel of linear colour, between a pixel's preview (its local
# colour with no shadow) and the blend of its cell's corners' previews. Chosen on the dense
# scan of analysis/scenes.scanned_scene (70k triangles, 640 x 480): 0.01 leaves no pixel
# darker than A's by more than 16/255 away from edges (analysis/coherence.py) for a third of
# A's rays; 0.02 leaves 5 (highlights a pixel wide), 0.04 leaves 12.
PREVIEW_TOLERANCE = 0.01


def render_surface_cells(ctx, ids, image, pix, n, blend_cells, tolerance=None):
    """Fills ``image`` (3, H*W) at the covered pixels ``pix`` (flat, int64), blending with
    ``blend_cells`` (algorithm_b's, handed in: B's one blend); ``tolerance``: adaptive B's
    largest spread of the corners' colours, None for plain B."""
    scene, stats = ctx.scene, ctx.stats
    H, W = scene.camera.height, scene.camera.width
    flat_ids = ids.ravel()
    surface = np.append(surface_ids(scene.polygons), -1)[flat_ids]  # -1: nothing seen
    # Previews where the shading normal varies inside a polygon (smooth shading): on a plane
    # the light varies as smoothly as the paper's B assumes within its polygon.
    curved = np.zeros(H * W, dtype=bool)
    if scene.smooth:
        curved[pix] = scene.polygons.smooth[flat_ids[pix]]
    preview = _previews(ctx, ids, pix[curved[pix]]) if curved.any() else None
    traced = np.zeros(H * W, dtype=bool)
    signature = np.zeros(H * W, dtype=np.uint64)
    rows, cols = np.divmod(pix, W)
    cells, pix_cell = _grid_cells(rows, cols, n, H, W)
    if ctx.region is not None:
        row0, row1, col0, col1 = ctx.region
        wide = region_margin(n) - n  # (the cells reaching into the widened region, whole)
        wider = (row0 - wide, row1 + wide, col0 - wide, col1 + wide)
        pix, rows, cols, cells, pix_cell = _cells_in_region(wider, pix, rows, cols, cells, pix_cell)
    level = 0
    while True:
        ctx.monitor.progress(0.1 + 0.8 * (1 - 0.5**level), "tracing cell corners")
        corner = _corner_pixels(cells, W)
        _trace_new(ctx, ids, image, traced, signature, corner)
        agree = _agreeing(cells, pix_cell, pix, corner, surface, signature, image, tolerance)
        if preview is not None:
            at = (rows, cols, curved)
            agree &= ~_unlike_blend(cells, pix_cell, pix, at, corner, preview, blend_cells)
        done = agree[pix_cell] & ~traced[pix]
        if done.any():
            cell = pix_cell[done]
            offset = (rows[done] - cells[cell, 0], cols[done] - cells[cell, 2])
            colour = np.take(image, corner[:, agree].ravel(), axis=1).T.reshape(4, -1, 3)
            number = (np.cumsum(agree) - 1)[cell]
            as_b = np.concatenate([np.zeros((len(colour[0]), 1), np.int64), cells[agree]], axis=1)
            image[:, pix[done]] = blend_cells(colour, as_b, number, offset)
        split = ~agree & ((cells[:, 1] - cells[:, 0] > 1) | (cells[:, 3] - cells[:, 2] > 1))
        stats.count("cells", int(np.count_nonzero(agree)))
        if not split.any():
            break
        crease = _creases(cells, split, surface, W)
        stats.count("cells_split_at_crease", int(np.count_nonzero(crease >= 0)))
        halve = split & _even_sides(cells) & (crease < 0).all(axis=0)
        if halve.any():
            known = (surface, signature, image, preview, curved)
            _halfway(ctx, ids, traced, cells[halve], known, W, tolerance)
        moving = split[pix_cell]
        pix, rows, cols = pix[moving], rows[moving], cols[moving]
        cells, pix_cell = _split(cells, pix_cell[moving], rows, cols, H, W, crease)
        level += 1


def region_margin(n: int) -> int:
    """The screen lines beyond a render region that a render of cells of n x n pixels reads, so
    that the region's pixels are the full frame's: the region's cells, whole (n), and at each of
    the splits from n down to 1 pixel, one cell further, as a midpoint's mean (_halfway) reads
    the cells on both sides of it, whose corners were decided by the split before."""
    levels = max(0, int(np.ceil(np.log2(max(n, 1)))))
    return n * (1 + levels)


def _even_sides(cells):
    """(cells,) the cells whose sides both span an even number of pixels, 2 or more: those whose
    split puts a new corner exactly halfway along each side."""
    span_y, span_x = cells[:, 1] - cells[:, 0], cells[:, 3] - cells[:, 2]
    return (span_y > 1) & (span_x > 1) & (span_y % 2 == 0) & (span_x % 2 == 0)


def _halfway(ctx, ids, traced, cells, known, W, tolerance):
    """The split of cells with even sides (``cells``, _even_sides), before their new corners are
    traced: each one's centre is traced first, and a midpoint of a side whose two ends, the
    midpoint itself and the centre are on one surface, and whose ends and centre have one
    signature, takes the mean of its ends instead of a ray (on a curved pixel, also where its
    preview is that mean to within PREVIEW_TOLERANCE; in adaptive B, where the colours of its
    ends and the centre spread by at most ``tolerance``, adaptive B's test of a cell's
    corners). That is B's own blend over a cell one pixel high (the side, from its two
    corners), with the centre, across the cell, as the check that nothing beside the side that
    its ends do not see (a shadow's corner, a reflection one pixel wide) is blended away. A
    midpoint shared by two such cells is blended only when both agree; the others are traced
    with the next level's corners. The mean is a corner from then on."""
    surface, signature, image, preview, curved = known
    y0, y1, x0, x1 = cells.T
    ym, xm = (y0 + y1) // 2, (x0 + x1) // 2
    centre = ym * W + xm
    _trace_new(ctx, ids, image, traced, signature, centre[None])
    c1, c2, c3, c4 = _corner_pixels(cells, W)
    # the sides top, bottom, left, right: their midpoints and their two ends
    mid = np.concatenate([y0 * W + xm, y1 * W + xm, ym * W + x0, ym * W + x1])
    end_a = np.concatenate([c1, c3, c1, c2])
    end_b = np.concatenate([c2, c4, c3, c4])
    c = np.tile(centre, 4)
    s = surface[mid]
    ok = (s >= 0) & (surface[end_a] == s) & (surface[end_b] == s) & (surface[c] == s)
    ok &= traced[end_a] & traced[end_b] & traced[c] & ~traced[mid]
    sig = signature[end_a]
    ok &= (signature[end_b] == sig) & (signature[c] == sig)
    mean = 0.5 * (np.take(image, end_a, axis=1) + np.take(image, end_b, axis=1))
    if tolerance is not None:  # adaptive B's spread, over the ends and the centre
        three = np.stack([np.take(image, k, axis=1) for k in (end_a, end_b, c)])
        ok &= (three.max(axis=0) - three.min(axis=0)).max(axis=0) <= tolerance
    if preview is not None:
        bent = curved[mid]
        half = 0.5 * (preview[end_a].astype(np.float64) + preview[end_b])
        off = np.abs(preview[mid] - half).max(axis=1) > PREVIEW_TOLERANCE
        ok &= ~(bent & off)
    # a midpoint shared by two cells: blended only if both agree
    refused = np.zeros(len(traced), dtype=bool)
    refused[mid[~ok]] = True
    ok &= ~refused[mid]
    blend = mid[ok]
    image[:, blend] = mean[:, ok]
    signature[blend] = sig[ok]
    before = np.count_nonzero(traced)
    traced[blend] = True  # a corner from now on, with its blended colour
    ctx.stats.count("corners_blended_halfway", int(np.count_nonzero(traced)) - before)


def _cells_in_region(region, pix, rows, cols, cells, pix_cell):
    """A render region: the cells that reach into it, whole (so each is split and blended as
    in the full frame), and their pixels."""
    row0, row1, col0, col1 = region
    y0, y1, x0, x1 = cells.T
    keep = (y0 < row1) & (y1 >= row0) & (x0 < col1) & (x1 >= col0)
    mine = keep[pix_cell]
    number = np.cumsum(keep) - 1
    return pix[mine], rows[mine], cols[mine], cells[keep], number[pix_cell[mine]]


def _grid_cells(rows, cols, n, H, W):
    """The image grid's cells (y0, y1, x0, x1), corners included, that hold some of the pixels
    (rows, cols), and each pixel's cell. Cell k along an axis of L pixels spans k n ..
    min(k n + n, L - 1); a pixel on a shared corner line belongs to the cell below or to the
    right of it, the image's last line and column to the last cell."""
    ncy = max(1, -(-(H - 1) // n))
    ncx = max(1, -(-(W - 1) // n))
    ky = np.minimum(rows // n, ncy - 1)
    kx = np.minimum(cols // n, ncx - 1)
    dense = ky * ncx + kx
    used = np.zeros(ncy * ncx, dtype=bool)
    used[dense] = True
    kept = np.flatnonzero(used)
    number = np.cumsum(used) - 1
    cy, cx = np.divmod(kept, ncx)
    y0, x0 = cy * n, cx * n
    cells = np.stack([y0, np.minimum(y0 + n, H - 1), x0, np.minimum(x0 + n, W - 1)], axis=1)
    return cells, number[dense]


def _corner_pixels(cells, W):
    """(4, cells) flat pixel indices of C1 (top left), C2 (top right), C3, C4 (bottom)."""
    y0, y1, x0, x1 = cells.T
    return np.stack([y0 * W + x0, y0 * W + x1, y1 * W + x0, y1 * W + x1])


def _trace_new(ctx, ids, image, traced, signature, corner):
    """Traces the corners not traced yet where a polygon is seen (the others are the
    background, and a cell with one never agrees), as A would trace those pixels."""
    mark = np.zeros(len(traced), dtype=bool)
    mark[corner.ravel()] = True
    new = np.flatnonzero(mark & ~traced & (ids.ravel() >= 0))
    if not len(new):
        return
    colour, signature[new] = trace_pixels(ctx, ids, new)
    image[:, new] = colour.T
    traced[new] = True
    ctx.stats.rays["primary"] += len(new)


def _agreeing(cells, pix_cell, pix, corner, surface, signature, image, tolerance):
    """(cells,) the cells to blend: corners on one surface with one signature, every covered
    pixel on that surface, and (adaptive B) corner colours within ``tolerance``."""
    s = surface[corner]  # (4, cells)
    agree = (s[0] >= 0) & (s == s[0]).all(axis=0)
    sig = signature[corner]
    agree &= (sig == sig[0]).all(axis=0)
    nc = len(cells)
    same = surface[pix] == s[0][pix_cell]
    agree &= np.bincount(pix_cell, weights=same, minlength=nc) == np.bincount(
        pix_cell, minlength=nc
    )
    if tolerance is not None and agree.any():
        at = corner[:, agree]
        colour = np.take(image, at.ravel(), axis=1).reshape(3, 4, -1)
        spread = (colour.max(axis=1) - colour.min(axis=1)).max(axis=0)
        agree[np.flatnonzero(agree)[spread > tolerance]] = False
    return agree


def _unlike_blend(cells, pix_cell, pix, at, corner, preview, blend_cells):
    """(cells,) the cells holding a curved pixel (``at``: rows, columns, curved per flat pixel)
    whose preview (_previews) differs from the blend of the corners' previews by more than
    PREVIEW_TOLERANCE in some channel: a highlight, a bump or a fall-off of light inside the
    cell that the corners alone would blend away. (Where the light varies smoothly, the
    previews blend as well as the colours, and the cell is whole.)"""
    rows, cols, curved = at
    sel = np.flatnonzero(curved[pix])
    if not len(sel):
        return np.zeros(len(cells), dtype=bool)
    cell = pix_cell[sel]
    corner_preview = np.take(preview, corner.ravel(), axis=0).reshape(4, -1, 3)
    as_b = np.concatenate([np.zeros((len(cells), 1), np.int64), cells], axis=1)
    offset = (rows[sel] - cells[cell, 0], cols[sel] - cells[cell, 2])
    blended = blend_cells(corner_preview.astype(np.float64), as_b, cell, offset)
    off = np.abs(preview[pix[sel]].T - blended).max(axis=0) > PREVIEW_TOLERANCE
    return np.bincount(cell, weights=off, minlength=len(cells)) > 0


class _Unoccluded:
    """A search that every shadow ray crosses freely: the preview's lights reach everywhere."""

    def transmittance(self, rays, kt_of_polygon, counters):
        return np.ones(len(rays))


def _previews(ctx, ids, pix):
    """(H*W, 3) float32: the local colour at every covered pixel's primary hit with no shadow
    (no shadow ray is cast): the shading model's own light, normals and highlights, for a
    fraction of a tree's cost (which is mostly shadow rays). Shadows and what the children
    see are the corners' signatures' part."""
    scene = ctx.scene
    cam = scene.camera
    out = np.zeros((cam.width * cam.height, 3), dtype=np.float32)
    stats = RenderStats(scene, "B")  # (the preview's counts are not the render's)
    step = 1 << 15
    for s in range(0, len(pix), step):
        ctx.monitor.check()
        chunk = pix[s : s + step]
        out[chunk], _ = local_at_pixels(ctx, ids, chunk, _Unoccluded(), stats)
    return out


def local_at_pixels(ctx, ids, pix, search, stats):
    """(colour (N, 3), lit bits (N,)) of the shading model's local light at the primary hits
    of the pixels ``pix`` (flat indices; ``search`` answers the shadow rays)."""
    scene = ctx.scene
    cam = scene.camera
    rows, cols = np.divmod(pix, cam.width)
    d = cam.directions(rows, cols)
    poly = ids.ravel()[pix]
    level = Level(
        root=np.arange(len(pix)),
        parent=np.full(len(pix), -1),
        kind=np.zeros(len(pix), dtype=np.int64),
        rays=Rays.make(cam.eye, d),
        poly=poly,
        t=plane_depth(scene, d, poly),
    )
    return ctx.model.local(hit_points(scene, level), stats, search)


def _creases(cells, split, surface, W):
    """(2, cells): for each split cell whose pixels two surfaces share along a straight line
    (every column left of some column sees one surface, the rest another; or so by lines), the
    first column (row 0) or line (row 1) of the second surface, -1 elsewhere. Such a cell is
    split there, in two (_split), instead of in four at its middle: each part is one surface,
    and its corners lie beside the crease rather than across it. ``surface``: per flat pixel,
    -1 where nothing is seen (a straight silhouette is a crease too)."""
    out = np.full((2, len(cells)), -1, dtype=np.int64)
    at = np.flatnonzero(split)
    if not len(at):
        return out
    y0, y1, x0, x1 = cells[at].T
    span = int(max((y1 - y0).max(), (x1 - x0).max()))
    k = np.arange(span + 1)
    yy = np.minimum(y0[:, None] + k, y1[:, None])  # (a short side repeats its last line)
    xx = np.minimum(x0[:, None] + k, x1[:, None])
    block = surface[yy[:, :, None] * W + xx[:, None, :]]  # (cells, lines, columns)
    for axis, (start, span_k) in enumerate(((x0, x1 - x0), (y0, y1 - y0))):
        b = block if axis == 0 else block.transpose(0, 2, 1)  # (cells, along, across)
        value = b[:, 0, :]
        uniform = (b == value[:, None, :]).all(axis=1)  # each column one surface
        # columns 0..j all the first column's surface; columns j..end all the last one's
        first = np.logical_and.accumulate(uniform & (value == value[:, :1]), axis=1)
        as_last = uniform & (value == value[:, -1:])
        last = np.logical_and.accumulate(as_last[:, ::-1], axis=1)[:, ::-1]
        two = value[:, 0] != value[:, -1]
        # the crease before column j: columns < j the first surface, columns >= j the last
        ok = first[:, :-1] & last[:, 1:] & two[:, None] & (k[1:][None] <= span_k[:, None])
        has = ok.any(axis=1) & (out[0, at] < 0)
        out[axis, at[has]] = start[has] + 1 + ok[has].argmax(axis=1)
    return out


def _split(cells, pix_cell, rows, cols, H, W, crease=None):
    """The quadrants of the split cells that hold some of the pixels (rows, cols), at the cell's
    middle line and column (a side of one pixel's step is not split), sharing that line and
    column as corners; a pixel on it belongs to the quadrant below or to the right."""
    y0, y1, x0, x1 = (cells[pix_cell, k] for k in range(4))
    ym = np.where(y1 - y0 > 1, (y0 + y1) // 2, y0)
    xm = np.where(x1 - x0 > 1, (x0 + x1) // 2, x0)
    top = (rows < ym) | (ym == y0)
    left = (cols < xm) | (xm == x0)
    ny0, ny1 = np.where(top, y0, ym), np.where(top, np.where(ym == y0, y1, ym), y1)
    nx0, nx1 = np.where(left, x0, xm), np.where(left, np.where(xm == x0, x1, xm), x1)
    if crease is not None:  # a cell with a crease (_creases): two parts, each its own surface
        at_x, at_y = crease[0][pix_cell], crease[1][pix_cell]
        by_x, by_y = at_x >= 0, at_y >= 0
        before_x, before_y = cols < at_x, rows < at_y
        ny0 = np.where(by_x, y0, np.where(by_y, np.where(before_y, y0, at_y), ny0))
        ny1 = np.where(by_x, y1, np.where(by_y, np.where(before_y, at_y - 1, y1), ny1))
        nx0 = np.where(by_y, x0, np.where(by_x, np.where(before_x, x0, at_x), nx0))
        nx1 = np.where(by_y, x1, np.where(by_x, np.where(before_x, at_x - 1, x1), nx1))
    # A cell is named by its top-left pixel: cells never share one.
    key = ny0 * W + nx0
    used = np.zeros(H * W, dtype=bool)
    used[key] = True
    number = np.cumsum(used) - 1
    first = np.zeros(H * W, dtype=np.int64)
    first[key] = np.arange(len(key))
    at = first[np.flatnonzero(used)]
    new = np.stack([ny0[at], ny1[at], nx0[at], nx1[at]], axis=1)
    return new, number[key]
