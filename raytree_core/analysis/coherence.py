"""How Algorithm B's cells across surfaces (algorithms/surface_cells.py) compare with A.

The measure of the coherence target: the primary rays B shoots against A's, and the pixels B
makes darker than A by more than a threshold (in the 8-bit sRGB image a user sees) *away from
edges*. An edge pixel is one within 1 pixel (its 3 x 3 neighbourhood) of a pixel that, in A's
primary visibility, sees another surface (geometry/surfaces.py; the background counts as one:
silhouettes and creases), or whose primary hit is reached by another set of lights (shadow
edges). Those are where B's blend meets what it cannot know; elsewhere B must match A.
"""

from __future__ import annotations

import numpy as np

from ..accel import make_search
from ..algorithms.algorithm_a import trace_pixels
from ..algorithms.context import RenderContext
from ..algorithms.primary import visible_polygons
from ..algorithms.stats import RenderStats
from ..algorithms.surface_cells import local_at_pixels
from ..geometry.surfaces import surface_ids
from ..io.imageio import to_8bit


def lit_bits(scene, ids) -> np.ndarray:
    """(H, W) int64: which lights reach each pixel's primary hit (bit k: light k), -1 where
    no polygon is seen."""
    pix = np.flatnonzero(ids.ravel() >= 0)
    stats = RenderStats(scene, "A")
    ctx = RenderContext(scene, make_search(scene.polygons, 1), stats)
    out = np.full(ids.size, -1, dtype=np.int64)
    out[pix] = local_at_pixels(ctx, ids, pix, ctx.search, stats)[1]
    return out.reshape(ids.shape)


def edge_mask(scene) -> np.ndarray:
    """(H, W) bool: pixels within 1 pixel of a change of surface or of lit bits."""
    ids = visible_polygons(scene)
    return _near_change(_surface_seen(scene, ids)) | _near_change(lit_bits(scene, ids))


def _surface_seen(scene, ids) -> np.ndarray:
    """(H, W): the surface (geometry/surfaces.py) each pixel sees, -1 where it sees nothing."""
    return np.append(surface_ids(scene.polygons), -1)[ids]


def _neighbour_differs(label, axis: int) -> np.ndarray:
    """(H, W) bool: pixels whose neighbour before or after them along ``axis`` (0: the one
    above or below, 1: left or right) has another label."""
    label = np.moveaxis(np.asarray(label), axis, 0)  # (a view: the axis looked along first)
    change = label[1:] != label[:-1]
    out = np.zeros(label.shape, dtype=bool)
    out[1:] |= change
    out[:-1] |= change
    return np.moveaxis(out, 0, axis)


def next_to_other_surface(scene) -> np.ndarray:
    """(H, W) bool: covered pixels with a 4-neighbour that sees another surface (or nothing).
    A cell of B across surfaces that holds such a pixel and its neighbour never agrees, so B
    splits there down to pixels: about that many primary rays are traced whatever n is (the
    figures in docs/performance.md, "B n = 4 against A on held-out scenes")."""
    ids = visible_polygons(scene)
    surface = _surface_seen(scene, ids)
    return (_neighbour_differs(surface, 0) | _neighbour_differs(surface, 1)) & (ids >= 0)


def must_trace(labels, n: int) -> np.ndarray:
    """(H, W) bool: the pixels that any Algorithm B with cells of n x n pixels traces, if it
    never blends a cell holding two labels; ``labels``: (H, W) arrays (the surface each pixel
    sees, -1 for none, and its tree's signature), a pixel's label being all of them.

    Why these. B traces its grid's corners (every n-th line and column, and the last), where a
    polygon is seen. Any other pixel it does not trace takes a blend of traced pixels of its
    own label: inside a cell (a rectangle whose pixels share one label) from the cell's four
    corners, which needs its four neighbours in the cell; on a side of a cell, from the side's
    two ends, which needs its two neighbours along that side. So a covered pixel whose label
    differs from a neighbour's across a line *and* from a neighbour's across a column (the
    image's edge counts as another label) can be neither: it is a corner, traced. However the
    cells split, B traces at least these pixels: a lower bound on its primary rays, not a count
    any B reaches (a corner of a cell is traced wherever the cell needs one)."""
    first = np.asarray(labels[0])
    H, W = first.shape
    across_line = np.zeros((H, W), dtype=bool)  # a neighbour above or below differs
    across_column = np.zeros((H, W), dtype=bool)  # a neighbour left or right differs
    across_line[0] = across_line[-1] = True
    across_column[:, 0] = across_column[:, -1] = True
    for label in labels:
        across_line |= _neighbour_differs(label, 0)
        across_column |= _neighbour_differs(label, 1)
    rows, cols = np.arange(H), np.arange(W)
    grid = ((rows % n == 0) | (rows == H - 1))[:, None] & ((cols % n == 0) | (cols == W - 1))[None]
    return (first >= 0) & (grid | (across_line & across_column))


def ray_bound(scene, n: int = 4) -> dict:
    """A's primary rays (the covered pixels) and must_trace's lower bound on B n's, with the
    labels B compares (the surface each pixel sees and its tree's signature, A's trees traced
    over the octree: the same hits), and with the surface alone."""
    ids = visible_polygons(scene)
    surface = _surface_seen(scene, ids)
    pix = np.flatnonzero(ids.ravel() >= 0)
    ctx = RenderContext(scene, make_search(scene.polygons), RenderStats(scene, "A"))
    signature = np.zeros(ids.size, dtype=np.uint64)
    signature[pix] = trace_pixels(ctx, ids, pix)[1]
    signature = signature.reshape(ids.shape)
    return {
        "covered": len(pix),
        "must_trace": int(must_trace((surface, signature), n).sum()),
        "must_trace_surface_only": int(must_trace((surface,), n).sum()),
    }


def _near_change(label) -> np.ndarray:
    """Pixels whose 3 x 3 neighbourhood holds another label than theirs, or whose label
    another pixel's neighbourhood differs from (both sides of every change)."""
    H, W = label.shape
    pad = np.pad(label, 1, mode="edge")
    change = np.zeros((H, W), dtype=bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            change |= pad[dy : dy + H, dx : dx + W] != label
    return change


def darker_than(a, b, threshold=16) -> np.ndarray:
    """(H, W) bool: pixels where image ``b`` is darker than ``a`` by more than ``threshold``
    (of 255) in some channel of the 8-bit sRGB images (linear float inputs)."""
    return (to_8bit(a).astype(np.int64) - to_8bit(b).astype(np.int64)).max(axis=2) > threshold


def measure(data, mesh=4, threshold=16) -> dict:
    """C against D with the surface and the polygon cells on one scene (a dict of the scene
    format): primary rays and the pixels darker than C's, everywhere and away from edges."""
    from ..algorithms.render import render
    from ..geometry.scene import load_scene

    away = ~edge_mask(load_scene(data))
    a = render(data, "C", octree_min_polygons=1)
    out = {"C": {"primary_rays": a.stats["rays"]["primary"]}}
    for coherence in ("polygon", "surface"):
        b = render(dict(data, coherence=coherence), "D", mesh=mesh, octree_min_polygons=1)
        dark = darker_than(a.image, b.image, threshold)
        out[f"D {coherence}"] = {
            "primary_rays": b.stats["rays"]["primary"],
            "ray_ratio": b.stats["rays"]["primary"] / max(1, a.stats["rays"]["primary"]),
            "darker": int(dark.sum()),
            "darker_away_from_edges": int((dark & away).sum()),
            "darker_than_64": int(darker_than(a.image, b.image, 64).sum()),
        }
    return out
