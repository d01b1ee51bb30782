"""The ray tree and its post-order combination C_A += ks_A C_B / D_AB + kt_A C_C / D_AC, on
trees small enough to work out by hand (ambient light only, so every local colour is
ka * ambient * color)."""

import numpy as np
import pytest
from scenekit import material, quad, scene

from raytree_core import load_scene, render

AMB = (0.5, 0.5, 0.5)


def wall(y, name, mat, half=50.0):
    return quad(name, [(-half, y, -half), (half, y, -half), (half, y, half), (-half, y, half)], mat)


def centre_ray(s, row, col):
    return s.camera.directions(np.array([row]), np.array([col]))[0]


@pytest.mark.parametrize("eye_y, wall_y, guarded", [(-2.0, -5.0, False), (-0.5, -0.8, True)])
def test_01_mirror_then_wall(eye_y, wall_y, guarded):
    # The eye at y = -2 looks at a mirror y = 0; the reflected ray comes back to a wall behind
    # the eye at y = wall_y. D = (0 - wall_y) / d_y along the reflected ray.
    mirror = material("mirror", color=(1, 0.5, 0.25), ka=0.2, kd=0, ks=0.8)
    back = material("wall", color=(0.2, 0.4, 0.8), ka=1.0, kd=0)
    spec = scene(
        [wall(0.0, "mirror", 0), wall(wall_y, "wall", 1)],
        [mirror, back],
        eye=(0, eye_y, 0),
        look_at=(0, 0, 0),
        ambient=AMB,
        depth=2,
        width=16,
        height=12,
    )
    s = load_scene(spec)
    res = render(s)
    d = centre_ray(s, 5, 7)
    D = -wall_y / d[1]
    assert (D < 1) == guarded
    c_a = 0.2 * np.array(AMB) * [1, 0.5, 0.25]
    c_b = 1.0 * np.array(AMB) * [0.2, 0.4, 0.8]
    expected = c_a + 0.8 * c_b / max(D, 1.0)  # the guard: max(D, min_distance = 1)
    np.testing.assert_allclose(res.image[5, 7], expected, rtol=1e-6)
    assert res.stats["rays"]["reflected"] == 16 * 12


def test_02_transmitted_child():
    sheet = material("sheet", color=(1, 1, 1), ka=0.1, kd=0, kt=0.5, ior=1.0)
    back = material("wall", color=(0.2, 0.9, 0.3), ka=1.0, kd=0)
    spec = scene(
        [wall(0.0, "sheet", 0), wall(3.0, "wall", 1)],
        [sheet, back],
        eye=(0, -2, 0),
        look_at=(0, 0, 0),
        ambient=AMB,
        depth=2,
        width=16,
        height=12,
    )
    s = load_scene(spec)
    res = render(s)
    d = centre_ray(s, 3, 12)
    D = 3.0 / d[1]  # ior 1: the transmitted ray goes on along d
    expected = 0.1 * np.array(AMB) + 0.5 * np.array(AMB) * [0.2, 0.9, 0.3] / D
    np.testing.assert_allclose(res.image[3, 12], expected, rtol=1e-6)
    assert res.stats["rays"]["transmitted"] == 16 * 12
    assert res.stats["rays"]["reflected"] == 0


def test_03_three_levels_between_two_mirrors():
    # Two facing mirrors y = 0 and y = -4, the eye between at y = -2: every ray bounces.
    # Level 1 at mirror A, level 2 at mirror B (D1 = 4 / d_y), level 3 at A again (same D).
    m = material("m", color=(1, 1, 1), ka=1.0, kd=0, ks=0.5)
    spec = scene(
        [wall(0.0, "a", 0), wall(-4.0, "b", 0)],
        [m],
        eye=(0, -2, 0),
        look_at=(0, 0, 0),
        ambient=AMB,
        depth=3,
        width=8,
        height=6,
        fov=40,
    )
    s = load_scene(spec)
    res = render(s)
    d = centre_ray(s, 2, 3)
    D = 4.0 / d[1]
    c = np.array(AMB)
    expected = c + 0.5 * (c + 0.5 * c / D) / D
    np.testing.assert_allclose(res.image[2, 3], expected, rtol=1e-6)
    # the tree predicts one reflected ray per level below the root, for every pixel
    assert res.stats["rays"]["reflected"] == 2 * 8 * 6


