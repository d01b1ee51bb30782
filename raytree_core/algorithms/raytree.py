"""The ray tree (the paper's ART, sections 3.1.2 and 3.1.4), built level by level for a batch of
roots and combined in post-order.

Every hit spawns a reflected ray (left child) where its material has ks > 0 and a transmitted
ray (right child) where it has kt > 0, down to the scene's ``max_depth`` (1 = the roots alone).
A child ray that hits nothing adds nothing and leaves the batch. Then, children before parents,

    C_A = C_A + ks_A * C_B / D_AB + kt_A * C_C / D_AC

where D is the distance between the two hit points. As D goes to 0 (touching polygons, a
concave corner) 1/D blows up, so the distance used is ``max(D, min_distance)`` with the scene's
``min_distance``, by default 1 scene unit: the division then attenuates and never amplifies
(for D < 1 the paper's formula would make a polygon touching a mirror glow brighter than the
light it receives; the paper's scenes, in screen-sized units, had D >> 1). Every ratio stays
below ks / min_distance, so the output is bounded; for D >= min_distance the paper's formula
holds exactly.

Transmission (Snell's law): a ray that meets the side of a polygon its normal points to (the
right-handed vertex order) enters the material, eta = 1 / ior; from the other side it leaves,
eta = ior. Under total internal reflection there is no transmitted child (nothing bends out;
the reflected child, if ks > 0, is there as always) and ``total_internal_reflections`` counts it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..accel.brute_force import BruteForce
from ..geometry.rays import EPS, Rays, reflect, refract
from ..shading.paper import local_colour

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
    colour: np.ndarray | None = None
    signature: np.ndarray | None = None


@dataclass
class Hits:
    point: np.ndarray
    normal: np.ndarray  # facing the incoming ray
    geometric: np.ndarray  # the polygon's own normal
    view: np.ndarray
    poly: np.ndarray
    material: np.ndarray
    point_error: np.ndarray


def hit_points(scene, level: Level) -> Hits:
    rays = level.rays
    d = rays.direction
    point = rays.origin + level.t[:, None] * d
    # A computed hit point is off the true one by rounding relative to the magnitudes involved;
    # the bound travels with the rays spawned here (culling.plane_distance).
    err = 16 * EPS * (np.abs(rays.origin).max(axis=1) + np.abs(level.t)) + rays.origin_error
    n = scene.polygons.normal[level.poly]
    facing = np.where((np.einsum("ij,ij->i", n, d) > 0)[:, None], -n, n)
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


def trace(scene, rays: Rays, poly: np.ndarray, t: np.ndarray, stats, monitor=None, search=None):
    """Colours of a batch of roots whose hits are known (polygon ``poly`` at distance ``t``).

    Returns (colour (N, 3), signature (N,) uint64). The signature hashes what each tree saw
    (the polygons hit by its descendants and which lights reached each hit); two roots with
    the same signature had trees of the same shape (adaptive B uses it).
    """
    if scene.shading == "calibrated":  # Cycles' units, no 1/D (calibrated.py, docs/cycles.md)
        from ..shading.calibrated import trace_calibrated

        return trace_calibrated(scene, rays, poly, t, stats, monitor, search)
    m = scene.materials
    search = search or BruteForce(scene.polygons)
    levels = []
    level = Level(
        root=np.arange(len(poly)),
        parent=np.full(len(poly), -1),
        kind=np.zeros(len(poly), dtype=np.int64),
        rays=rays,
        poly=np.asarray(poly),
        t=np.asarray(t, dtype=np.float64),
    )
    reflects = scene.uses_reflection
    transmits = scene.uses_transmission
    for depth in range(1, scene.max_depth + 1):
        with stats.phase("intersections_colour_shadows"):
            hits = hit_points(scene, level)
            level.colour, lit = local_colour(scene, hits, stats, search)
            level.signature = _mix(_mix(level.poly, lit), level.kind)
        levels.append(level)
        if depth == scene.max_depth or not (reflects or transmits):
            break
        if monitor is not None:
            monitor.check()
        with stats.phase("shooting_rays"):
            level = _spawn(scene, level, hits, stats, search)
        if level is None:
            break
    with stats.phase("reflected_transmitted_contribution"):
        for k in range(len(levels) - 1, 0, -1):  # post-order: children before parents
            child, parent = levels[k], levels[k - 1]
            pmat = scene.polygons.material[parent.poly[child.parent]]
            coef = np.where(child.kind == REFLECTED, m.ks[pmat], m.kt[pmat])
            D = np.maximum(child.t, scene.min_distance)
            np.add.at(parent.colour, child.parent, (coef / D)[:, None] * child.colour)
            sig = np.zeros(len(parent.poly), dtype=np.uint64)
            np.add.at(sig, child.parent, _mix(child.signature, child.kind))
            parent.signature = _mix(parent.signature, sig)
    return levels[0].colour, levels[0].signature


def _spawn(scene, level: Level, hits: Hits, stats, search) -> Level | None:
    """The next level: reflected and transmitted rays, their nearest hits, misses dropped."""
    m = scene.materials
    ks, kt, ior = m.ks[hits.material], m.kt[hits.material], m.ior[hits.material]
    d = level.rays.direction
    parts = []
    r_idx = np.nonzero(ks > 0)[0]
    if len(r_idx):
        parts.append((r_idx, reflect(d[r_idx], hits.normal[r_idx]), REFLECTED))
        stats.rays["reflected"] += len(r_idx)
    t_idx = np.nonzero(kt > 0)[0]
    if len(t_idx):
        entering = np.einsum("ij,ij->i", d[t_idx], hits.geometric[t_idx]) < 0
        eta = np.where(entering, 1.0 / ior[t_idx], ior[t_idx])
        tdir, tir = refract(d[t_idx], hits.normal[t_idx], eta)
        if tir.any():
            stats.count("total_internal_reflections", int(tir.sum()))
        t_idx, tdir = t_idx[~tir], tdir[~tir]
        parts.append((t_idx, tdir, TRANSMITTED))
        stats.rays["transmitted"] += len(t_idx)
    if not parts:
        return None
    parent = np.concatenate([p[0] for p in parts])
    direction = np.concatenate([p[1] for p in parts])
    kind = np.concatenate([np.full(len(p[0]), p[2]) for p in parts])
    # The child starts at the hit point and never hits the polygon it leaves; neighbours are
    # tested with an error bound that scales with the coordinates (culling.plane_distance).
    rays = Rays.make(
        hits.point[parent],
        direction,
        origin_error=hits.point_error[parent],
        skip=hits.poly[parent],
    )
    hp, ht = search.intersect(rays, stats.culling)
    hit = np.nonzero(hp >= 0)[0]
    if len(hit) == 0:
        return None
    return Level(
        root=level.root[parent[hit]],
        parent=parent[hit],
        kind=kind[hit],
        rays=rays.take(hit),
        poly=hp[hit],
        t=ht[hit],
    )
