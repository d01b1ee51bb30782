"""Non-planar faces are split into planar triangles; smooth shading interpolates corner normals.

What a correct program must show: a mesh of non-planar quads renders as its triangulated twin
(no pixel black that the twin lights), planar n-gons stay whole, mean value coordinates are
barycentric on triangles and reproduce linear functions, a quad carrying a sphere's normals
shades as the sphere within the interpolation error bound, and ``"normals": "flat"`` is the
image without corner normals, bit for bit.
"""

import numpy as np
import pytest
from scenekit import facet_jumps, material, point_light, scene

from raytree_core import SceneError, load_scene, render
from raytree_core.geometry import polygons as polygons_module
from raytree_core.geometry.normals import mean_value_coordinates
from raytree_core.geometry.polygons import PLANARITY_TOLERANCE, Polygons


def bumpy_grid(n=8, amp=0.35):
    """An n x n grid of quads over [-2, 2]^2 whose heights make every quad non-planar."""
    xs = np.linspace(-2, 2, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    Z = amp * np.sin(2.1 * X) * np.cos(1.7 * Y) + 0.5 * amp * np.cos(3.3 * X + 1.1 * Y)
    verts = np.stack([X, Y, Z], axis=-1).reshape(-1, 3)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    quads = [
        [int(idx[i, j]), int(idx[i + 1, j]), int(idx[i + 1, j + 1]), int(idx[i, j + 1])]
        for i in range(n)
        for j in range(n)
    ]
    return verts, quads


def twin_triangles(verts, quads):
    """The documented split of a quad, written out: the shorter diagonal; on 0-2 the triangles
    (0, 1, 2), (0, 2, 3); otherwise (3, 0, 1), (1, 2, 3)."""
    tris = []
    for q in quads:
        v = verts[q]
        if np.sum((v[2] - v[0]) ** 2) < np.sum((v[3] - v[1]) ** 2):
            tris += [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
        else:
            tris += [[q[3], q[0], q[1]], [q[1], q[2], q[3]]]
    return tris


def grid_scene(faces, verts, **extra):
    mesh = {"name": "grid", "vertices": verts.tolist(), "faces": faces, "material": 0}
    return scene(
        [mesh],
        [material(ka=1.0, kd=0.8, ks=0.3, shininess=20)],
        [point_light((3, -4, 1.2))],
        eye=(0, -5.5, 4),
        look_at=(0, 0, 0),
        width=96,
        height=72,
        ambient=(0.0, 0.0, 0.0),
        **extra,
    )


@pytest.mark.parametrize("algorithm", ["A", "B-adaptive"])
def test_01_non_planar_quads_render_as_their_triangulated_twin(algorithm):
    verts, quads = bumpy_grid()
    split = render(grid_scene(quads, verts), algorithm=algorithm, mesh=4)
    twin = render(grid_scene(twin_triangles(verts, quads), verts), algorithm=algorithm, mesh=4)
    assert split.stats["non_planar_faces_split"] == len(quads)
    assert split.stats["polygons"] == 2 * len(quads)
    np.testing.assert_array_equal(split.image, twin.image)
    # The polygon-id AOV names the input quads: triangle t of the twin is quad t // 2.
    seen = twin.polygon_ids >= 0
    np.testing.assert_array_equal(split.polygon_ids[seen], twin.polygon_ids[seen] // 2)


def test_02_unsplit_non_planar_quads_leave_black_pixels_that_the_split_lights(monkeypatch):
    """The failure the split repairs, shown on this very mesh: with the split turned off, hit
    points on the quads' planes are shadowed by their neighbours."""
    verts, quads = bumpy_grid()
    twin = render(grid_scene(twin_triangles(verts, quads), verts), algorithm="A")
    split = render(grid_scene(quads, verts), algorithm="A")
    monkeypatch.setattr(polygons_module, "PLANARITY_TOLERANCE", np.inf)
    whole = render(grid_scene(quads, verts), algorithm="A")
    assert whole.stats["non_planar_faces_split"] == 0
    lit = twin.image.max(axis=-1) > 0
    black_whole = (whole.image.max(axis=-1) == 0) & (whole.polygon_ids >= 0) & lit
    black_split = (split.image.max(axis=-1) == 0) & (split.polygon_ids >= 0) & lit
    assert black_whole.sum() > 0 and black_split.sum() == 0


def test_03_planar_ngons_stay_whole_even_with_float32_coordinates():
    rng = np.random.default_rng(3)
    angles = np.linspace(0, 2 * np.pi, 9)[:-1]
    flat = np.stack([np.cos(angles), np.sin(angles), np.zeros(8)], axis=1)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    # Blender keeps coordinates in float32: a planar octagon, rotated and rounded so.
    octagon = (flat @ rot.T * 3.0 + [10.0, -4.0, 2.0]).astype(np.float32).astype(np.float64)
    p = Polygons.from_meshes([octagon], [[list(range(8))]], [[0]])
    assert len(p) == 1 and p.n_split == 0 and p.count[0] == 8


def test_04_a_bent_concave_ngon_becomes_triangles_that_tile_it():
    # An L-shaped hexagon, one corner lifted by 10% of its size.
    L = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0.2], [1, 1, 0], [1, 2, 0.1], [0, 2, 0]], float)
    p = Polygons.from_meshes([L], [[list(range(6))]], [[0]])
    assert p.n_split == 1 and len(p) == 4 and np.all(p.count == 3)
    assert np.all(p.face_id == 0)
    tri = p.vertices.reshape(-1, 3, 3)[:, :, :2]
    area = 0.5 * np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(area > 0)  # every piece keeps the polygon's orientation
    assert area.sum() == pytest.approx(3.0)  # and together they cover the L exactly (area 3)
    centres = tri.mean(axis=1)  # no piece lies in the notch [1, 2] x [1, 2]
    assert not np.any((centres[:, 0] > 1) & (centres[:, 1] > 1))


