"""Algorithms C and D: the octree search finds what the brute force finds.

The brute force (the paper's search, every ray against every polygon) is the reference: its
answers follow from the definition. The octree must return the same polygon for every ray, the
same transmittance for every shadow segment, and so the same images as A and B.
"""

import glob
import json
import os

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core import load_scene, render
from raytree_core.accel import make_search
from raytree_core.accel.brute_force import BruteForce
from raytree_core.accel.culling import CullingCounters
from raytree_core.accel.octree import MIN_POLYGONS, Octree, polygon_boxes
from raytree_core.accel.search import Search
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SAMPLES = sorted(glob.glob(os.path.join(ROOT, "blend_samples", "*.json")))


def small(path, width=64, height=48):
    with open(path, encoding="utf-8") as fh:
        data = json.load(fh)
    data["camera"]["width"], data["camera"]["height"] = width, height
    return data


def test_01_there_are_bundled_scenes():
    assert len(SAMPLES) >= 5


@pytest.mark.parametrize("path", SAMPLES, ids=os.path.basename)
def test_02_c_and_d_give_a_and_b_images_on_every_bundled_scene(path):
    spec = small(path)
    a = render(spec, "A")
    c = render(spec, "C", octree_min_polygons=0)  # the tree even for a few polygons
    assert c.stats["search"] == "octree"
    np.testing.assert_array_equal(c.polygon_ids, a.polygon_ids)
    np.testing.assert_allclose(c.image, a.image, rtol=1e-5, atol=1e-6)
    # the same trees: every reflected, transmitted and shadow ray is spawned alike
    assert c.stats["rays"] == a.stats["rays"]
    b = render(spec, "B", mesh=4)
    d = render(spec, "D", mesh=4, octree_min_polygons=0)
    np.testing.assert_array_equal(d.polygon_ids, b.polygon_ids)
    np.testing.assert_allclose(d.image, b.image, rtol=1e-5, atol=1e-6)
    assert d.stats["rays"] == b.stats["rays"]


def soup(n, seed, flat=False):
    """n random triangles and quads of mixed sizes in a 10-unit cube (or all in the plane z = 0),
    with a few exact duplicates (coplanar ties) and polygons on the cells' planes x = 0, y = 0."""
    rng = np.random.default_rng(seed)
    meshes = []
    for i in range(n):
        c = rng.uniform(-5, 5, 3)
        size = rng.choice([0.05, 0.3, 2.0])
        k = 3 if i % 2 else 4
        if flat:
            c[2] = 0.0
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
            v = c + size * np.stack([np.cos(ang), np.sin(ang), np.zeros(k)], 1)
        else:
            u, w = np.linalg.qr(rng.normal(size=(3, 3)))[0][:, :2].T
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
            v = c + size * (np.cos(ang)[:, None] * u + np.sin(ang)[:, None] * w)
        meshes.append(v)
    if not flat:
        meshes.append(np.array([[0, -3, -3], [0, 3, -3], [0, 3, 3], [0, -3, 3]], float))
        meshes.append(np.array([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], float))
    meshes += [meshes[3].copy(), meshes[7].copy()]  # duplicates: hits tie, lowest index wins
    faces = [[list(range(len(m)))] for m in meshes]
    return Polygons.from_meshes(meshes, faces, [[0] for _ in meshes])


def random_rays(polys, n, seed, segments=False, planes=(0.0, 0.0, 0.0)):
    """Random rays through the scene's box. Half of them run along an axis inside the plane
    x = planes[0] (a quarter) or y = planes[1] (a quarter); pass the root cell's middle, where
    the cells meet: zero direction components, and rays lying in a cell's face."""
    rng = np.random.default_rng(seed)
    lo, hi = polys.vertices.min(0) - 1, polys.vertices.max(0) + 1
    o = rng.uniform(lo, hi, (n, 3))
    d = rng.normal(size=(n, 3))
    q = n // 4
    axis = rng.integers(1, 3, q)  # along y or z ...
    d[:q] = 0.0
    d[np.arange(q), axis] = rng.choice([-1.0, 1.0], q)
    o[:q, 0] = planes[0]  # ... in the plane x = planes[0]
    axis = rng.choice([0, 2], q)  # along x or z in the plane y = planes[1]
    d[q : 2 * q] = 0.0
    d[q + np.arange(q), axis] = rng.choice([-1.0, 1.0], q)
    o[q : 2 * q, 1] = planes[1]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    tmax = rng.uniform(0.5, 15, n) if segments else None
    return Rays.make(o, d, tmax=tmax)


def surface_rays(polys, n, seed):
    """Rays leaving points on the polygons (as reflected and shadow rays do), skipping their own
    polygon."""
    rng = np.random.default_rng(seed)
    p = rng.integers(0, len(polys), n)
    o = polys.centroid[p]
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return Rays.make(o, d, skip=p)


CASES = [("soup", False), ("flat soup", True)]


