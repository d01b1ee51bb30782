"""The viewport's camera (addon/viewcam.py), without Blender: a world point projected by the
view's OpenGL matrices lands on the pixel the core's camera puts it on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from addon.viewcam import view_camera, view_key
from raytree_core.geometry.camera import Camera


def look_at_view(eye, target, up=(0, 0, 1)):
    """A view matrix (world to view, looking down -Z, +Y up), as Blender's RegionView3D has."""
    f = np.subtract(target, eye) / np.linalg.norm(np.subtract(target, eye))
    r = np.cross(f, up)
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    rot = np.stack([r, u, -f])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, -rot @ np.asarray(eye, float)
    return m


def perspective(lens, width, height, shift=(0.0, 0.0), sensor=72.0, near=0.1, far=100.0):
    """Blender's viewport projection: ``lens`` on a 72 mm sensor fitted to the larger side."""
    aspect = width / height
    half = sensor / 2 / lens * near  # half the larger side of the near plane
    hx, hy = (half, half / aspect) if width >= height else (half * aspect, half)
    cx, cy = 2 * shift[0] * hx, 2 * shift[1] * hy
    left, right, bottom, top = cx - hx, cx + hx, cy - hy, cy + hy
    p = np.zeros((4, 4))
    p[0, 0], p[0, 2] = 2 * near / (right - left), (right + left) / (right - left)
    p[1, 1], p[1, 2] = 2 * near / (top - bottom), (top + bottom) / (top - bottom)
    p[2, 2], p[2, 3] = -(far + near) / (far - near), -2 * far * near / (far - near)
    p[3, 2] = -1
    return p


@pytest.mark.parametrize(
    "size, shift", [((320, 200), (0, 0)), ((200, 320), (0, 0)), ((300, 300), (0.1, -0.2))]
)
def test_points_land_on_the_same_pixels(size, shift):
    w, h = size
    view = look_at_view((4.0, -7.0, 3.0), (0.5, 0.2, 0.8))
    proj = perspective(35.0, w, h, shift)
    data = view_camera(view.tolist(), proj.tolist(), w, h)
    cam = Camera(data["eye"], data["look_at"], data["up"], data["fov_deg"], w, h, data["shift"])
    rng = np.random.default_rng(7)
    points = rng.uniform(-2, 2, size=(50, 3))
    clip = (proj @ view @ np.c_[points, np.ones(50)].T).T
    ndc = clip[:, :2] / clip[:, 3:4]
    col = (ndc[:, 0] + 1) / 2 * w - 0.5
    row = (1 - ndc[:, 1]) / 2 * h - 0.5
    got_row, got_col = cam.pixel_coords(cam.to_camera(points))
    assert np.allclose(got_row, row, atol=1e-7) and np.allclose(got_col, col, atol=1e-7)


def test_lens_on_the_viewports_72_mm_sensor():
    w, h = 400, 250
    data = view_camera(np.eye(4).tolist(), perspective(50.0, w, h).tolist(), w, h)
    assert math.isclose(data["fov_deg"], math.degrees(2 * math.atan(36 / 50)), rel_tol=1e-12)
    assert data["up"] == [0, 1, 0] and data["look_at"] == [0, 0, -1]


def test_orthographic_views_are_refused():
    ortho = np.diag([0.2, 0.3, -0.01, 1.0])
    with pytest.raises(ValueError, match="orthographic"):
        view_camera(np.eye(4).tolist(), ortho.tolist(), 10, 10)


def test_the_key_changes_with_the_view_and_the_size():
    v, p = np.eye(4), perspective(50.0, 100, 80)
    key = view_key(v.tolist(), p.tolist(), 100, 80)
    assert key == view_key(v.tolist(), p.tolist(), 100, 80)
    moved = v.copy()
    moved[0, 3] = 0.01
    assert key != view_key(moved.tolist(), p.tolist(), 100, 80)
    assert key != view_key(v.tolist(), p.tolist(), 101, 80)