def test_05_the_tolerance_is_relative_to_the_polygon_size():
    for scale in (1e-3, 1.0, 1e4):
        just_in = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float) * scale
        just_out = just_in.copy()
        # radius of the unit square: 0.7071; deviations from Newell's plane are a quarter of
        # the lift for this shape (one corner lifted, the plane takes the mean)
        just_in[2, 2] = 0.5 * 4 * PLANARITY_TOLERANCE * 0.7071 * scale
        just_out[2, 2] = 2.0 * 4 * PLANARITY_TOLERANCE * 0.7071 * scale
        assert Polygons.from_meshes([just_in], [[[0, 1, 2, 3]]], [[0]]).n_split == 0
        assert Polygons.from_meshes([just_out], [[[0, 1, 2, 3]]], [[0]]).n_split == 1


# ---------------------------------------------------------------- mean value coordinates


def _polygon_rows(polys):
    k = max(len(p) for p in polys)
    rows = [np.vstack([p, np.repeat(p[-1:], k - len(p), axis=0)]) for p in polys]
    return np.array(rows)


def test_06_mean_value_coordinates_are_barycentric_on_triangles():
    rng = np.random.default_rng(6)
    tri = rng.normal(size=(200, 3, 3))
    bary = rng.dirichlet(np.ones(3), size=200)
    x = np.einsum("nk,nkj->nj", bary, tri)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    lam = mean_value_coordinates(tri, x, normal)
    np.testing.assert_allclose(lam, bary, atol=1e-9)


def test_07_mean_value_coordinates_reproduce_linear_functions_on_ngons():
    """Convex and concave polygons (a star), padded rows, points inside and outside."""
    rng = np.random.default_rng(7)
    k = np.arange(10)
    star = (
        np.stack([np.cos(k * np.pi / 5), np.sin(k * np.pi / 5)], 1)
        * np.where(k % 2, 0.4, 1.0)[:, None]
    )
    hexagon = np.stack([np.cos(k[:6] * np.pi / 3), np.sin(k[:6] * np.pi / 3)], 1)
    flat = [star, hexagon, hexagon[:5] * [2.0, 0.7]]
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    polys = [np.c_[p, np.zeros(len(p))] @ rot.T + [1.0, 2.0, -3.0] for p in flat]
    rows = _polygon_rows(polys)
    which = rng.integers(0, 3, size=300)
    xy = rng.uniform(-1.2, 1.2, size=(300, 2)) * 0.6
    x = np.c_[xy, np.zeros(300)] @ rot.T + [1.0, 2.0, -3.0]
    normal = np.broadcast_to(rot[:, 2], (300, 3))
    lam = mean_value_coordinates(rows[which], x, normal)
    np.testing.assert_allclose(lam.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("nk,nkj->nj", lam, rows[which]), x, atol=1e-9)
    f = rng.normal(size=3)  # any linear function f(x) = f . x + c
    values = rows[which] @ f + 0.5
    np.testing.assert_allclose(np.sum(lam * values, axis=1), x @ f + 0.5, atol=1e-9)


def test_08_on_a_vertex_or_an_edge_the_coordinates_are_the_corners_own():
    sq = np.array([[[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]]], float)
    n = np.array([[0, 0, 1.0]])
    lam = mean_value_coordinates(sq, np.array([[2.0, 2.0, 0.0]]), n)
    np.testing.assert_array_equal(lam, [[0, 0, 1, 0]])
    lam = mean_value_coordinates(sq, np.array([[0.5, 0.0, 0.0]]), n)
    np.testing.assert_allclose(lam, [[0.75, 0.25, 0, 0]], atol=1e-15)


