"""Dense meshes (thousands of small triangles, long thin faces, many polygons per cell): the
scanned-like meshes the benchmark renders, the octree's answers on them, the block form of
test c, and the brute force (A) and the octree (C) giving the same image."""

import numpy as np
import pytest

from raytree_core import load_scene, render
from raytree_core.accel import culling
from raytree_core.accel.brute_force import BruteForce
from raytree_core.accel.culling import AllPairs, CullingCounters, cull, error_magnitude
from raytree_core.accel.octree import Octree
from raytree_core.analysis.scenes import cornell_box, scan_mesh, scanned_scene
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.rays import Rays

CENTRE = np.array([0.0, 0.0, 1.5])  # scan_mesh's figure is star-shaped around this point


def scan_polygons(n, offset=0.0):
    verts, faces = scan_mesh(n)
    return Polygons.from_meshes([verts + offset], [faces.tolist()], [[0] * len(faces)])


def unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def test_01_scan_mesh_has_the_size_asked_and_long_thin_faces():
    verts, faces = scan_mesh(70000)
    assert len(faces) == 69312
    assert len(scan_mesh(1_000_000)[1]) == 1_002_252
    assert faces.min() == 0 and faces.max() == len(verts) - 1
    tri = verts[faces]
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2)
    assert (edges.max(axis=1) / edges.min(axis=1)).max() > 2.5  # stretched: thin faces


@pytest.mark.parametrize("search", [BruteForce, Octree])
def test_02_the_scan_is_closed_every_ray_from_inside_crosses_it_once(search):
    # Each cube face's grid has its own vertices: along the seams, neighbouring patches must
    # meet exactly (same numbers), or rays from inside would escape or cross twice.
    polys = scan_polygons(3000)
    rng = np.random.default_rng(5)
    d = unit(rng.normal(size=(3000, 3)))
    rays = Rays.make(np.repeat(CENTRE[None], len(d), 0), d, tmax=np.full(len(d), 10.0))
    S = search(polys).transmittance(rays, np.full(len(polys), 0.5), CullingCounters())
    np.testing.assert_array_equal(S, 0.5)


def dense_rays(polys, n, seed):
    """Rays leaving the surface (reflected and shadow rays) and rays from around the figure
    aimed at it, grazing it or crossing many cells."""
    rng = np.random.default_rng(seed)
    p = rng.integers(0, len(polys), n)
    surf = Rays.make(polys.centroid[p], unit(rng.normal(size=(n, 3))), skip=p)
    o = polys.centroid.mean(axis=0) + unit(rng.normal(size=(n, 3))) * 4
    aim = polys.centroid[rng.integers(0, len(polys), n)] + rng.normal(size=(n, 3)) * 0.05
    return surf, Rays.make(o, unit(aim - o))


@pytest.mark.parametrize("split_growth", [np.inf, None])
def test_03_the_octree_gives_the_brute_force_answers_on_a_dense_mesh(split_growth):
    # Two trees: split as long as it separates polygons (deep: cells smaller than the
    # triangles, each in many cells), and the default, which stops where cells get no
    # larger than their polygons.
    polys = scan_polygons(4000)
    kw = {} if split_growth is None else {"split_growth": split_growth}
    tree, brute = Octree(polys, **kw), BruteForce(polys)
    assert tree.info()["depth"] >= (6 if split_growth else 5)
    kt = np.where(np.arange(len(polys)) % 3 == 0, 0.0, 0.7)
    for rays in dense_rays(polys, 1500, 1):
        bp, bt = brute.intersect(rays, CullingCounters())
        op, ot = tree.intersect(rays, CullingCounters())
        np.testing.assert_array_equal(op, bp)
        np.testing.assert_array_equal(ot, bt)  # the same arithmetic for t: the same bits
        assert (bp >= 0).sum() > len(rays) // 4
        seg = Rays.make(rays.origin, rays.direction, skip=rays.skip, tmax=np.full(len(rays), 2.0))
        np.testing.assert_array_equal(
            tree.transmittance(seg, kt, CullingCounters()),
            brute.transmittance(seg, kt, CullingCounters()),
        )


