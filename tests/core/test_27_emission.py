"""Emissive polygons (raytree_core/shading/emission.py): seen by the camera and in mirrors in
both models; with ``emission_lights`` the paper's flaps, whose light obeys the radiometry of a
Lambertian emitter (irradiance L A cos / d^2 far from it)."""

from __future__ import annotations

import numpy as np
import pytest
from scenekit import material, quad, scene

from raytree_core import SceneError, load_scene, render
from raytree_core.analysis.scenes import cornell_box

GLOW = [2.0, 1.0, 0.5]


def _emitter(z=3.0, half=0.05, mat=1):
    """A small square facing down (normal -z) at height z, centred on the z axis."""
    h = half
    return quad("lamp", [[-h, -h, z], [-h, h, z], [h, h, z], [h, -h, z]], mat)


def _materials(glow_kd=0.0):
    floor = material("floor", color=(1, 1, 1), ka=0.0, kd=1.0)
    floor["albedo"] = [1.0, 1.0, 1.0]
    lamp = material("lamp", ka=0.0, kd=glow_kd)
    lamp.update(emission=GLOW, albedo=[glow_kd] * 3)
    return [floor, lamp]


def _floor():
    return quad("floor", [[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]], 0)


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
def test_01_an_emitter_is_seen_with_its_radiance(shading):
    big = quad("lamp", [[-1, 0, -1], [1, 0, -1], [1, 0, 1], [-1, 0, 1]], 1)
    data = scene([big], _materials(), eye=(0, -3, 0), look_at=(0, 0, 0), shading=shading)
    img = render(load_scene(data), "A").image
    # no light, no ambient, no diffuse part: what the camera sees is the emission itself
    assert np.allclose(img[12, 16], GLOW)


def test_02_an_emitter_is_seen_in_a_mirror():
    mirror = material("mirror", ka=0.0, kd=0.0, ks=1.0)
    mirror.update(albedo=[0, 0, 0], mirror=[1, 1, 1])
    W = 1e4  # a wall so large that every reflected ray meets it
    big = quad("lamp", [[-W, 9, -W], [W, 9, -W], [W, 9, W], [-W, 9, W]], 1)
    floor = quad("floor", [[-9, -9, 0], [9, -9, 0], [9, 9, 0], [-9, 9, 0]], 0)
    data = scene(
        [floor, big],
        [mirror, _materials()[1]],
        eye=(0, -5, 1),
        look_at=(0, 0, -1),
        shading="calibrated",
    )
    res = render(load_scene(data), "A")
    on_floor = res.polygon_ids == 0
    assert on_floor.any()
    # a perfect mirror of weight 1: the floor shows the wall's radiance behind it
    assert np.allclose(res.image[on_floor], GLOW)


def test_03_without_the_option_emission_lights_nothing_and_says_so():
    data = scene([_floor(), _emitter()], _materials(), eye=(0, -6, 4), look_at=(0, 0, 0))
    s = load_scene(data)
    assert s.lights == []
    said = [w for w in s.warnings if "lights nothing" in w]
    assert len(said) == 1 and "'lamp'" in said[0]
    floor = render(s, "A").image[render(s, "A").polygon_ids == 0]
    assert np.all(floor == 0)


def test_04_a_flap_per_side_with_the_power_of_a_lambertian_emitter():
    data = scene([_floor(), _emitter(half=0.5)], _materials(), emission_lights=True)
    s = load_scene(data)
    assert len(s.lights) == 2 and {lt.kind for lt in s.lights} == {"flap"}
    directions = sorted(float(lt.direction[2]) for lt in s.lights)
    assert directions == [-1.0, 1.0]
    # one side of a Lambertian emitter of radiance L and area A emits pi L A watts
    for lt in s.lights:
        assert np.allclose(lt.power, np.pi * np.array(GLOW) * 1.0)
        assert np.allclose(lt.size, [1.0, 1.0])
        assert np.allclose(lt.position, [0, 0, 3], atol=1e-5)  # a hair in front of it
    assert not any("lights nothing" in w for w in s.warnings)


def test_05_the_floor_under_an_emitter_gets_its_far_field_irradiance():
    d, half = 3.0, 0.05
    data = scene(
        [_floor(), _emitter(d, half)],
        _materials(),
        eye=(0, -0.5, 6),
        look_at=(0, 0, 0),
        up=(0, 1, 0),
        fov=20,
        shading="calibrated",
        emission_lights=True,
    )
    res = render(load_scene(data), "A")
    # the pixel at the image centre sees the floor right below the emitter's centre... almost:
    ys, xs = np.nonzero(res.polygon_ids == 0)
    centre = res.image[12, 16]
    assert res.polygon_ids[12, 16] == 0 and len(ys)
    A = (2 * half) ** 2
    # E = L A cos(0) cos(theta) / d^2 on the axis; a white Lambertian floor: L_o = E / pi
    expect = np.array(GLOW) * A / (np.pi * d * d)
    assert centre == pytest.approx(expect, rel=0.02)


def test_06_a_triangle_lights_as_a_rectangle_of_its_area():
    tri = {"name": "t", "vertices": [[0, 0, 3], [0, 2, 3], [1, 0, 3]], "faces": [[0, 1, 2]]}
    tri["material"] = 1
    s = load_scene(scene([_floor(), tri], _materials(), emission_lights=True))
    assert len(s.lights) == 2
    assert float(np.prod(s.lights[0].size)) == pytest.approx(1.0)  # the triangle's area
    assert any("not rectangles" in w and "1 emissive" in w for w in s.warnings)


def test_07_bad_values_are_refused():
    with pytest.raises(SceneError, match="emission_lights"):
        load_scene(scene([_floor()], _materials(), emission_lights="yes"))
    bad = _materials()
    bad[1]["emission"] = [1, -1, 0]
    with pytest.raises(SceneError, match=r"materials\[1\].emission"):
        load_scene(scene([_floor()], bad))


def _emissive_cornell(lights):
    data = cornell_box(48, 36)
    data["materials"].append({"name": "panel", "color": [0, 0, 0], "ka": 0, "kd": 0})
    data["materials"][-1].update(emission=[8.0, 8.0, 8.0], albedo=[0, 0, 0])
    panel = next(m for m in data["meshes"] if m["name"] == "panel")
    panel["material"] = len(data["materials"]) - 1
    data.update(lights=[], ambient=[0, 0, 0], shading="calibrated", emission_lights=lights)
    return data


def test_08_the_cornell_box_is_lit_by_its_ceiling_panel_only_with_the_option():
    dark = render(load_scene(_emissive_cornell(False)), "A")
    lit = render(load_scene(_emissive_cornell(True)), "A")
    floor = dark.polygon_ids == 0
    assert floor.any()
    assert np.all(dark.image[floor] == 0)
    # lit but for the boxes' shadows (hard: the flap's shadow ray goes to its centre)
    assert np.mean(lit.image[floor].mean(axis=-1) > 0.01) > 0.3
    back = lit.polygon_ids == 2  # the back wall faces the panel: lit all over but behind boxes
    assert np.mean(lit.image[back].mean(axis=-1) > 0.01) > 0.9
    # the panel glows to the camera either way (it is seen from below: its front side)
    panel = load_scene(_emissive_cornell(False)).polygons.material == 3
    seen = np.isin(dark.polygon_ids, np.nonzero(panel)[0])
    if seen.any():
        assert np.allclose(dark.image[seen], 8.0)