# ---------------------------------------------------------------- smooth shading


def sphere_patch(theta=(1.0, 1.1), phi=(0.2, 0.3)):
    """A latitude-longitude quad of the unit sphere (planar: an isosceles trapezoid), its
    corner normals the sphere's."""
    (t0, t1), (p0, p1) = theta, phi

    def point(t, p):
        return [np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)]

    v = np.array([point(t0, p0), point(t1, p0), point(t1, p1), point(t0, p1)])
    return v


def test_09_a_quad_with_a_sphere_s_normals_shades_as_the_sphere():
    """Shading error bound: mean value coordinates reproduce linear functions and are positive
    in a convex polygon, so for f with second derivatives bounded by M the interpolation error
    at x is at most M / 2 * max_i |v_i - x|^2 (Taylor's remainder at each corner). f(y) = y / |y|
    on the quad's plane near the unit sphere has M <= 3 / min|y|^2; normalising at most
    doubles the error. So |N - N_sphere| <= 3 h^2 / min|y|^2, and the diffuse term kd I N.L is
    off by at most kd I times that."""
    v = sphere_patch()
    outward = np.cross(v[1] - v[0], v[2] - v[0]) @ v.mean(axis=0) > 0
    faces = [[0, 1, 2, 3]] if outward else [[3, 2, 1, 0]]
    c = v.mean(axis=0)
    eye = c * 3.0
    light = c * 3.0 + np.array([0.4, -0.3, 0.2])
    mesh = {"name": "patch", "vertices": v.tolist(), "faces": faces}
    mesh["corner_normals"] = [v[i].tolist() for i in faces[0]]
    data = scene(
        [mesh],
        [material(ka=0.0, kd=1.0)],
        [point_light(light.tolist())],
        eye=eye.tolist(),
        look_at=c.tolist(),
        up=[0, 0, 1],
        fov=4.0,
        width=9,
        height=9,
    )
    s = load_scene(data)
    r = render(data, algorithm="A")
    rows, cols = np.nonzero(r.polygon_ids >= 0)
    assert len(rows) > 20
    d = s.camera.directions(rows, cols)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    n0, d0 = s.polygons.normal[0], s.polygons.plane_d[0]
    x = eye + ((d0 - eye @ n0) / (d @ n0))[:, None] * d
    sphere_n = x / np.linalg.norm(x, axis=1, keepdims=True)
    L = light - x
    L /= np.linalg.norm(L, axis=1, keepdims=True)
    expected = np.einsum("ij,ij->i", sphere_n, L) * 0.8  # kd * colour (0.8 grey), I = 1
    h = np.linalg.norm(v[None, :, :] - x[:, None, :], axis=2).max()
    ymin = np.linalg.norm(x, axis=1).min()
    bound = 0.8 * 3 * h * h / ymin**2
    got = r.image[rows, cols, 0].astype(np.float64)
    assert np.abs(got - expected).max() <= bound + 1e-6  # + float32 output rounding
    flat = np.clip(L @ n0 * 0.8, 0, None)  # the paper's flat normal is off by far more
    assert np.abs(flat - expected).max() > 2 * np.abs(got - expected).max()


def uv_sphere(segments=16, rings=8):
    """A UV sphere of radius 1: quads between rings, triangles at the poles, and the sphere's
    own normals at the corners (what Blender's Shade Smooth gives)."""
    verts = [[0, 0, 1.0]]
    for i in range(1, rings):
        t = np.pi * i / rings
        for j in range(segments):
            p = 2 * np.pi * j / segments
            verts.append([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])
    verts.append([0, 0, -1.0])
    verts = np.array(verts)

    def ring(i, j):
        return 1 + (i - 1) * segments + j % segments

    faces = [[0, ring(1, j), ring(1, j + 1)] for j in range(segments)]
    for i in range(1, rings - 1):
        faces += [
            [ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)]
            for j in range(segments)
        ]
    last = len(verts) - 1
    faces += [[ring(rings - 1, j + 1), ring(rings - 1, j), last] for j in range(segments)]
    return verts, faces


