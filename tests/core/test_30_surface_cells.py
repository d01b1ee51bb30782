"""Algorithm B's cells across the polygons of one surface (coherence "surface"): which polygons
make a surface, how cells split where two surfaces meet, and the target on a dense mesh."""

import numpy as np
import pytest
from scenekit import material, point_light, scene

from raytree_core import render
from raytree_core.analysis.coherence import darker_than, edge_mask, next_to_other_surface
from raytree_core.analysis.scenes import scanned_scene
from raytree_core.geometry.polygons import Polygons
from raytree_core.geometry.scene import load_scene
from raytree_core.geometry.surfaces import surface_ids

CUBE_V = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
CUBE_F = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]


def grid(nx, ny, z=0.0):
    """A flat grid of nx x ny unit quads in the plane at height z: (vertices, faces)."""
    v = [(x, y, z) for y in range(ny + 1) for x in range(nx + 1)]
    f = [
        [j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i]
        for j in range(ny)
        for i in range(nx)
    ]
    return np.array(v, float), f


def polygons(meshes, materials=None, normals=None, smooth=None):
    verts = [np.array(v, float) for v, _ in meshes]
    faces = [f for _, f in meshes]
    mats = materials or [[0] * len(f) for f in faces]
    return Polygons.from_meshes(verts, faces, mats, normals, smooth)


def test_01_flat_faces_are_one_surface_where_coplanar_and_joined():
    # a cube's six faces meet at creases: six surfaces, though one mesh and one material
    assert len(set(surface_ids(polygons([(CUBE_V, CUBE_F)])))) == 6
    # a flat grid of 12 quads is one plane: one surface
    v, f = grid(4, 3)
    assert set(surface_ids(polygons([(v, f)]))) == {0}
    # two materials on it: two surfaces
    mats = [[0] * 6 + [1] * 6]
    assert len(set(surface_ids(polygons([(v, f)], materials=mats)))) == 2
    # the same grid as two meshes (two objects meeting along a line): two surfaces
    left = [q for q in f if v[q[0]][0] < 2]
    right = [q for q in f if v[q[0]][0] >= 2]
    two = surface_ids(polygons([(v, left), (v, right)]))
    assert two[: len(left)].tolist() == [0] * len(left)
    assert two[len(left) :].tolist() == [1] * len(right)


def test_02_smooth_faces_are_one_surface_where_their_corner_normals_agree():
    v, f = grid(2, 1)
    v[1, 2] = v[4, 2] = 0.5  # the middle edge lifted: the two quads bend along it
    n_shared = np.array([[0, 0, 1.0]] * 8)  # one normal per vertex, shared: a smooth fold
    assert set(surface_ids(polygons([(v, f)], normals=[n_shared], smooth=[[True] * 2]))) == {0}
    # a sharp edge: each face its own normals along the shared edge (Blender's split normals)
    n_split = np.array([[0, 0, 1.0]] * 4 + [[0, 0.6, 0.8]] * 4)
    ids = surface_ids(polygons([(v, f)], normals=[n_split], smooth=[[True] * 2]))
    assert ids.tolist() == [0, 1]
    # flat shading of the bent pair: two planes, two surfaces
    assert surface_ids(polygons([(v, f)])).tolist() == [0, 1]


def test_03_split_non_planar_faces_keep_their_mesh():
    bent = [(0, 0, 0), (1, 0, 0), (1, 1, 0.3), (0, 1, 0)]
    p = polygons([(CUBE_V, CUBE_F), (bent, [[0, 1, 2, 3]])])
    assert p.n_split == 1
    assert p.mesh_id.tolist() == [0] * 6 + [1, 1]  # the two triangles of the bent face


def _two_quads(split_meshes, width=9, height=9):
    """A wall facing the camera lit by the ambient light alone (every pixel the same colour,
    every corner the same tree), in two quads meeting between pixel columns 1 and 2: as two
    meshes, or as one mesh whose quads share their edge."""
    spec = scene(
        [],
        [material(ka=1.0, kd=0.0)],
        eye=(0, -4, 0),
        look_at=(0, 0, 0),
        fov=40,
        width=width,
        height=height,
        ambient=(0.5, 0.5, 0.5),
    )
    cam = load_scene(dict(spec, meshes=[_quad_mesh(-9, 9)])).camera
    d = cam.directions(np.array([0, 0]), np.array([1, 2]))
    x = (d[:, 0] * 4 / d[:, 1]).mean()  # the wall y = 0 between the two columns' centres
    verts = [(-9, 0, -9), (x, 0, -9), (x, 0, 9), (-9, 0, 9), (9, 0, -9), (9, 0, 9)]
    faces = [[0, 1, 2, 3], [1, 4, 5, 2]]
    if split_meshes:
        spec["meshes"] = [
            {"name": "left", "vertices": verts, "faces": faces[:1], "material": 0},
            {"name": "right", "vertices": verts, "faces": faces[1:], "material": 0},
        ]
    else:
        spec["meshes"] = [{"name": "wall", "vertices": verts, "faces": faces, "material": 0}]
    return spec


