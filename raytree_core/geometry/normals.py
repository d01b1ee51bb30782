"""Shading normals: Blender's corner normals interpolated across each polygon.

The geometry stays the paper's planar polygon (intersection, culling and shadows use its plane);
only the normal the shading models and the children's directions use changes. At a hit point x
in polygon p's plane, the normal is sum_i lambda_i(x) N_i over p's corners, normalised, with
lambda the mean value coordinates of x (Floater 2003; for arbitrary, also concave, polygons
Hormann and Floater 2006):

    s_i = v_i - x (in the plane),  r_i = |s_i|,  A_i = det(s_i, s_i+1),  D_i = s_i . s_i+1
    t_i = tan(alpha_i / 2) = A_i / (r_i r_i+1 + D_i) = (r_i r_i+1 - D_i) / A_i
    w_i = (t_i-1 + t_i) / r_i,  lambda_i = w_i / sum_j w_j

They reproduce linear functions exactly (so a normal field linear over the plane is returned as
it is), are positive inside convex polygons and reduce to barycentric coordinates on triangles.
x on a vertex takes that corner's normal; x on an edge interpolates linearly between its ends.

Polygons are handled bucket by bucket (polygons.py: padded rows of one width), so the work is a
few array operations per bucket, never a loop over hits. A padding vertex repeats the last one:
it makes A = 0 and D = r^2 > 0, so t = 0, and its normal is the last corner's, so padding
changes nothing.
"""

from __future__ import annotations

import numpy as np


def mean_value_coordinates(vertices: np.ndarray, x: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(n, k) mean value coordinates of the points x (n, 3) in the polygons ``vertices``
    (n, k, 3; padded rows allowed) whose planes have the unit normals ``normal`` (n, 3)."""
    u = np.cross(normal, np.where(np.abs(normal[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(normal, u)
    s = vertices - x[:, None, :]
    a, b = np.einsum("nkj,nj->nk", s, u), np.einsum("nkj,nj->nk", s, w)
    a1, b1 = np.roll(a, -1, axis=1), np.roll(b, -1, axis=1)  # s_i+1
    r = np.hypot(a, b)
    r1 = np.roll(r, -1, axis=1)
    A = a * b1 - a1 * b
    D = a * a1 + b * b1
    rr = r * r1
    with np.errstate(divide="ignore", invalid="ignore"):
        # The two forms of tan(alpha / 2), each where it does not cancel.
        t = np.where(D >= 0, A / (rr + D), (rr - D) / A)
        t = np.where((A == 0) & (D >= 0), 0.0, t)
        weight = (np.roll(t, 1, axis=1) + t) / r
        lam = weight / weight.sum(axis=1, keepdims=True)
    return _on_boundary(lam, r, r1, A, D)


def _on_boundary(lam, r, r1, A, D):
    """Points on a vertex (r_i = 0) or an edge (A_i = 0, D_i < 0): the corner's own weight, or
    linear interpolation between the edge's ends (Hormann and Floater's special cases)."""
    at_vertex = r == 0
    on_edge = (A == 0) & (D < 0) & ~at_vertex & ~np.roll(at_vertex, -1, axis=1)
    rows = np.nonzero(on_edge.any(axis=1) & ~at_vertex.any(axis=1))[0]
    if len(rows):
        i = np.argmax(on_edge[rows], axis=1)
        k = lam.shape[1]
        lam[rows] = 0.0
        ri, rj = r[rows, i], r1[rows, i]
        lam[rows, i] = rj / (ri + rj)
        lam[rows, (i + 1) % k] += ri / (ri + rj)
    rows = np.nonzero(at_vertex.any(axis=1))[0]
    if len(rows):
        lam[rows] = 0.0
        lam[rows, np.argmax(at_vertex[rows], axis=1)] = 1.0
    return lam


def interpolated(polygons, poly: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(n, 3) unit normals interpolated from the corner normals of polygons ``poly`` at the
    points ``point`` on their planes, bucket by bucket (zero rows where the sum vanishes)."""
    out = np.zeros((len(poly), 3))
    bucket_of = polygons.bucket_of[poly]
    for b in np.unique(bucket_of):
        bucket = polygons.buckets[b]
        at = np.nonzero(bucket_of == b)[0]
        rows = polygons.slot[poly[at]]
        lam = mean_value_coordinates(bucket.vertices[rows], point[at], polygons.normal[poly[at]])
        out[at] = np.einsum("nk,nkj->nj", lam, bucket.corner_normals[rows])
    length = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, length, out=np.zeros_like(out), where=length > 0)


def shading_normals(polygons, poly, point, direction, facing):
    """The shading normal of each hit: the interpolated one on smooth polygons, flipped to the
    ray's side as the plane's normal ``facing`` was; else ``facing`` itself.

    Where the interpolated normal would put the view or the mirror direction below the
    polygon's plane (the ray arriving from behind the shading normal, or reflected into the
    surface: grazing views of a coarse mesh near its silhouette), the plane's normal is kept, so
    that no reflected ray leaks through the surface.
    """
    smooth = np.nonzero(polygons.smooth[poly])[0]
    if len(smooth) == 0:
        return facing
    n = interpolated(polygons, poly[smooth], point[smooth])
    g = facing[smooth]
    flip = np.einsum("ij,ij->i", polygons.normal[poly[smooth]], g) < 0
    n[flip] = -n[flip]
    d = direction[smooth]
    d_n = np.einsum("ij,ij->i", d, n)
    mirror = d - 2 * d_n[:, None] * n
    valid = (d_n < 0) & (np.einsum("ij,ij->i", mirror, g) > 0)
    out = facing.copy()
    out[smooth[valid]] = n[valid]
    return out


def light_cosine(scene, hits, L: np.ndarray) -> np.ndarray:
    """N.L of each hit for unit directions L to a light, with N the shading normal; 0 where the
    light is behind the polygon's plane on the side seen, so that a smooth normal never lets a
    light through the surface (Cycles tests the geometric normal so too: bsdf_eval)."""
    cos = np.einsum("ij,ij->i", hits.normal, L)
    if not scene.smooth:
        return cos  # the shading normal is the plane's: the same test
    seen = np.einsum("ij,ij->i", hits.geometric, hits.view) > 0
    geo = np.einsum("ij,ij->i", hits.geometric, L)
    return np.where(np.where(seen, geo, -geo) > 0, cos, 0.0)
