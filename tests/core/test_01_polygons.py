"""Polygon data: planes, bounding spheres, degenerate faces (values worked out by hand)."""

import numpy as np
import pytest
from scenekit import material, quad, scene

from raytree_core import load_scene
from raytree_core.geometry.polygons import Polygons


def polys(*faces_vertices):
    verts = [np.array(v, dtype=float) for v in faces_vertices]
    faces = [[list(range(len(v)))] for v in verts]
    return Polygons.from_meshes(verts, faces, [[0] for _ in verts])


def test_01_plane_of_a_square_follows_its_winding():
    p = polys(
        [(0, 0, 2), (1, 0, 2), (1, 1, 2), (0, 1, 2)], [(0, 0, 2), (0, 1, 2), (1, 1, 2), (1, 0, 2)]
    )
    np.testing.assert_allclose(p.normal, [[0, 0, 1], [0, 0, -1]], atol=1e-15)
    np.testing.assert_allclose(p.plane_d, [2, -2], atol=1e-15)


def test_02_plane_of_a_tilted_triangle():
    p = polys([(1, 0, 0), (0, 1, 0), (0, 0, 1)])
    np.testing.assert_allclose(p.normal[0], np.ones(3) / np.sqrt(3), atol=1e-15)
    np.testing.assert_allclose(p.plane_d[0], 1 / np.sqrt(3), atol=1e-15)


def test_03_slightly_non_planar_quad_gets_a_fitting_plane():
    v = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 1e-9), (0, 1, 0)])
    p = polys(v)
    np.testing.assert_allclose(p.normal[0], [0, 0, 1], atol=1e-8)
    # every vertex lies within the non-planarity of the plane
    assert np.all(np.abs(v @ p.normal[0] - p.plane_d[0]) <= 1e-9)


def test_04_bow_tie_keeps_a_plane():
    # Newell's sum cancels for a symmetric bow-tie; the plane must still be z = 0.
    p = polys([(0, 0, 0), (1, 1, 0), (1, 0, 0), (0, 1, 0)])
    assert len(p) == 1
    np.testing.assert_allclose(np.abs(p.normal[0]), [0, 0, 1], atol=1e-12)


def test_05_bounding_sphere_encloses_every_vertex(rng):
    faces = []
    for _ in range(200):
        k = int(rng.integers(3, 12))
        scale = 10.0 ** rng.uniform(-6, 6)
        centre = rng.normal(size=3) * 10.0 ** rng.uniform(-3, 7)
        faces.append(centre + rng.normal(size=(k, 3)) * scale)
    p = polys(*faces)
    owner = np.repeat(np.arange(len(p)), p.count)
    dist = np.linalg.norm(p.vertices - p.center[owner], axis=1)
    assert np.all(dist <= p.radius[owner])


def test_06_ngons_stay_polygons():
    ring = [(np.cos(a), np.sin(a), 0.0) for a in np.linspace(0, 2 * np.pi, 7)[:-1]]
    p = polys(ring)
    assert len(p) == 1 and p.count[0] == 6


@pytest.mark.parametrize(
    "face",
    [
        [(0, 0, 0), (1, 0, 0), (2, 0, 0)],  # collinear
        [(0, 0, 0), (0, 0, 0), (1, 1, 1)],  # two distinct vertices
        [(0, 0, 0), (1, 0, 0), (1, 0, 0), (0, 0, 0)],  # zero-area quad
    ],
)
def test_07_degenerate_faces_are_skipped_and_counted(face):
    p = polys([(0, 0, 0), (1, 0, 0), (0, 1, 0)], face)
    assert len(p) == 1 and p.n_degenerate == 1 and p.degenerate_faces == [1]


def test_08_degenerate_faces_do_not_change_the_image():
    from raytree_core import render

    mats = [material(kd=0.8)]
    floor = quad("floor", [(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)])
    sliver = {
        "name": "bad",
        "vertices": [[0, 0, 0.5], [1, 0, 0.5], [2, 0, 0.5], [0, 0, 0.5]],
        "faces": [[0, 1, 2], [0, 3, 1]],
        "material": 0,
    }
    light = [{"type": "point", "position": [0, 0, 4]}]
    clean = render(scene([floor], mats, light))
    dirty_scene = load_scene(scene([sliver, floor], mats, light))
    dirty = render(dirty_scene)
    assert dirty.stats["degenerate_faces_skipped"] == 2
    assert len(dirty_scene.warnings) == 1 and "degenerate" in dirty_scene.warnings[0]
    np.testing.assert_array_equal(dirty.image, clean.image)
    # faces keep their input numbers: the floor is face 2 after the two bad ones
    assert set(np.unique(dirty.polygon_ids)) <= {-1, 2}