def _quad_mesh(x0, x1):
    v = [(x0, 0, -9), (x1, 0, -9), (x1, 0, 9), (x0, 0, 9)]
    return {"name": "q", "vertices": v, "faces": [[0, 1, 2, 3]], "material": 0}


def test_04_cells_split_where_two_meshes_meet_inside_them():
    """9 x 9 pixels, n = 4: corners at lines and columns 0, 4, 8 (9 rays). One mesh: every cell
    agrees, 9 rays. Two meshes meeting between columns 1 and 2: the two cells over columns
    0..4 disagree and split at column 2 and lines 2 and 6 (rows 0, 2, .., 8 x columns 0, 2, 4:
    9 more rays); the quadrants over columns 0..2 still hold both meshes and split to 2 x 2
    pixels, every pixel of columns 0, 1, 2 a corner (27, of which 10 traced before: 17 more).
    The quadrants over columns 2..4 see one mesh and are blended. 35 rays in all."""
    one = render(_two_quads(False), "B", mesh=4)
    two = render(_two_quads(True), "B", mesh=4)
    a = render(_two_quads(True), "A")
    assert a.stats["rays"]["primary"] == 81
    assert one.stats["rays"]["primary"] == 9
    assert two.stats["rays"]["primary"] == 9 + 9 + 17
    assert set(np.unique(two.polygon_ids)) == {0, 1}
    # every pixel is the ambient colour, blended or traced
    np.testing.assert_allclose(two.image, a.image, rtol=1e-12)


def test_05_a_dense_smooth_mesh_saves_rays_without_dark_speckle():
    """The coherence target on a smaller scan: B n = 4 shoots at most a third of A's primary
    rays, and no pixel is darker than A's by more than 16/255 away from silhouettes and shadow
    edges (analysis/coherence.edge_mask: within 1 pixel of a change of surface or of lit
    lights). The paper's cells on the same mesh speckle (its triangles are smaller than a cell)."""
    data = scanned_scene(2000, 240, 180, depth=1, smooth=True)
    a = render(data, "C", octree_min_polygons=1)
    b = render(data, "D", mesh=4, octree_min_polygons=1)
    paper = render(dict(data, coherence="polygon"), "D", mesh=4, octree_min_polygons=1)
    away = ~edge_mask(load_scene(data))
    assert b.stats["rays"]["primary"] <= a.stats["rays"]["primary"] / 3
    assert not (darker_than(a.image, b.image) & away).any()
    assert (darker_than(a.image, paper.image) & away).sum() > 10


@pytest.mark.parametrize("algorithm", ["B", "B-adaptive"])
def test_06_surface_cells_are_exact_at_shadow_edges(algorithm):
    """The corners of a cell across a shadow edge disagree on the light that reaches them, so
    even plain B splits it: no light leaks into the shadow (the paper's cells leak)."""
    wall = _quad_mesh(-9, 9)
    blocker = {
        "name": "b",
        "vertices": [(-9, -2, -9), (-0.1, -2, -9), (-0.1, -2, 9), (-9, -2, 9)],
        "faces": [[0, 1, 2, 3]],
        "material": 0,
    }
    spec = scene(
        [wall, blocker],
        [material(kd=1.0)],
        [point_light((0, -3, 0), 2.0)],
        eye=(0, -1.5, 0),
        look_at=(0, 0, 0),
        fov=60,
        width=40,
        height=30,
    )
    a = render(spec, "A")
    b = render(spec, algorithm, mesh=8)
    on_wall = a.polygon_ids == 0
    dark = on_wall & (a.image.max(axis=2) == 0)
    assert dark.any() and (~dark & on_wall).any()
    np.testing.assert_array_equal(b.image[dark], 0)  # the shadow stays black
    assert b.stats["rays"]["primary"] < a.stats["rays"]["primary"] / 2


def test_07_pixels_next_to_another_surface():
    """The two meshes of _two_quads meet between pixel columns 1 and 2 of the 9 x 9 image:
    those two columns, every line, are next to another surface; one mesh has none."""
    two = next_to_other_surface(load_scene(_two_quads(True)))
    expected = np.zeros((9, 9), dtype=bool)
    expected[:, 1:3] = True
    np.testing.assert_array_equal(two, expected)
    assert not next_to_other_surface(load_scene(_two_quads(False))).any()
