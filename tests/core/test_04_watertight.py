"""Containment on shared edges and vertices: no ray falls between polygons, none hits two."""

import numpy as np

from raytree_core.accel.brute_force import candidate_hits
from raytree_core.accel.culling import CullingCounters
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays


def grid_mesh(n=6, size=1.0):
    """An n x n grid of quads in z = 0, sharing vertices (one mesh, as Blender stores it)."""
    xs = np.linspace(-size, size, n + 1)
    verts = np.array([(x, y, 0.0) for y in xs for x in xs])
    faces = [
        [j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
        for j in range(n)
        for i in range(n)
    ]
    return verts, faces


def fan_mesh(k=7):
    """k triangles around a centre vertex, and an n-gon closing the ring outside."""
    ring = [(np.cos(a), np.sin(a), 0.0) for a in np.linspace(0, 2 * np.pi, k + 1)[:-1]]
    verts = np.array([(0.0, 0.0, 0.0), *ring])
    faces = [[0, 1 + i, 1 + (i + 1) % k] for i in range(k)]
    return verts, faces


def hits_per_ray(verts, faces, origins, directions):
    polys = Polygons.from_meshes([verts], [faces], [[0] * len(faces)])
    rays = Rays.make(origins, directions)
    count = np.zeros(len(origins), dtype=int)
    for ri, _pi, _t, _e in candidate_hits(rays, polys, CullingCounters()):
        np.add.at(count, ri, 1)
    return count


def aimed_at(points, origins):
    d = points - origins
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_01_rays_through_grid_vertices_and_edges_hit_exactly_once(rng):
    verts, faces = grid_mesh()
    inner = verts[(np.abs(verts[:, 0]) < 1) & (np.abs(verts[:, 1]) < 1)]  # shared vertices
    # midpoints of shared edges, and points along them
    edges = []
    for a, b in [(0, 1), (1, 2), (2, 3), (3, 0)]:
        for f in faces:
            p, q = verts[f[a]], verts[f[b]]
            edges.append(p + rng.uniform(0, 1) * (q - p))
    edges = np.array(edges)
    edges = edges[(np.abs(edges[:, 0]) < 1 - 1e-9) & (np.abs(edges[:, 1]) < 1 - 1e-9)]
    targets = np.concatenate([inner, edges])
    for _ in range(3):
        origins = targets + rng.normal(size=targets.shape) * [2, 2, 0] + [0, 0, 3]
        origins[:, 2] = rng.choice([-3.0, 3.0], len(origins))  # from both sides
        count = hits_per_ray(verts, faces, origins, aimed_at(targets, origins))
        np.testing.assert_array_equal(count, 1)


def test_02_rays_at_the_centre_of_a_fan_hit_exactly_once(rng):
    verts, faces = fan_mesh()
    targets = np.zeros((200, 3))
    origins = rng.normal(size=(200, 3)) * [1, 1, 0] + [0, 0, 2]
    count = hits_per_ray(verts, faces, origins, aimed_at(targets, origins))
    np.testing.assert_array_equal(count, 1)


def test_03_tilted_grid_seen_from_far(rng):
    # The same grid rotated and moved: rounding no longer lines up with the axes.
    verts, faces = grid_mesh(8)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    verts = verts @ q.T + [3.0, -2.0, 7.0]
    shared = verts[np.array([(n % 9 not in (0, 8)) and (n // 9 not in (0, 8)) for n in range(81)])]
    origins = shared + (q @ [0, 0, 1.0]) * 20 + rng.normal(size=shared.shape)
    count = hits_per_ray(verts, faces, origins, aimed_at(shared, origins))
    np.testing.assert_array_equal(count, 1)
