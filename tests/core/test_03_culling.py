"""The culling tests a to d are conservative: checked against a brute-force search that knows
nothing of them (plane hit, then point in polygon in the polygon's own plane)."""

import numpy as np
from scenekit import material, scene

from raytree_core import load_scene
from raytree_core.accel.brute_force import candidate_hits, intersect
from raytree_core.accel.culling import CullingCounters
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays


def random_polygon(rng, centre, size):
    """A convex polygon (random points on an ellipse) in a random plane."""
    k = int(rng.integers(3, 10))
    angles = np.sort(rng.uniform(0, 2 * np.pi, k))
    a, b = size, size * rng.uniform(0.05, 1.0)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    e1 = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return centre + np.outer(a * np.cos(angles), e1) + np.outer(b * np.sin(angles), e2)


def brute_force(origin, direction, poly_vertices, margin=1e-7):
    """True hit (t > 0 and inside by a clear margin), decided in the polygon's own plane.
    Returns (hit, t) and False where the answer is too close to call."""
    v = poly_vertices
    c = v.mean(axis=0)
    n = np.cross(v[1] - v[0], v[2] - v[0])
    n /= np.linalg.norm(n)
    denom = n @ direction
    if abs(denom) < 1e-12:
        return False, None
    t = n @ (c - origin) / denom
    if t <= 1e-9:
        return False, None
    p = origin + t * direction
    e1 = v[1] - v[0]
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    q = np.stack([(v - p) @ e1, (v - p) @ e2], axis=1)
    # convex polygon: inside iff on the same side of every edge, with a margin
    q2 = np.roll(q, -1, axis=0)
    cross = q[:, 0] * q2[:, 1] - q[:, 1] * q2[:, 0]
    scale = np.linalg.norm(q2 - q, axis=1) * np.linalg.norm(q, axis=1).max()
    inside = np.all(cross > margin * scale) or np.all(cross < -margin * scale)
    return inside, t


def make_polys(faces):
    verts = [np.asarray(f, float) for f in faces]
    return Polygons.from_meshes(verts, [[list(range(len(f)))] for f in verts], [[0]] * len(verts))


def check_conservative(rng, faces, origins, directions):
    polys = make_polys(faces)
    rays = Rays.make(origins, directions)
    counters = CullingCounters()
    kept = set()
    for ri, pi, _t, _e in candidate_hits(rays, polys, counters):
        kept.update(zip(ri.tolist(), pi.tolist(), strict=True))
    true_hits = 0
    for r in range(len(origins)):
        for p in range(len(faces)):
            hit, _ = brute_force(origins[r], directions[r], np.asarray(faces[p], float))
            if hit:
                true_hits += 1
                assert (r, p) in kept, f"ray {r} hits polygon {p} but a culling test dropped it"
    # every rejection is accounted for by exactly one of the four tests
    c = counters
    assert c.tested == c.rejected_a + c.rejected_b + c.rejected_c + c.rejected_d + c.passed
    return true_hits, c


def test_01_culling_never_drops_a_true_hit(rng):
    faces = [
        random_polygon(rng, rng.normal(size=3) * 5, 10 ** rng.uniform(-1, 0.7)) for _ in range(60)
    ]
    origins = rng.normal(size=(300, 3)) * 6
    targets = np.array([faces[i].mean(axis=0) for i in rng.integers(0, 60, 300)])
    d = targets + rng.normal(size=(300, 3)) * 0.5 - origins
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    true_hits, c = check_conservative(rng, faces, origins, d)
    assert true_hits > 100  # the case really exercises hits
    assert c.rejected_b > 0 and c.rejected_c > 0 and c.rejected_d > 0


def test_02_large_polygon_whose_centre_is_behind_the_ray(rng):
    # The paper's test b evaluates only the sphere's centre: a square of half-size 100 whose
    # centre is 50 units behind the ray's origin is still hit, in front of it.
    big = np.array([(-100, -100, 0), (100, -100, 0), (100, 100, 0), (-100, 100, 0)], float)
    origins = np.array([50.0, 0.0, 0.5]) + rng.normal(size=(50, 3)) * [1, 1, 0.01]
    d = np.array([1.0, 0.0, -0.1]) + rng.normal(size=(50, 3)) * 0.02
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    assert (((big.mean(axis=0) - origins) * d).sum(axis=1) < 0).all()  # centre behind
    true_hits, _ = check_conservative(rng, [big], origins, d)
    assert true_hits == 50


def test_03_nearest_hit_is_the_brute_force_nearest(rng):
    faces = [random_polygon(rng, rng.normal(size=3) * 3, 1.5) for _ in range(40)]
    origins = rng.normal(size=(200, 3)) * 5
    d = rng.normal(size=(200, 3)) - origins * 0.2
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    polys = make_polys(faces)
    hp, ht = intersect(Rays.make(origins, d), polys, CullingCounters())
    checked = 0
    for r in range(200):
        hits = [(brute_force(origins[r], d[r], f)) for f in faces]
        ts = [t for h, t in hits if h]
        if ts:
            checked += 1
            assert hp[r] >= 0
            assert abs(ht[r] - min(ts)) <= 1e-9 * max(1.0, min(ts))
    assert checked > 20


def test_04_shadow_segment_stops_at_the_light():
    # A polygon beyond the light is not between the point and the light.
    s = load_scene(
        scene(
            [
                {
                    "name": "q",
                    "vertices": [[-1, -1, 5], [1, -1, 5], [1, 1, 5], [-1, 1, 5]],
                    "faces": [[0, 1, 2, 3]],
                    "material": 0,
                }
            ],
            [material()],
        )
    )
    from raytree_core.accel.brute_force import transmittance

    rays = Rays.make(np.zeros((2, 3)), np.array([[0, 0, 1.0], [0, 0, 1.0]]), tmax=[4.0, 6.0])
    S = transmittance(rays, s.polygons, np.zeros(1), CullingCounters())
    np.testing.assert_array_equal(S, [1.0, 0.0])


def test_05_culling_never_drops_a_true_hit_on_a_dense_mesh(rng):
    # Small, thin triangles of a scanned-like mesh, near the origin and 10^4 away from it (the
    # block form of test c cancels there), hit by rays from around them.
    from raytree_core.analysis.scenes import scan_mesh

    verts, faces = scan_mesh(3000)
    pick = faces[rng.choice(len(faces), 60, replace=False)]
    for offset in (0.0, 1e4):
        tris = [verts[f] + offset for f in pick]
        origins = np.array([0.0, 0.0, 1.5]) + offset + rng.normal(size=(120, 3)) * 3
        targets = np.array([tris[i].mean(axis=0) for i in rng.integers(0, len(tris), 120)])
        d = targets + rng.normal(size=(120, 3)) * 0.01 - origins
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        true_hits, c = check_conservative(rng, tris, origins, d)
        assert true_hits > 30
        assert c.rejected_c > 0
