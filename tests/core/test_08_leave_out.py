"""Work for a part of the model that the scene does not use is never done."""

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

import raytree_core.shading.lights as lights_module
from raytree_core import render

FLOOR = quad("floor", [(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)])
BOX_TOP = quad("top", [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)], 1)


def spec(m0, m1, lights):
    return scene([FLOOR, BOX_TOP], [m0, m1], lights, width=24, height=18)


def test_01_diffuse_scene_shoots_no_secondary_rays():
    s = render(spec(material(), material(), [point_light((0, 0, 5))]))
    assert s.stats["rays"]["reflected"] == 0
    assert s.stats["rays"]["transmitted"] == 0
    assert s.stats["rays"]["shadow"] > 0


def test_02_reflection_only_scene_shoots_no_transmitted_rays():
    s = render(spec(material(ks=0.5), material(), [point_light((0, 0, 5))]))
    assert s.stats["rays"]["reflected"] > 0
    assert s.stats["rays"]["transmitted"] == 0


def test_03_transmission_only_scene_shoots_no_reflected_rays():
    s = render(spec(material(), material(kt=0.5), [point_light((0, 0, 5))]))
    assert s.stats["rays"]["reflected"] == 0
    assert s.stats["rays"]["transmitted"] > 0


def test_04_no_shadow_ray_outside_a_beam_or_behind_the_surface():
    away = {"type": "spot", "position": [0, 0, 3], "direction": [0, 0, 1], "angle_deg": 30}
    below = point_light((0, 0, -3))  # lights the floor's back, which the camera does not see
    outside = {
        "type": "flap",
        "position": [0, 0, 3],
        "direction": [0, 0, -1],
        "up": [0, 1, 0],
        "size": [0.01, 0.01],
    }
    s = render(spec(material(), material(), [away, below]))
    assert s.stats["rays"]["shadow"] == 0
    assert not s.image.any()
    # a thin flap over the box's centre: shadow rays only for the points inside its prism
    s = render(spec(material(), material(), [outside]))
    assert 0 <= s.stats["rays"]["shadow"] <= 4


def test_05_no_beam_test_without_spots_or_flaps(monkeypatch):
    def forbidden(*args, **kwargs):
        raise AssertionError("a cone test ran in a scene without spots")

    monkeypatch.setattr(lights_module, "spot_edge", forbidden)
    monkeypatch.setattr(lights_module.Light, "beam", forbidden)
    s = render(spec(material(), material(), [point_light((0, 0, 5)), point_light((2, 0, 5))]))
    assert s.stats["rays"]["shadow"] > 0


def test_06_unlit_material_casts_no_shadow_ray():
    # kd = ks = 0: a light adds nothing, so no shadow ray is cast for it
    s = render(spec(material(kd=0, ka=1), material(kd=0, ka=1), [point_light((0, 0, 5))]))
    assert s.stats["rays"]["shadow"] == 0


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_07_depth_one_is_the_primary_hit_alone(depth):
    s = render(spec(material(ks=0.5), material(ks=0.5), []) | {"max_depth": depth})
    prim = s.stats["rays"]["primary"]
    if depth == 1:
        assert s.stats["rays"]["reflected"] == 0
    else:
        assert s.stats["rays"]["reflected"] >= prim
    assert np.isfinite(s.image).all()
