"""Shared edges and vertices: meshes of triangles and n-gons with rays aimed exactly at their
edges and vertices; no ray falls through, none counts two hits (docs/stability.md).

Counting uses the shadow query: with kt = 1/2 on every face, a segment that crosses k faces
lets 2^-k through, so a ray from inside a closed surface must give exactly 1/2 (one crossing),
a ray through it from outside exactly 1/4.
"""

import math

import numpy as np
import pytest
from stabkit import ALGORITHMS, material, mesh, render, scene

from raytree_core.accel.brute_force import BruteForce
from raytree_core.accel.culling import CullingCounters
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays


def icosphere(levels=2):
    """A subdivided icosahedron on the unit sphere: triangles sharing vertices."""
    g = (1 + 5**0.5) / 2
    v = [(-1, g, 0), (1, g, 0), (-1, -g, 0), (1, -g, 0), (0, -1, g), (0, 1, g)]
    v += [(0, -1, -g), (0, 1, -g), (g, 0, -1), (g, 0, 1), (-g, 0, -1), (-g, 0, 1)]
    verts = [np.array(p, float) / np.linalg.norm(p) for p in v]
    faces = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4]]
    faces += [[11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8]]
    faces += [[3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    for _ in range(levels):
        mid = {}

        def middle(a, b, mid=mid):
            key = (min(a, b), max(a, b))
            if key not in mid:
                m = verts[a] + verts[b]
                verts.append(m / np.linalg.norm(m))
                mid[key] = len(verts) - 1
            return mid[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = middle(a, b), middle(b, c), middle(c, a)
            new += [[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]
        faces = new
    return np.array(verts), faces


def uv_sphere(rings=8, segments=12):
    """Quads between latitude rings and two n-gon caps (12 vertices each)."""
    verts = []
    for i in range(1, rings):
        phi = math.pi * i / rings
        for j in range(segments):
            th = 2 * math.pi * j / segments
            verts.append(
                (math.sin(phi) * math.cos(th), math.sin(phi) * math.sin(th), math.cos(phi))
            )
    faces = [list(range(segments))[::-1]]  # top cap, outward normal
    for i in range(rings - 2):
        for j in range(segments):
            a, b = i * segments + j, i * segments + (j + 1) % segments
            faces.append([a, a + segments, b + segments, b])
    last = (rings - 2) * segments
    faces.append([last + j for j in range(segments)])  # bottom cap
    return np.array(verts), faces


def closed(builder):
    return pytest.param(builder, id=builder.__name__)


def crossings(verts, faces, origins, directions, tmax):
    polys = Polygons.from_meshes([verts], [faces], [[0] * len(faces)])
    assert polys.n_degenerate == 0
    rays = Rays.make(origins, directions, tmax=np.full(len(directions), tmax))
    S = BruteForce(polys).transmittance(rays, np.full(len(faces), 0.5), CullingCounters())
    return -np.log2(S)


def edge_and_vertex_targets(verts, faces):
    """Every vertex, every edge's midpoint and points a third of the way along it."""
    targets = [verts]
    for f in faces:
        for k in range(len(f)):
            a, b = verts[f[k]], verts[f[(k + 1) % len(f)]]
            targets.append(np.array([(a + b) / 2, (2 * a + b) / 3, (a + 2 * b) / 3]))
    return np.unique(np.concatenate(targets), axis=0)


@pytest.mark.parametrize("builder", [closed(icosphere), closed(uv_sphere)])
def test_01_from_inside_every_ray_through_an_edge_or_vertex_crosses_once(builder):
    verts, faces = builder()
    targets = edge_and_vertex_targets(verts, faces)
    for origin in ((0, 0, 0), (0.1, -0.2, 0.05)):
        d = targets - np.asarray(origin)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        np.testing.assert_array_equal(crossings(verts, faces, origin, d, 10.0), 1)


@pytest.mark.parametrize("builder", [closed(icosphere), closed(uv_sphere)])
def test_02_from_outside_through_a_vertex_and_the_centre_crosses_twice(builder):
    verts, faces = builder()
    # From 3v through v, the centre, and out at the far side: exactly two crossings.
    targets = edge_and_vertex_targets(verts, faces)
    origins = 3 * targets
    d = -targets / np.linalg.norm(targets, axis=1, keepdims=True)
    np.testing.assert_array_equal(crossings(verts, faces, origins, d, 10.0), 2)


def tiled(n, size, kind):
    """A grid in z = 0 of quads, of triangles (each quad cut along a diagonal), or of fans
    (each quad's 4 triangles around its centre)."""
    xs = np.linspace(-size, size, n + 1)
    verts = [(x, y, 0.0) for y in xs for x in xs]
    k, faces = n + 1, []
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * k + i, j * k + i + 1, (j + 1) * k + i + 1, (j + 1) * k + i
            if kind == "quads":
                faces.append([a, b, c, d])
            elif kind == "triangles":
                faces += [[a, b, c], [a, c, d]]
            else:
                verts.append(((xs[i] + xs[i + 1]) / 2, (xs[j] + xs[j + 1]) / 2, 0.0))
                m = len(verts) - 1
                faces += [[a, b, m], [b, c, m], [c, d, m], [d, a, m]]
    return verts, faces


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("kind", ["quads", "triangles", "fans"])
def test_03_pixel_rays_through_every_vertex_of_a_tiled_floor(algorithm, kind):
    # Seen from straight above at height 12 with fov 90 and a 24 x 24 image, pixel centres
    # fall on x, y = j + 1/2 - 12 (up to tan(45 deg) rounding to 1 - 1e-16): on the vertices
    # of a grid of step 1/2, and on the centre vertex of every fan of a grid of step 1.
    verts, faces = tiled(48 if kind != "fans" else 24, 12.0, kind)
    sc = scene(
        [mesh(verts, faces)],
        [material(ka=1.0, color=(0.5, 0.5, 0.5))],
        eye=(0, 0, 12),
        look_at=(0, 0, 0),
        up=(0, 1, 0),
        fov=90.0,
        width=24,
        height=24,
    )
    r = render(sc, algorithm)
    assert (r.polygon_ids >= 0).all()  # no pixel falls through
    np.testing.assert_array_equal(r.image, np.float32(0.5))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("builder", [closed(icosphere), closed(uv_sphere)])
def test_04_eye_at_the_centre_of_a_closed_mesh_sees_it_at_every_pixel(algorithm, builder):
    # Every pixel ray leaves the closed surface through exactly one face; with an odd image
    # the central pixel's ray runs through the vertex looked at, and many faces cross the
    # plane of the eye (the ray-space path of containment).
    verts, faces = builder()
    sc = scene(
        [mesh(verts, faces)],
        [material(ka=1.0, color=(0.5, 0.5, 0.5))],
        eye=(0, 0, 0),
        look_at=verts[5],
        up=(0.3, 0.2, 1.0),
        fov=120.0,
        width=25,
        height=19,
    )
    r = render(sc, algorithm)
    assert (r.polygon_ids >= 0).all()
    np.testing.assert_array_equal(r.image, np.float32(0.5))
