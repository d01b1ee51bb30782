"""Algorithm B's cells across the polygons of one surface (coherence "surface"): which polygons
make a surface, how cells split where two surfaces meet, and the target on a dense mesh."""

import numpy as np
import pytest
from scenekit import material, point_light, scene

from raytree_core import render
from raytree_core.algorithms import surface_cells
from raytree_core.analysis.coherence import (
    darker_than,
    edge_mask,
    must_trace,
    next_to_other_surface,
    ray_bound,
)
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
    agrees, 9 rays. Two meshes meeting between columns 1 and 2 (L: columns 0, 1; R: the rest):
    the two cells over columns 0..4 (lines 0..4 and 4..8) disagree. In each, columns 0 and 1
    see L and columns 2..4 see R: a crease along a column, so each is split there in two
    (_creases), not in four at its middle. The parts (lines x columns) 0..4 x 0..1, 0..4 x
    2..4, 4..8 x 0..1 and 4..8 x 2..4 have the new corners (0, 1), (0, 2), (4, 1), (4, 2),
    (8, 1) and (8, 2): 6 rays. Each part sees one mesh and its corners agree, so it is blended:
    9 + 6 = 15 rays, and no midpoint is taken (the cells are not split at their middle). The
    bound of coherence.must_trace is 13 (test_13)."""
    one = render(_two_quads(False), "B", mesh=4)
    two = render(_two_quads(True), "B", mesh=4)
    a = render(_two_quads(True), "A")
    assert a.stats["rays"]["primary"] == 81
    assert one.stats["rays"]["primary"] == 9
    assert two.stats["rays"]["primary"] == 9 + 6
    assert two.stats["cells_split_at_crease"] == 2
    assert two.stats.get("corners_blended_halfway", 0) == 0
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


class _Counts:
    def __init__(self):
        self.counts = {}

    def count(self, name, value):
        self.counts[name] = self.counts.get(name, 0) + value


class _Ctx:
    def __init__(self):
        self.stats = _Counts()


def _split_cells(width, cells, centre_signature=None, tolerance=None, surface=None, colours=None):
    """_halfway on cells of 3 x 3 pixels over a 3 x ``width`` image whose corners and centres are
    traced already (so no ray is cast): every pixel on surface 0 with signature 1 unless told,
    each corner its own colour. Returns (image (3, 3*width), traced, the context's counts)."""
    n = 3 * width
    image = np.zeros((3, n)) if colours is None else colours.copy()
    if colours is None:
        image[:, :] = np.arange(n)[None, :] * [[1.0], [2.0], [3.0]]
    surface = np.zeros(n, dtype=np.int64) if surface is None else surface
    signature = np.ones(n, dtype=np.uint64)
    traced = np.zeros(n, dtype=bool)
    for y0, y1, x0, x1 in cells:
        for y, x in ((y0, x0), (y0, x1), (y1, x0), (y1, x1), ((y0 + y1) // 2, (x0 + x1) // 2)):
            traced[y * width + x] = True
    for pixel, value in (centre_signature or {}).items():
        signature[pixel] = value
    ids = np.zeros(n, dtype=np.int64)
    ctx = _Ctx()
    known = (surface, signature, image, None, np.zeros(n, dtype=bool))
    surface_cells._halfway(ctx, ids, traced, np.array(cells), known, width, tolerance)
    return image, traced, ctx.stats.counts


def test_08_a_midpoint_takes_the_mean_of_its_side_where_the_cell_agrees():
    """One cell of 3 x 3 pixels, its corners and centre traced and agreeing: each side's
    midpoint takes the mean of the side's two ends and is a corner from then on."""
    image, traced, counts = _split_cells(3, [(0, 2, 0, 2)])
    colour = np.arange(9)[None, :] * np.array([[1.0], [2.0], [3.0]])
    for mid, a, b in ((1, 0, 2), (7, 6, 8), (3, 0, 6), (5, 2, 8)):
        np.testing.assert_array_equal(image[:, mid], (colour[:, a] + colour[:, b]) / 2)
    assert traced.all()
    assert counts["corners_blended_halfway"] == 4


def test_09_a_midpoint_is_left_for_a_ray_where_the_centre_or_an_end_disagrees():
    """The centre with another signature (a shadow's corner beside the sides, which their ends
    do not see): no midpoint is blended. An end on another surface: that side's midpoint is
    left, the other three are blended."""
    image, traced, counts = _split_cells(3, [(0, 2, 0, 2)], centre_signature={4: 2})
    assert not traced[[1, 3, 5, 7]].any()
    assert counts["corners_blended_halfway"] == 0
    surface = np.zeros(9, dtype=np.int64)
    surface[2] = 1  # the top right corner
    image, traced, counts = _split_cells(3, [(0, 2, 0, 2)], surface=surface)
    assert not traced[1] and not traced[5]  # the top and right sides end at it
    assert traced[3] and traced[7]
    assert counts["corners_blended_halfway"] == 2


def test_10_a_midpoint_shared_by_two_cells_needs_both():
    """Two cells of 3 x 3 pixels side by side share the side x = 2: the right cell's centre
    disagrees, so the shared midpoint (1, 2) is left for a ray, and the left cell's own three
    midpoints are blended."""
    image, traced, counts = _split_cells(5, [(0, 2, 0, 2), (0, 2, 2, 4)], centre_signature={8: 2})
    assert not traced[7]  # (1, 2)
    assert traced[[1, 5, 11]].all()  # (0, 1), (1, 0), (2, 1)
    assert not traced[[3, 9, 13]].any()  # the right cell's other midpoints
    assert counts["corners_blended_halfway"] == 3


def test_11_adaptive_b_blends_a_midpoint_only_within_its_tolerance():
    """Adaptive B: a side whose ends' and centre's colours spread by more than the tolerance
    keeps its midpoint for a ray (adaptive B's test of a cell's corners, on three of them)."""
    colours = np.zeros((3, 9))
    # top corners 0, bottom ones 4, centre 2: the top and bottom sides with the centre spread
    # by 2, the left and right ones by 4
    colours[0, [0, 2, 4, 6, 8]] = [0, 0, 2, 4, 4]
    _, traced, counts = _split_cells(3, [(0, 2, 0, 2)], tolerance=2.5, colours=colours)
    assert traced[[1, 7]].all() and not traced[[3, 5]].any()
    assert counts["corners_blended_halfway"] == 2


def test_12_must_trace_is_the_grid_and_the_pixels_that_change_both_ways():
    """9 x 9 labels. One label, n = 4: the grid's corners at lines and columns 0, 4, 8: 9.
    Label 1 below the diagonal (line > column), n = 8: the pixels (c + 1, c), c = 0..7 (label 1,
    the pixel above and the one to the right are 0) and (c, c), c = 1..8 (label 0, the one
    below, or the image's edge, and the one to the left are 1): 8 + 8 = 16, and (0, 0), (0, 8)
    and (8, 0), corners of the grid: 19. Label 1 from line 4 down, n = 8: a pixel beside the
    edge changes across a line only, so it can lie on a cell's side, except in columns 0 and 8,
    where the image's edge is a change across a column: (3, 0), (4, 0), (3, 8), (4, 8) and the
    grid's 4 corners: 8. Nothing seen (-1): nothing to trace."""
    r, c = np.mgrid[0:9, 0:9]
    one = np.zeros((9, 9), dtype=np.int64)
    grid = must_trace((one,), 4)
    assert grid.sum() == 9 and not (np.argwhere(grid) % 4).any()
    stair = must_trace(((r > c).astype(np.int64),), 8)
    expected = {(k + 1, k) for k in range(8)} | {(k, k) for k in range(1, 9)}
    expected |= {(0, 0), (0, 8), (8, 0)}
    assert {tuple(p) for p in np.argwhere(stair)} == expected and len(expected) == 19
    edge = must_trace(((r >= 4).astype(np.int64),), 8)
    assert {tuple(p) for p in np.argwhere(edge)} == {
        (0, 0),
        (0, 8),
        (8, 0),
        (8, 8),
        (3, 0),
        (4, 0),
        (3, 8),
        (4, 8),
    }
    # a second label array adds its own changes: the edge's labels with the staircase's
    both = must_trace(((r >= 4).astype(np.int64), (r > c).astype(np.int64)), 8)
    assert both.sum() > stair.sum() and (both >= stair).all() and (both >= edge).all()
    assert not must_trace((np.full((9, 9), -1),), 4).any()


def test_13_the_ray_bound_lies_under_what_b_traces_on_two_meshes():
    """test_04's two meshes meeting between columns 1 and 2, n = 4: the bound is the grid's 9
    corners and the 4 pixels where the edge meets the image's top and bottom lines, (0, 1),
    (0, 2), (8, 1), (8, 2): 13; B n = 4 traces 15 (test_04: (4, 1) and (4, 2) too, corners of
    its parts), and one mesh 9 (the bound too)."""
    two = ray_bound(load_scene(_two_quads(True)), 4)
    assert two == {"covered": 81, "must_trace": 13, "must_trace_surface_only": 13}
    assert ray_bound(load_scene(_two_quads(False)), 4)["must_trace"] == 9
    assert render(_two_quads(True), "B", mesh=4).stats["rays"]["primary"] >= two["must_trace"]


def _surface_of(rows):
    """Flat surfaces of a small image given as strings, one character per pixel ('.': none)."""
    return np.array([[-1 if ch == "." else ord(ch) for ch in line] for line in rows]).ravel()


def test_14_a_cell_splits_at_a_straight_crease_between_two_surfaces_only():
    """_creases on hand-made 5 x 5 cells (lines and columns 0..4 of a 5-pixel-wide image): the
    first column (row 0 of the answer) or line (row 1) of the second surface, -1 where no line
    or column parts the cell into two surfaces."""
    cells = np.array([[0, 4, 0, 4]])
    split = np.array([True])

    def crease(*rows):
        return tuple(
            int(v) for v in surface_cells._creases(cells, split, _surface_of(rows), 5)[:, 0]
        )

    assert crease("aabbb", "aabbb", "aabbb", "aabbb", "aabbb") == (2, -1)  # along column 2
    assert crease("aaaaa", "aaaaa", "aaaaa", "bbbbb", "bbbbb") == (-1, 3)  # along line 3
    assert crease("aaaa.", "aaaa.", "aaaa.", "aaaa.", "aaaa.") == (4, -1)  # a straight silhouette
    assert crease("abbbb", "aabbb", "aaabb", "aaaab", "aaaaa") == (-1, -1)  # a diagonal
    assert crease("aabcc", "aabcc", "aabcc", "aabcc", "aabcc") == (-1, -1)  # three surfaces
    assert crease("aaaaa", "aaaaa", "aaaaa", "aaaaa", "aaaaa") == (-1, -1)  # one surface
    # a cell that is not split is not looked at; nor is a crease beyond a short cell's side
    none = surface_cells._creases(cells, np.array([False]), _surface_of(["aabbb"] * 5), 5)
    assert (none == -1).all()
    short = np.array([[0, 4, 0, 1]])  # columns 0..1: one surface, though column 2 is another
    got = surface_cells._creases(short, split, _surface_of(["aabbb"] * 5), 5)
    assert (got == -1).all()
