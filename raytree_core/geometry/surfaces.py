"""Surfaces: the polygons that Algorithm B's cells may span (object-identity coherence).

The paper's cells belong to one polygon, so on a mesh whose polygons are smaller than a cell
B saves no ray. Pixel-selected ray tracing (Akimoto et al. 1991) interpolates instead wherever
the corners of a cell see the same *object*. Here the identity is finer than an object, so that
an interpolation never crosses a crease: two polygons are on one surface when a chain of
shared corners joins them along which

* the mesh (the input object) and the material are the same, and
* the shading normal is continuous: smooth faces meet at a corner with the same corner normal
  (Blender's split normals differ across a sharp edge, so a sharp edge separates surfaces),
  flat faces meet at a corner with the same plane normal (coplanar: a shared point and a
  shared normal give the same plane), and a smooth face joins a flat one only where its
  corner normal is the flat face's normal.

Corners are compared by their exact coordinates (a mesh's shared vertex is one number copied
to every face using it, and the triangles of a split face copy their face's vertices) and by
their normal rounded to NORMAL_STEP, so that the last bits of two normals computed for the
same plane do not tell them apart. A flat-shaded curved mesh (every facet its own plane) has
one surface per facet, and B over it is the paper's per-polygon B: interpolating across facets
would hide the facets the user asked for.
"""

from __future__ import annotations

import numpy as np

NORMAL_STEP = 2.0**-20  # normals equal to about 1e-6 are one direction (a few 1e-6 degrees)


def surface_ids(polygons) -> np.ndarray:
    """(P,) int64 surface of every polygon, numbered 0, 1, ... in the order of their first
    polygon. Computed once per Polygons object (and once per worker process, which computes
    the same numbers from the same polygons)."""
    cached = polygons.__dict__.get("_surface_ids")
    if cached is None or len(cached) != len(polygons):
        cached = _components(polygons)
        polygons.__dict__["_surface_ids"] = cached
    return cached


def _components(polygons) -> np.ndarray:
    P = len(polygons)
    if P == 0:
        return np.zeros(0, dtype=np.int64)
    key = _corner_keys(polygons)
    owner = np.repeat(np.arange(P), polygons.count)
    order = np.lexsort(key[::-1])
    sk = key[:, order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = (sk[:, 1:] != sk[:, :-1]).any(axis=0)
    starts = np.flatnonzero(first)
    group = np.empty(len(order), dtype=np.int64)
    group[order] = np.cumsum(first) - 1  # each corner's key, numbered
    members = owner[order]
    label = np.arange(P)
    # Minimum-label propagation over the polygon - corner-key graph, with pointer jumping
    # (label[p] <= p always names a polygon of p's component, so label[label] is one too).
    while True:
        key_min = np.minimum.reduceat(label[members], starts)
        new = np.minimum(label, np.minimum.reduceat(key_min[group], polygons.offsets[:-1]))
        while True:
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, label):
            break
        label = new
    used = np.zeros(P, dtype=bool)
    used[label] = True
    return (np.cumsum(used) - 1)[label]


def _corner_keys(polygons) -> np.ndarray:
    """(7, corners) int64: mesh, material, the corner's coordinates (their bits) and its
    shading normal (rounded), the corners in polygon order."""
    P = len(polygons)
    owner = np.repeat(np.arange(P), polygons.count)
    mesh = polygons.mesh_id if polygons.mesh_id is not None else np.zeros(P, dtype=np.int64)
    smooth = polygons.smooth if polygons.smooth is not None else np.zeros(P, dtype=bool)
    normal = polygons.normal[owner]
    # A flat face's normal is the plane's up to its sign (the vertex order): one sign for both.
    big = np.abs(normal).argmax(axis=1)
    flip = normal[np.arange(len(normal)), big] < 0
    normal = np.where(flip[:, None], -normal, normal)
    if smooth.any():
        normal = np.where(smooth[owner][:, None], _corner_normals(polygons), normal)
    rounded = np.round(normal / NORMAL_STEP).astype(np.int64)
    position = np.ascontiguousarray(polygons.vertices + 0.0).view(np.int64)  # (-0.0 is 0.0)
    head = np.stack([mesh[owner], polygons.material[owner]])
    return np.concatenate([head, position.T, rounded.T])


def _corner_normals(polygons) -> np.ndarray:
    """(corners, 3) the corner normals of every polygon, in polygon order (zeros where a
    bucket has none: flat polygons, whose plane normal is used instead)."""
    out = np.zeros((len(polygons.vertices), 3))
    for bucket in polygons.buckets:
        if bucket.corner_normals is None or not len(bucket.polygons):
            continue
        count = polygons.count[bucket.polygons]
        k = np.arange(bucket.width)
        real = k[None, :] < count[:, None]
        at = polygons.offsets[bucket.polygons][:, None] + k[None, :]
        out[at[real]] = bucket.corner_normals[real]
    return out