def sphere_scene(normals=None, corner_normals=True, **extra):
    verts, faces = uv_sphere()
    mesh = {"name": "sphere", "vertices": verts.tolist(), "faces": faces}
    if corner_normals:
        mesh["corner_normals"] = [verts[i].tolist() for f in faces for i in f]
    if normals is not None:
        extra["normals"] = normals
    return scene(
        [mesh],
        [material(ka=0.1, kd=0.9, ks=0.4, shininess=30)],
        [point_light((3, -4, 3))],
        eye=(0, -4, 0.5),
        look_at=(0, 0, 0),
        width=64,
        height=64,
        ambient=(0.1, 0.1, 0.1),
        **extra,
    )


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
def test_10_flat_setting_is_the_image_without_corner_normals_bit_for_bit(shading):
    plain = render(sphere_scene(corner_normals=False, shading=shading), algorithm="A")
    flat = render(sphere_scene(normals="flat", shading=shading), algorithm="A")
    np.testing.assert_array_equal(flat.image, plain.image)
    np.testing.assert_array_equal(flat.polygon_ids, plain.polygon_ids)


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
def test_11_a_smooth_sphere_has_no_facet_edges(shading):
    flat = render(sphere_scene(normals="flat", shading=shading), algorithm="A")
    smooth = render(sphere_scene(shading=shading), algorithm="A")
    np.testing.assert_array_equal(smooth.polygon_ids, flat.polygon_ids)  # the same geometry
    f = facet_jumps(flat.image, flat.polygon_ids)
    s = facet_jumps(smooth.image, smooth.polygon_ids)
    assert len(f) > 20
    # The flat sphere jumps at every edge by the change of N.L between two faces 22.5 degrees
    # apart; the smooth one only bends (its jumps are a tenth of those).
    assert np.median(s) < 0.1 * np.median(f)


def test_12_a_smooth_normal_lets_no_light_through_the_surface():
    """A single sheet whose corner normals lean towards a light behind it: the light is behind
    the plane on the side seen, so only the ambient term shows (Cycles masks it so too)."""
    sheet = {
        "name": "sheet",
        "vertices": [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]],
        "faces": [[0, 1, 2, 3]],
        "corner_normals": [[0.9, -0.44, 0]] * 4,  # nearly along +x, slightly to the camera
    }
    data = scene(
        [sheet],
        [material(ka=1.0, kd=1.0)],
        [point_light((5, 3, 0))],  # behind the sheet (y > 0), the camera at y < 0
        eye=(0, -4, 0),
        look_at=(0, 0, 0),
        ambient=(0.1, 0.1, 0.1),
    )
    r = render(data, algorithm="A")
    seen = r.polygon_ids >= 0
    np.testing.assert_allclose(r.image[seen], 0.08, atol=1e-7)  # ka Ia colour = 0.1 * 0.8


@pytest.mark.parametrize(
    "change, place",
    [
        (lambda m: m.update(corner_normals=m["corner_normals"][:-1]), "meshes[0].corner_normals"),
        (lambda m: m["corner_normals"].__setitem__(5, [0, 0, 0]), "meshes[0].corner_normals[5]"),
        (lambda m: m["corner_normals"].__setitem__(2, ["1", 0, 0]), "meshes[0].corner_normals[2]"),
        (lambda m: m.update(smooth=[True]), "meshes[0].smooth"),
        (lambda m: m.update(smooth="yes"), "meshes[0].smooth"),
    ],
)
def test_13_bad_corner_normals_are_refused_naming_their_place(change, place):
    data = sphere_scene()
    change(data["meshes"][0])
    with pytest.raises(SceneError, match=place.replace("[", r"\[").replace("]", r"\]")):
        load_scene(data)


def test_14_flat_faces_of_a_smooth_mesh_keep_the_plane_normal():
    """``smooth`` per face: a face marked flat renders as in the flat image."""
    data = sphere_scene()
    n_faces = len(data["meshes"][0]["faces"])
    data["meshes"][0]["smooth"] = [i % 2 == 0 for i in range(n_faces)]
    mixed = render(data, algorithm="A")
    flat = render(sphere_scene(normals="flat"), algorithm="A")
    odd = (mixed.polygon_ids >= 0) & (mixed.polygon_ids % 2 == 1)
    np.testing.assert_array_equal(mixed.image[odd], flat.image[odd])
    with pytest.raises(SceneError, match="normals"):
        load_scene(sphere_scene(normals="gouraud"))


def test_15_a_mesh_without_corner_normals_stays_flat_beside_a_smooth_one():
    floor = {
        "name": "floor",
        "vertices": [[-4, -4, -1], [4, -4, -1], [4, 4, -1], [-4, 4, -1]],
        "faces": [[0, 1, 2, 3]],
        "material": 1,  # diffuse: it mirrors nothing of the sphere
    }
    both, flat = sphere_scene(), sphere_scene(normals="flat")
    for data in (both, flat):
        data["meshes"].append(floor)
        data["materials"].append(material(ka=0.1, kd=0.9))
    a, b = render(both, algorithm="A"), render(flat, algorithm="A")
    on_floor = a.polygon_ids == len(both["meshes"][0]["faces"])
    assert on_floor.sum() > 100
    np.testing.assert_array_equal(a.image[on_floor], b.image[on_floor])
