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
    surface = np.append(surface_ids(scene.polygons), -1)[ids]
    mask = _near_change(surface) | _near_change(lit_bits(scene, ids))
    return mask


def next_to_other_surface(scene) -> np.ndarray:
    """(H, W) bool: covered pixels with a 4-neighbour that sees another surface (or nothing).
    A cell of B across surfaces that holds such a pixel and its neighbour never agrees, so B
    splits there down to pixels: about that many primary rays are traced whatever n is (the
    figures in docs/performance.md, "B n = 4 against A on held-out scenes")."""
    ids = visible_polygons(scene)
    surface = np.append(surface_ids(scene.polygons), -1)[ids]
    out = np.zeros(ids.shape, dtype=bool)
    across = surface[:, :-1] != surface[:, 1:]
    out[:, :-1] |= across
    out[:, 1:] |= across
    down = surface[:-1] != surface[1:]
    out[:-1] |= down
    out[1:] |= down
    return out & (ids >= 0)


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
