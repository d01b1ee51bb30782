"""The ray tree (the paper's ART, sections 3.1.2 and 3.1.4), built level by level for a batch of
roots and combined in post-order: the one tree loop, whatever the shading model.

Every hit asks the render's shading model (shading/model.py; the paper's in shading/paper.py,
the calibrated one in shading/calibrated.py) for its local colour and for its children: a
reflected ray (left child) and a transmitted ray (right child, bent by Snell's law with the
model's eta), down to the scene's ``max_depth`` (1 = the roots alone). Under total internal
reflection there is no transmitted child and ``total_internal_reflections`` counts it. A child
ray that hits nothing leaves the batch (adding at once what the model says a miss sees). Then,
children before parents, each child adds the model's ``contribution`` (its weight, its distance
D from the parent's hit point, its colour) to its parent's colour: the paper's
C_A = C_A + ks_A * C_B / D_AB + kt_A * C_C / D_AC, or the calibrated weights with no 1/D.

Each root also gets a signature, a hash of what its tree saw (the polygons its nodes hit and
which lights reached each), for adaptive B.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.normals import shading_normals
from ..geometry.rays import EPS, Rays, reflect, refract
from ..geometry.surfaces import surface_ids
from ..shading.model import Hits

ROOT, REFLECTED, TRANSMITTED = 0, 1, 2
_MIX = np.uint64(0x9E3779B97F4A7C15)


@dataclass
class Level:
    """The nodes of one level of every tree in the batch."""

    root: np.ndarray  # which root (pixel or cell corner) each node belongs to
    parent: np.ndarray  # index into the previous level, -1 for roots
    kind: np.ndarray  # ROOT, REFLECTED or TRANSMITTED
    rays: Rays  # the ray that reached the node
    poly: np.ndarray  # the polygon it hit
    t: np.ndarray  # distance along the (unit) ray: D from the parent's hit point
    weight: np.ndarray | None = None  # the model's weight of the node in its parent
    colour: np.ndarray | None = None
    signature: np.ndarray | None = None


def hit_points(scene, level: Level) -> Hits:
    rays = level.rays
    d = rays.direction
    point = rays.origin + level.t[:, None] * d
    # A computed hit point is off the true one by rounding relative to the magnitudes involved;
    # the bound travels with the rays spawned here (culling.plane_distance).
    err = 16 * EPS * (np.abs(rays.origin).max(axis=1) + np.abs(level.t)) + rays.origin_error
    n = scene.polygons.normal[level.poly]
    facing = np.where((np.einsum("ij,ij->i", n, d) > 0)[:, None], -n, n)
    if scene.smooth:  # the corner normals interpolated across the polygon (geometry/normals.py)
        facing = shading_normals(scene.polygons, level.poly, point, d, facing)
    return Hits(
        point=point,
        normal=facing,
        geometric=n,
        view=-d,
        poly=level.poly,
        material=scene.polygons.material[level.poly],
        point_error=err,
    )


def _mix(a: np.ndarray, b) -> np.ndarray:
    with np.errstate(over="ignore"):
        x = (a.astype(np.uint64) ^ np.asarray(b).astype(np.uint64)) * _MIX
        return x ^ (x >> np.uint64(29))


def trace(ctx, rays: Rays, poly: np.ndarray, t: np.ndarray):
    """Colours of a batch of roots whose hits are known (polygon ``poly`` at distance ``t``),
    shaded by ``ctx.model`` (a RenderContext, context.py).

    Returns (colour (N, 3), signature (N,) uint64). The signature hashes what each tree saw
    (the polygons hit by its descendants and which lights reached each hit); two roots with
    the same signature had trees of the same shape (adaptive B uses it).
    """
    scene, stats, model = ctx.scene, ctx.stats, ctx.model
    # B's cells span surfaces (geometry/surfaces.py): the signature hashes surfaces, not polygons
    seen = surface_ids(scene.polygons) if scene.coherence == "surface" else None
    levels = []
    level = Level(
        root=np.arange(len(poly)),
        parent=np.full(len(poly), -1),
        kind=np.full(len(poly), ROOT, dtype=np.int64),
        rays=rays,
        poly=np.asarray(poly),
        t=np.asarray(t, dtype=np.float64),
    )
    for depth in range(1, scene.max_depth + 1):
        with stats.phase("intersections_colour_shadows"):
            hits = hit_points(scene, level)
            level.colour, lit = model.local(hits, stats, ctx.search, ctx.monitor)
            ident = level.poly if seen is None else seen[level.poly]
            level.signature = _mix(_mix(ident, lit), level.kind)
        levels.append(level)
        if depth == scene.max_depth or not model.branches:
            break
        ctx.monitor.check()
        with stats.phase("shooting_rays"):
            level = _spawn(ctx, level, hits)
        if level is None:
            break
    with stats.phase("reflected_transmitted_contribution"):
        for k in range(len(levels) - 1, 0, -1):  # post-order: children before parents
            child, parent = levels[k], levels[k - 1]
            add = model.contribution(child.weight, child.t, child.colour)
            np.add.at(parent.colour, child.parent, add)
            sig = np.zeros(len(parent.poly), dtype=np.uint64)
            np.add.at(sig, child.parent, _mix(child.signature, child.kind))
            # Only nodes with children take their hash, so that a root's signature is its own
            # tree's, whatever else its batch holds (a tile on a worker, a chunk here).
            # (a mask, not np.unique: numpy 2's unique hashes, and the order does not matter)
            has = np.zeros(len(parent.poly), dtype=bool)
            has[child.parent] = True
            parent.signature[has] = _mix(parent.signature[has], sig[has])
    return levels[0].colour, levels[0].signature


def _children(ctx, level: Level, hits: Hits):
    """The model's children of a level's hits, reflected then transmitted: (parent index,
    direction, kind, weight) of each, or None."""
    stats = ctx.stats
    d = level.rays.direction
    b = ctx.model.children(hits, d)
    parts = []
    if len(b.reflect):
        parts.append(
            (b.reflect, reflect(d[b.reflect], hits.normal[b.reflect]), REFLECTED, b.reflect_weight)
        )
        stats.rays["reflected"] += len(b.reflect)
    if len(b.transmit):
        tdir, tir = refract(d[b.transmit], hits.normal[b.transmit], b.eta)
        if tir.any():
            stats.count("total_internal_reflections", int(tir.sum()))
        keep = ~tir
        t_idx = b.transmit[keep]
        parts.append((t_idx, tdir[keep], TRANSMITTED, b.transmit_weight[keep]))
        stats.rays["transmitted"] += len(t_idx)
    if not parts:
        return None
    parent = np.concatenate([p[0] for p in parts])
    direction = np.concatenate([p[1] for p in parts])
    kind = np.concatenate([np.full(len(p[0]), p[2]) for p in parts])
    weight = np.concatenate([p[3] for p in parts])
    return parent, direction, kind, weight


def _spawn(ctx, level: Level, hits: Hits) -> Level | None:
    """The next level: the children's rays, their nearest hits, misses dropped (a miss adds
    what the model says it sees to its parent at once)."""
    children = _children(ctx, level, hits)
    if children is None:
        return None
    parent, direction, kind, weight = children
    # The child starts at the hit point and never hits the polygon it leaves; neighbours are
    # tested with an error bound that scales with the coordinates (culling.plane_distance).
    rays = Rays.make(
        hits.point[parent],
        direction,
        origin_error=hits.point_error[parent],
        skip=hits.poly[parent],
    )
    hp, ht = ctx.search.intersect(rays, ctx.stats.culling)
    miss = hp < 0
    if ctx.model.sees_background and miss.any():
        np.add.at(level.colour, parent[miss], ctx.model.background(weight[miss]))
    hit = np.nonzero(~miss)[0]
    if len(hit) == 0:
        return None
    return Level(
        root=level.root[parent[hit]],
        parent=parent[hit],
        kind=kind[hit],
        rays=rays.take(hit),
        poly=hp[hit],
        t=ht[hit],
        weight=weight[hit],
    )