def test_04_total_internal_reflection_drops_the_transmitted_child():
    # A ray inside glass leaving through its back face at a grazing angle: no transmitted ray.
    glass = material("glass", ka=0.0, kd=0.0, kt=0.9, ior=1.5)
    # The camera is "inside" (behind the face's normal): the polygon's normal points to -y
    # (vertex order), the eye is at y > 0, so the ray leaves the medium: eta = 1.5.
    face = {
        "name": "f",
        "vertices": [[50, 0, -50], [50, 0, 50], [-50, 0, 50], [-50, 0, -50]],
        "faces": [[0, 1, 2, 3]],
        "material": 0,
    }
    spec = scene([face], [glass], eye=(0, 1, 0), look_at=(10, 0, 0), fov=20, width=8, height=6)
    s = load_scene(spec)
    assert s.polygons.normal[0][1] < -0.99
    res = render(s)
    # every ray meets the face at about 84 degrees from the normal: sin = 0.995 * 1.5 > 1
    assert res.stats["total_internal_reflections"] == res.stats["rays"]["primary"] > 0
    assert res.stats["rays"]["transmitted"] == 0
    assert np.isfinite(res.image).all()


class Flat:
    """A third shading model, added by one row in the shading table: every hit's local colour
    is its polygon's number + 1 in each channel, and every hit has a reflected child of weight
    0.5 that adds 0.5 times its colour (no 1/D)."""

    branches = True
    sees_background = False

    def __init__(self, scene):
        self.scene = scene

    def local(self, hits, stats, search, monitor=None):
        colour = np.repeat((hits.poly + 1.0)[:, None], 3, axis=1)
        return colour, np.zeros(len(hits.poly), dtype=np.int64)

    def children(self, hits, direction):
        from raytree_core.shading.model import Branches

        every = np.arange(len(hits.poly))
        none = np.zeros(0, dtype=np.int64)
        return Branches(every, np.full(len(every), 0.5), none, np.ones(0), np.ones(0))

    def contribution(self, weight, distance, colour):
        return weight[:, None] * colour


def test_05_a_model_in_the_shading_table_is_the_one_the_tree_asks(monkeypatch):
    from raytree_core.shading import table

    monkeypatch.setitem(table.MODELS, "flat", Flat)
    # floor (polygon 0, colour 1) and ceiling (polygon 1, colour 2), the eye between them
    # looking down: a floor pixel's reflected ray meets the ceiling, whose own meets the floor
    floor = quad("floor", [(-99, -99, 0), (99, -99, 0), (99, 99, 0), (-99, 99, 0)])
    ceiling = quad("ceiling", [(-99, -99, 4), (-99, 99, 4), (99, 99, 4), (99, -99, 4)])
    spec = scene([floor, ceiling], [material()], eye=(0, -1, 2), look_at=(0, 1, 0), depth=3)
    s = load_scene(spec)
    s.shading = "flat"
    res = render(s)
    pixels = res.image.shape[0] * res.image.shape[1]
    assert (res.polygon_ids == 0).all()
    np.testing.assert_allclose(res.image, 1 + 0.5 * (2 + 0.5 * 1))
    assert res.stats["rays"]["reflected"] == 2 * pixels


def test_06_the_shading_models_never_import_the_algorithms():
    # The ray tree asks the models; they do not know it (no import cycle).
    import ast
    import pathlib

    import raytree_core.shading as shading

    for path in pathlib.Path(shading.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert "algorithms" not in (node.module or ""), path.name
