"""Precision: the core computes in float64 only; it has no float32 mode, so the suite runs in
one precision (docs/stability.md). The image is handed out as float32, and values beyond
float32's range are counted (test_10_lights.test_09)."""

import numpy as np
from stabkit import material, mesh, point_light, quad, render, scene

import raytree_core
from raytree_core.geometry.rays import Rays


def test_01_geometry_rays_and_camera_are_float64_and_the_image_float32():
    s = scene(
        [mesh(quad((0, 0, 0), (1, 0, 0), (0, 0, 1)))],
        [material(kd=1.0)],
        [point_light((0, -3, 2))],
    )
    sc = raytree_core.load_scene(s)
    assert sc.polygons.vertices.dtype == np.float64
    assert sc.polygons.normal.dtype == np.float64
    assert sc.camera.directions(np.array([0]), np.array([0])).dtype == np.float64
    r = Rays.make(np.zeros(3), np.array([[0.0, 1.0, 0.0]], dtype=np.float32))
    assert r.direction.dtype == np.float64 and r.origin.dtype == np.float64  # promoted
    out = render(s)
    assert out.image.dtype == np.float32
    assert out.image.max() > 0