@pytest.mark.parametrize("name,flat", CASES)
def test_03_nearest_hit_is_the_brute_force_one_for_random_rays(name, flat):
    polys = soup(300, seed=3, flat=flat)
    tree = Octree(polys)
    brute = BruteForce(polys)
    batches = [random_rays(polys, 4000, 1, planes=tree.mid[0])]
    if not flat:  # from a flat scene's surface no ray meets another (coplanar) polygon
        batches.append(surface_rays(polys, 2000, 2))
    for rays in batches:
        bp, bt = brute.intersect(rays, CullingCounters())
        counters = CullingCounters()
        op, ot = tree.intersect(rays, counters)
        np.testing.assert_array_equal(op, bp)
        hit = bp >= 0
        assert hit.sum() > len(rays) // 20  # the rays do hit things
        np.testing.assert_allclose(ot[hit], bt[hit], rtol=1e-12)
        assert np.isinf(ot[~hit]).all()


def test_04_coplanar_duplicates_tie_to_the_lowest_index_as_in_the_brute_force():
    polys = soup(40, seed=5)
    dup = len(polys) - 2  # a copy of polygon 3
    target = polys.centroid[3]
    d = np.array([[0.3, -0.2, 1.0], [-0.1, 0.4, -1.0]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = Rays.make(target - 20 * d, d)
    hp, _ = Octree(polys).intersect(rays, CullingCounters())
    bp, _ = BruteForce(polys).intersect(rays, CullingCounters())
    np.testing.assert_array_equal(hp, bp)
    assert dup not in set(hp.tolist())


@pytest.mark.parametrize("name,flat", CASES)
def test_05_transmittance_is_the_product_over_every_crossed_polygon(name, flat):
    polys = soup(300, seed=7, flat=flat)
    tree = Octree(polys)
    brute = BruteForce(polys)
    rays = random_rays(polys, 4000, 4, segments=True, planes=tree.mid[0])
    rng = np.random.default_rng(8)
    kt = rng.choice([0.5, 0.8], len(polys))  # nothing opaque: every polygon on a segment counts
    cb, co = CullingCounters(), CullingCounters()
    sb = brute.transmittance(rays, kt, cb)
    so = tree.transmittance(rays, kt, co)
    np.testing.assert_allclose(so, sb, rtol=1e-12)
    assert (sb < 1).sum() > 100
    # each crossed polygon found once per segment, even when it lies in several cells
    assert co.passed == cb.passed
    assert co.tested < cb.tested
    # opaque polygons: any hit blocks the light (S = 0), as in the brute force
    kt0 = np.where(rng.random(len(polys)) < 0.5, 0.0, 0.5)
    np.testing.assert_array_equal(
        tree.transmittance(rays, kt0, CullingCounters()) == 0,
        brute.transmittance(rays, kt0, CullingCounters()) == 0,
    )


def test_06_every_polygon_is_in_leaves_that_hold_its_box():
    polys = soup(500, seed=9)
    tree = Octree(polys, leaf_size=4)
    assert tree.depth >= 2
    leaves = np.nonzero((tree.first_child < 0) & (tree.leaf_count > 0))[0]
    owner = np.repeat(leaves, tree.leaf_count[leaves])
    members = np.concatenate(
        [
            tree.leaf_polys[s : s + c]
            for s, c in zip(tree.leaf_start[leaves], tree.leaf_count[leaves], strict=True)
        ]
    )
    assert set(members.tolist()) == set(range(len(polys)))
    plo, phi = polygon_boxes(polys)
    # a polygon is only where its box meets the cell (closed boxes)
    assert (plo[members] <= tree.hi[owner]).all() and (phi[members] >= tree.lo[owner]).all()


def test_07_a_few_polygons_build_no_tree():
    wall = quad("wall", [(-5, 5, -5), (5, 5, -5), (5, 5, 5), (-5, 5, 5)])
    spec = scene([wall], [material()], [point_light((0, 0, 3))], width=16, height=12)
    s = render(spec, "C").stats
    assert s["search"] == "brute force" and "octree" not in s
    assert isinstance(make_search(load_scene(spec).polygons), BruteForce)
    assert render(spec, "A").stats["search"] == "brute force"
    big = soup(MIN_POLYGONS, seed=1)
    assert isinstance(make_search(big), Octree)


def test_08_the_octree_tests_fewer_pairs_than_the_brute_force():
    polys = soup(600, seed=11)
    rays = random_rays(polys, 2000, 12)
    cb, co = CullingCounters(), CullingCounters()
    BruteForce(polys).intersect(rays, cb)
    Octree(polys).intersect(rays, co)
    # the brute force tests every pair; the tree a small part of them (here < 10 %)
    assert cb.tested == len(rays) * len(polys)
    assert co.tested < cb.tested / 10
    # the counters add up as the paper's chain of tests
    rejected = co.rejected_a + co.rejected_b + co.rejected_c + co.rejected_d
    assert rejected + co.passed == co.tested


def test_09_both_searches_are_the_one_search_and_skip_the_polygon_a_ray_leaves():
    polys = soup(300, seed=5)
    n = len(polys)
    # every ray leaves the centre of its polygon along the normal, as a reflected ray does
    rays = Rays.make(polys.centroid, polys.normal, skip=np.arange(n))
    for search in (BruteForce(polys), Octree(polys)):
        assert isinstance(search, Search)
        c = CullingCounters()
        hit, t = search.intersect(rays, c)
        assert (hit != np.arange(n)).all()
        assert (t[hit >= 0] > 0).all()
        assert c.rejected_a + c.rejected_b + c.rejected_c + c.rejected_d + c.passed == c.tested
        if isinstance(search, BruteForce):
            # every pair but a ray and the polygon it leaves: that one is not even tested
            assert c.tested == n * n - n


def test_10_rays_in_the_planes_of_polygon_boxes_find_what_the_brute_force_finds():
    # The octree tests a polygon only if the ray meets its (padded) box, and enters a node only
    # if the ray meets the box of the polygons below it. Rays lying in the plane of a box's
    # side (a zero direction component, the origin's coordinate on that side or on a vertex of
    # the polygon) are where a slab test without its slack would drop a polygon it meets.
    polys = soup(300, seed=21)
    plo, phi = polygon_boxes(polys)
    rng = np.random.default_rng(22)
    n = 3000
    p = rng.integers(0, len(polys), n)
    rays = random_rays(polys, n, 23, segments=True)
    o = rays.origin.copy()
    axis = rng.integers(0, 3, n)
    # on the box's low or high side, or on a vertex's coordinate
    vertex = polys.vertices[polys.offsets[p]]
    side = rng.integers(0, 3, n)
    o[np.arange(n), axis] = np.choose(
        side, [plo[p, axis], phi[p, axis], vertex[np.arange(n), axis]]
    )
    # aimed at the polygon's centre within that plane, so that many of them meet it
    aim = polys.centroid[p].copy()
    aim[np.arange(n), axis] = o[np.arange(n), axis]
    d = aim - o
    there = np.nonzero(np.linalg.norm(d, axis=1) < 1e-9)[0]  # at the centre already
    d[there, (axis[there] + 1) % 3] = 1.0
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = Rays.make(o, d, tmax=rays.tmax)
    tree, brute = Octree(polys), BruteForce(polys)
    bp, bt = brute.intersect(rays, CullingCounters())
    op, ot = tree.intersect(rays, CullingCounters())
    np.testing.assert_array_equal(op, bp)
    np.testing.assert_array_equal(ot, bt)
    assert (bp >= 0).sum() > n // 4
    kt = np.full(len(polys), 0.5)
    cb, co = CullingCounters(), CullingCounters()
    sb = brute.transmittance(rays, kt, cb)
    so = tree.transmittance(rays, kt, co)
    np.testing.assert_allclose(so, sb, rtol=1e-12)
    assert co.passed == cb.passed  # every polygon on every segment found, once


def test_11_a_split_gives_each_box_the_octants_it_reaches_in_order():
    """The root cell [0, 2]^3 (middle 1) split once; octant o takes the upper half of axis k
    where bit k of o is set. Box 0 lies in the lower half of every axis: octant 0. Box 1 spans
    the middle of x only: octants 0 and 1. Box 2 spans it on every axis: all eight. Box 3 is
    in the upper half of x and y and the lower half of z: octant 1 + 2 = 3. The pairs come box
    by box, octants ascending."""
    from raytree_core.accel.octree import _Builder

    lo = np.array([[0.2, 0.2, 0.2], [0.5, 0.2, 0.2], [0.5, 0.5, 0.5], [1.2, 1.2, 0.2]])
    hi = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [1.5, 1.5, 1.5], [1.8, 1.8, 0.5]])
    build = _Builder(lo, hi, leaf_size=1, max_depth=4, split_growth=100.0)
    split = np.array([True])
    child, poly = build._split_level(
        np.zeros((1, 3)),
        np.full((1, 3), 2.0),
        np.zeros(4, np.int64),
        np.arange(4),
        np.array([4]),
        split,
    )
    assert split[0]
    expected = [(0, 0), (0, 1), (1, 1)] + [(o, 2) for o in range(8)] + [(3, 3)]
    assert list(zip(child.tolist(), poly.tolist(), strict=True)) == expected


def test_12_a_pickled_octree_answers_alike_and_sends_its_cell_planes_once():
    # A worker process gets the octree through a pipe. Its cells' sides and middles (lo, mid,
    # hi) are views of one array, planes: the pickle carries planes only, and the unpickled
    # octree makes the views again, so that it holds them once and answers bit for bit alike.
    import pickle

    polys = soup(300, seed=31)
    tree = Octree(polys)
    state = tree.__getstate__()
    assert "planes" in state and not {"lo", "mid", "hi"} & set(state)
    copy = pickle.loads(pickle.dumps(tree))
    for name in ("lo", "mid", "hi"):
        np.testing.assert_array_equal(getattr(copy, name), getattr(tree, name))
        assert np.shares_memory(getattr(copy, name), copy.planes)
    rays = random_rays(polys, 2000, 32, segments=True)
    np.testing.assert_array_equal(
        np.stack(copy.intersect(rays, CullingCounters())),
        np.stack(tree.intersect(rays, CullingCounters())),
    )
