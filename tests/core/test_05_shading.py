"""Phong terms, beams and shadows through transmitting sheets, against values worked out by hand
from the contract's formulas (the expected values do not come from the renderer)."""

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core import load_scene, render

FLOOR = quad("floor", [(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)])
EYE = np.array([0.0, -4.0, 3.0])
LOOK = np.array([0.0, 0.0, 0.0])


def floor_point(s, row, col):
    """Where pixel (row, col)'s ray meets z = 0, from the contract's camera formula."""
    cam = s.camera
    f = (LOOK - EYE) / np.linalg.norm(LOOK - EYE)
    r = np.cross(f, [0, 0, 1])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = np.tan(np.radians(cam.fov_deg) / 2)
    x = ((col + 0.5) / cam.width * 2 - 1) * t
    y = (1 - (row + 0.5) / cam.height * 2) * t * cam.height / cam.width
    d = f + x * r + y * u
    d /= np.linalg.norm(d)
    return EYE + (-EYE[2] / d[2]) * d, d


def test_01_phong_by_hand():
    m = material(color=(0.9, 0.5, 0.2), ka=0.3, kd=0.6, ks=0.4, shininess=8.0)
    light = point_light((1.0, 0.5, 2.0), intensity=0.8, color=(1.0, 0.9, 0.7))
    spec = scene([FLOOR], [m], [light], eye=EYE, look_at=LOOK, ambient=(0.2, 0.3, 0.4), depth=1)
    s = load_scene(spec)
    img = render(s).image
    for row, col in [(12, 16), (20, 5), (15, 25), (17, 17)]:
        P, d = floor_point(s, row, col)
        N = np.array([0, 0, 1.0])
        L = light["position"] - P
        L /= np.linalg.norm(L)
        V = -d
        R = 2 * (N @ L) * N - L
        Il = 0.8 * np.array([1.0, 0.9, 0.7])
        c = np.array(m["color"])
        expected = 0.3 * np.array([0.2, 0.3, 0.4]) * c + Il * (
            0.6 * c * (N @ L) + 0.4 * max(0.0, R @ V) ** 8.0
        )
        np.testing.assert_allclose(img[row, col], expected, rtol=2e-6)


def lit_only(spec, row, col):
    return render(spec).image[row, col]


@pytest.mark.parametrize("blend", [0.0, 0.3])
def test_02_spot_cone_and_blend(blend):
    m = material(kd=1.0, color=(1, 1, 1))
    spot = {
        "type": "spot",
        "position": [0, 0, 2],
        "direction": [0, 0, -1],
        "angle_deg": 60.0,
        "blend": blend,
        "intensity": 1.0,
    }
    spec = scene([FLOOR], [m], [spot], eye=EYE, look_at=LOOK, width=48, height=36, depth=1)
    s = load_scene(spec)
    img = render(s).image
    rows, cols = np.mgrid[0:36, 0:48]
    pts = np.array(
        [floor_point(s, r, c)[0] for r, c in zip(rows.ravel(), cols.ravel(), strict=True)]
    )
    rel = pts - [0, 0, 2]
    dist = np.linalg.norm(rel, axis=1)
    cos_t = -rel[:, 2] / dist
    cos_half = np.cos(np.radians(30))
    if blend == 0:
        edge = (cos_t > cos_half).astype(float)
    else:
        x = np.clip((cos_t - cos_half) / ((1 - cos_half) * blend), 0, 1)
        edge = x * x * (3 - 2 * x)
    n_dot_l = 2 / dist  # N = +z, L = (light - P) / |light - P|, light height 2
    expected = edge * n_dot_l
    np.testing.assert_allclose(img[..., 0].ravel(), expected, atol=2e-6)
    assert (expected == 0).sum() > 100 and (expected > 0).sum() > 100


def test_03_flap_lights_only_its_prism():
    m = material(kd=1.0, color=(1, 1, 1))
    flap = {
        "type": "flap",
        "position": [0, 0, 2],
        "direction": [0, 0, -1],
        "up": [0, 1, 0],
        "size": [1.0, 0.5],
        "intensity": 1.0,
    }
    spec = scene([FLOOR], [m], [flap], eye=EYE, look_at=LOOK, width=48, height=36, depth=1)
    s = load_scene(spec)
    img = render(s).image
    lit = img[..., 0] > 0
    for r in range(36):
        for c in range(0, 48, 3):
            P, _ = floor_point(s, r, c)
            inside = abs(P[0]) <= 0.5 and abs(P[1]) <= 0.25
            assert lit[r, c] == inside, (r, c, P)
    assert lit.sum() > 10


def sheet(z, name):
    return quad(name, [(-20, -20, z), (20, -20, z), (20, 20, z), (-20, 20, z)], 1)


@pytest.mark.parametrize("sheets, factor", [(0, 1.0), (1, 0.5), (2, 0.25)])
def test_04_shadow_through_transmitting_sheets(sheets, factor):
    # The light is above two kt = 0.5 sheets; the camera sits below them, looking at the floor.
    floor_m = material(kd=0.7, ka=0.0, ks=0.0)
    sheet_m = material(kd=0.5, ka=0.0, ks=0.0, kt=0.5)
    meshes = [FLOOR] + [sheet(5 + k, f"sheet{k}") for k in range(sheets)]
    light = point_light((0.5, 0.5, 10.0))
    spec = scene(meshes, [floor_m, sheet_m], [light], eye=(0, -3, 2), look_at=(0, 0, 0), depth=1)
    img = render(spec).image
    open_spec = scene(
        [FLOOR], [floor_m, sheet_m], [light], eye=(0, -3, 2), look_at=(0, 0, 0), depth=1
    )
    unshadowed = render(open_spec).image
    assert unshadowed.min() > 0
    np.testing.assert_allclose(img, factor * unshadowed, rtol=1e-12)


def test_05_opaque_polygon_casts_a_full_shadow():
    blocker = quad("blocker", [(-1, -1, 3), (1, -1, 3), (1, 1, 3), (-1, 1, 3)])
    m = material(kd=1.0)
    spec = scene([FLOOR, blocker], [m], [point_light((0, 0, 6))], eye=EYE, look_at=LOOK, depth=1)
    s = load_scene(spec)
    res = render(s)
    # the blocker's shadow on the floor: |x|, |y| <= 2 (similar triangles from height 6 and 3)
    for r, c in [(12, 16), (14, 14), (10, 20)]:
        P, _ = floor_point(s, r, c)
        if res.polygon_ids[r, c] == 0:
            assert (res.image[r, c] == 0).all() == (abs(P[0]) < 2 and abs(P[1]) < 2)