@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_04_block_test_c_drops_only_pairs_test_c_drops(offset, monkeypatch):
    # Test c from block products (|C|^2 - 2 C.O + |O|^2) cancels badly for a mesh far from
    # the origin; its error bound must keep every pair the per-pair test c keeps. The same
    # candidates and the same counters with it and without it.
    polys = scan_polygons(2000, offset)
    mag = error_magnitude(polys)
    for rays in dense_rays(polys, 600, 2):
        with_block = CullingCounters()
        got = cull(rays, polys, AllPairs(rays, polys), with_block, mag)
        monkeypatch.setattr(AllPairs, "sphere_prefilter", lambda self, r, p, keep: keep)
        without = CullingCounters()
        want = cull(rays, polys, AllPairs(rays, polys), without, mag)
        monkeypatch.undo()
        for g, w in zip(got, want, strict=True):
            np.testing.assert_array_equal(g, w)
        assert with_block == without and without.rejected_c > 0


def test_05_block_test_c_keeps_pairs_on_its_bound():
    # Pairs whose line passes exactly at the sphere's radius (the boundary of test c) are kept.
    polys = scan_polygons(300)
    c, r = polys.center[:50], polys.radius[:50]
    side = unit(np.cross(unit(c - CENTRE), [0.3, 0.2, 1.0]))
    o = c + side * r[:, None] - 3 * unit(c - CENTRE)
    d = unit(c + side * r[:, None] - o)
    rays = Rays.make(o, d)
    pairs = AllPairs(rays, polys)
    keep = np.ones(pairs.nd.shape, dtype=bool)
    kept = pairs.sphere_prefilter(rays, polys, keep)
    assert kept[np.arange(50), np.arange(50)].all()
    assert culling.EPS > 0


def test_06_a_and_c_give_the_same_image_on_a_scanned_mesh():
    # The brute force and the octree: the same polygon at every ray, the same t to the bit,
    # and so the same secondary and shadow rays and the same pixels.
    scene = load_scene(scanned_scene(1500, 96, 72))
    a = render(scene, "A")
    c = render(scene, "C", octree_min_polygons=1)
    assert c.stats["search"] == "octree"
    np.testing.assert_array_equal(c.polygon_ids, a.polygon_ids)
    np.testing.assert_array_equal(c.image, a.image)
    assert c.stats["rays"] == a.stats["rays"]


def test_07_cornell_box_has_18_polygons_and_c_matches_a_with_a_tree():
    scene = load_scene(cornell_box(64, 48))
    assert len(scene.polygons) == 18
    a = render(scene, "A")
    c = render(scene, "C", octree_min_polygons=1)
    np.testing.assert_array_equal(c.image, a.image)
    assert (a.polygon_ids >= 0).mean() > 0.9  # the box fills the view, but for its open front


def test_08_bounded_steps_give_the_same_answers(monkeypatch):
    # With a tiny budget of pairs per step the rounds split their rays into many steps (how
    # memory stays bounded on any mesh): the answers and the counters do not change.
    from raytree_core.accel import octree

    polys = scan_polygons(2000)
    tree = Octree(polys)
    kt = np.where(np.arange(len(polys)) % 2 == 0, 0.0, 0.5)
    surf, aimed = dense_rays(polys, 800, 3)
    want_c = CullingCounters()
    want = tree.intersect(aimed, want_c), tree.transmittance(surf, kt, want_c)
    monkeypatch.setattr(octree, "KEYS_PER_STEP", 50)
    got_c = CullingCounters()
    got = tree.intersect(aimed, got_c), tree.transmittance(surf, kt, got_c)
    np.testing.assert_array_equal(got[0][0], want[0][0])
    np.testing.assert_array_equal(got[0][1], want[0][1])
    np.testing.assert_array_equal(got[1], want[1])
    assert got_c == want_c
