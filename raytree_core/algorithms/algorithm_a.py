"""Algorithm A (section 3.1): a primary ray at every pixel where a polygon is, a full ray tree
per pixel, the post-order combination at its root."""

from __future__ import annotations

import numpy as np

from ..geometry.rays import Rays
from .primary import plane_depth, visible_polygons
from .raytree import trace

ROOTS_PER_CHUNK = 1 << 15  # bounds memory: the tree of a chunk holds a few times this many rays
# The nodes one chunk's tree may hold (limits.TREE_BYTES): a chunk of roots whose trees have
# been seen to hold k nodes each is NODE_BUDGET / 2k roots (twice: margin for the next part of
# the image), within [roots_per_chunk, ROOTS_PER_CHUNK].
NODE_BUDGET = 1 << 17


def roots_per_chunk(scene) -> int:
    """The first chunk's roots: few enough when every hit may branch in two (reflection and
    transmission) down to the scene's depth, the worst case before any tree is seen."""
    fan_out = 2 if (scene.uses_reflection and scene.uses_transmission) else 1
    growth = fan_out ** (scene.max_depth - 1)
    return max(256, ROOTS_PER_CHUNK // min(growth, 1 << 7))


def _next_chunk(first, nodes_per_root) -> int:
    """The roots of the next chunk, from the most nodes per root a chunk had so far: the chunk
    of a deep tree grows from the worst case's 256 roots to what its trees really hold (the
    image is the same: each root's tree is its own, whatever its chunk holds)."""
    fit = int(NODE_BUDGET // (2 * max(nodes_per_root, 1.0)))
    return max(first, min(ROOTS_PER_CHUNK, fit))


def pixel_roots(scene, pix, poly):
    """The primary rays of the pixels ``pix`` (flat indices) and their distances to the
    polygons ``poly`` they hit (primary.plane_depth): the same numbers in any batch."""
    cam = scene.camera
    rows, cols = np.divmod(pix, cam.width)
    d = cam.directions(rows, cols)
    return Rays.make(cam.eye, d), plane_depth(scene, d, poly)


def trace_pixels(ctx, ids, pix, fraction=(0.0, 1.0)):
    """Colours of the pixels ``pix`` (flat indices) from their primary hits, chunk by chunk
    (or tile by tile on the worker processes of ``ctx.pool``, parallel.py). The hit's distance
    is taken here, from the ray itself (primary.plane_depth)."""
    scene, monitor = ctx.scene, ctx.monitor
    flat_ids = ids.ravel()
    if ctx.pool is not None:
        return ctx.pool.trace_pixels(ctx, pix, flat_ids[pix], fraction)
    colour = np.zeros((len(pix), 3))
    signature = np.zeros(len(pix), dtype=np.uint64)
    first = step = roots_per_chunk(scene)
    f0, f1 = fraction
    s, most = 0, 0.0
    rays_of = ctx.stats.rays
    while s < len(pix):
        monitor.check()
        monitor.progress(f0 + (f1 - f0) * s / max(1, len(pix)), "tracing ray trees")
        chunk = pix[s : s + step]
        poly = flat_ids[chunk]
        rays, t = pixel_roots(scene, chunk, poly)
        before = rays_of["reflected"] + rays_of["transmitted"]
        colour[s : s + step], signature[s : s + step] = trace(ctx, rays, poly, t)
        children = rays_of["reflected"] + rays_of["transmitted"] - before
        most = max(most, 1 + children / len(chunk))
        s += step
        step = _next_chunk(first, most)
    return colour, signature


def visible_ids(ctx, margin=0):
    """The polygon seen at each pixel (primary.visible_polygons), on the worker processes'
    bands of screen lines when there are workers; in a render region, on its lines and
    ``margin`` more each side."""
    with ctx.stats.phase("shooting_rays"):
        if ctx.pool is not None:
            ids = ctx.pool.primary(ctx, ctx.rows(margin))
        else:
            ids = visible_polygons(ctx.scene, ctx.stats, ctx.monitor, rows=ctx.rows(margin))
    ctx.search  # noqa: B018 (built now, if not yet: the ray trees that follow need it)
    return ids


def in_region(ctx, pix):
    """Which of the pixels ``pix`` (flat indices) lie in the render region (all without one)."""
    if ctx.region is None:
        return np.ones(len(pix), dtype=bool)
    row0, row1, col0, col1 = ctx.region
    rows, cols = np.divmod(pix, ctx.scene.camera.width)
    return (rows >= row0) & (rows < row1) & (cols >= col0) & (cols < col1)


def render_a(ctx):
    cam = ctx.scene.camera
    H, W = cam.height, cam.width
    ids = visible_ids(ctx)
    pix = np.flatnonzero(ids >= 0)
    pix = pix[in_region(ctx, pix)]
    ctx.stats.rays["primary"] += len(pix)
    image = np.empty((H * W, 3))
    image[:] = ctx.scene.background
    image[pix], _ = trace_pixels(ctx, ids, pix, (0.05, 1.0))
    return image.reshape(H, W, 3), ids
