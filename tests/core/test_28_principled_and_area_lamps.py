"""The calibrated model's Principled BSDF lobes (shading/principled.py) and its k x k area-lamp
shadow rays (calibrated.area_samples): what a correct microfacet model and a correct sampled
rectangle must show, independently of the code's own numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from raytree_core import load_scene, render
from raytree_core.shading import principled

GRID = np.linspace(0.0, 1.0, principled.N_MU)


def _lobes(version=2, roughness=0.5, f0=(0.04,) * 3, ior=1.5, multiscatter=True, **extra):
    class M:
        pass

    m = M()
    entry = dict(version=version, roughness=roughness, specular=1.0, f0=np.array(f0), ior=ior)
    entry.update(multiscatter=multiscatter, **extra)
    m.principled = [entry]
    return principled.build(m)


def _hemisphere(n=200):
    """Directions over the upper hemisphere (z up) with their solid angles (midpoint rule in
    cos theta and phi: equal-area cells)."""
    c = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    cz, ph = np.meshgrid(c, phi, indexing="ij")
    s = np.sqrt(1 - cz**2)
    d = np.stack([s * np.cos(ph), s * np.sin(ph), cz], axis=-1).reshape(-1, 3)
    return d, 2 * np.pi / (n * 2 * n)


def _albedo(lb, mu, version=2):
    L, dw = _hemisphere()
    n = len(L)
    V = np.tile([math.sqrt(1 - mu * mu), 0.0, mu], (n, 1))
    N = np.tile([0.0, 0.0, 1.0], (n, 1))
    spec, _ = principled.reflected(lb, np.zeros(n, dtype=np.int64), N, V, L, L[:, 2])
    return spec.sum(axis=0) * dw


def test_energy_table_matches_cycles_shipped_table():
    # Cycles' scene/shader.tables: ggx_E(roughness 0.5, mu 1) = 0.91528, ggx_Eavg(1) = 0.40914.
    E, _, _ = principled._lobe_tables(0.25, 1.5)
    assert E[-1] == pytest.approx(0.91528, abs=2e-3)
    assert principled._lobe_tables(1.0, 1.5)[2] == pytest.approx(0.40914, abs=2e-3)


@pytest.mark.parametrize("roughness", [0.3, 0.5, 0.8])
@pytest.mark.parametrize("mu", [0.3, 0.7, 1.0])
def test_multiscatter_white_lobe_reflects_all_light(roughness, mu):
    # f0 = 1: F = 1 at every angle, so the energy-preserving lobe's albedo is exactly 1 and the
    # single-scatter lobe's is E(mu) < 1.
    white = _lobes(roughness=roughness, f0=(1, 1, 1))
    assert _albedo(white, mu) == pytest.approx([1.0] * 3, abs=0.01)
    single = _albedo(_lobes(roughness=roughness, f0=(1, 1, 1), multiscatter=False), mu)
    assert np.all(single < 0.995) and np.all(single > 0.4)


def test_layered_base_and_specular_do_not_create_energy():
    # v2: the specular layer's albedo plus the layered white diffuse base stays at most 1, and
    # the base loses about what the layer reflects.
    lb = _lobes()
    for mu in (0.2, 0.5, 0.9):
        spec = _albedo(lb, mu)
        base = principled.diffuse_layer(lb, np.array([0]), np.array([mu]))[0]
        assert np.all(spec + base <= 1.0 + 1e-3), (mu, spec, base)
        assert np.all(spec + base >= 0.97), (mu, spec, base)


def test_v1_lobe_is_reciprocal():
    # Principled v1 without multiscatter: f(V, L) = f(L, V) (separable G, F at V.H = L.H).
    lb = _lobes(version=1, roughness=0.4, f0=(0.04, 0.05, 0.06), multiscatter=False)
    rng = np.random.default_rng(3)
    a = rng.normal(size=(50, 3))
    b = rng.normal(size=(50, 3))
    a[:, 2], b[:, 2] = np.abs(a[:, 2]) + 0.1, np.abs(b[:, 2]) + 0.1
    a /= np.linalg.norm(a, axis=1)[:, None]
    b /= np.linalg.norm(b, axis=1)[:, None]
    N = np.tile([0.0, 0.0, 1.0], (50, 1))
    m = np.zeros(50, dtype=np.int64)
    f_ab = principled.reflected(lb, m, N, a, b, b[:, 2])[0] / b[:, 2:3]
    f_ba = principled.reflected(lb, m, N, b, a, a[:, 2])[0] / a[:, 2:3]
    np.testing.assert_allclose(f_ab, f_ba, rtol=1e-9)


# ---------------------------------------------------------------- scenes


def _floor_scene(material, lights, eye=(0.0, -3.0, 2.0), size=48, up=(0, 0, 1)):
    return {
        "format": "raytree-scene",
        "version": 1,
        "shading": "calibrated",
        "camera": {
            "eye": list(eye),
            "look_at": [0.0, 0.0, 0.0],
            "up": list(up),
            "fov_deg": 60.0,
            "width": size,
            "height": size,
        },
        "materials": [material],
        "meshes": [
            {
                "vertices": [[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]],
                "faces": [[0, 1, 2, 3]],
                "material": 0,
            }
        ],
        "lights": lights,
        "background": [0, 0, 0],
        "ambient": [0, 0, 0],
        "max_depth": 1,
    }


def test_highlight_peaks_where_the_lamp_is_mirrored():
    # A glossy floor seen from (0, -3, 2) under a lamp at (0, 1, 2), both 2 m up: the lamp's
    # mirror image is seen at the floor point halfway between them, y = -1.
    spec = {"version": 2, "roughness": 0.2, "f0": [0.04] * 3, "ior": 1.5, "multiscatter": True}
    mat = {"name": "gloss", "albedo": [0, 0, 0], "principled": spec}
    lamp = {"type": "point", "position": [0, 1, 2], "power_w": 1000}
    scene = load_scene(_floor_scene(mat, [lamp], size=64))
    img = render(scene, "A").image
    r, c = np.unravel_index(np.argmax(img[..., 1]), img.shape[:2])
    cam = scene.camera
    # The floor point the brightest pixel sees, by the camera's own rays.
    origin, direction = np.asarray(cam.eye, float), cam.directions(np.array([r]), np.array([c]))[0]
    hit = origin - direction * origin[2] / direction[2]
    assert abs(hit[0]) < 0.1 and abs(hit[1] - (-1.0)) < 0.15, hit
    assert img[..., 1].max() > 10 * np.median(img[..., 1])


def _rectangle_irradiance(power, w, h, d):
    """Irradiance at distance d on the axis of a w x h lamp of radiance P / (pi A) facing a
    parallel receiver: pi L times the form factor, four corner rectangles of (w/2, h/2)
    (F = 1/(2 pi) [A/sqrt(1+A^2) atan(B/sqrt(1+A^2)) + B/sqrt(1+B^2) atan(A/sqrt(1+B^2))])."""
    a, b = w / 2 / d, h / 2 / d
    f = (
        a / math.sqrt(1 + a * a) * math.atan(b / math.sqrt(1 + a * a))
        + b / math.sqrt(1 + b * b) * math.atan(a / math.sqrt(1 + b * b))
    ) / (2 * math.pi)
    radiance = power / (math.pi * w * h)
    return math.pi * radiance * 4 * f


def _centre_pixel_errors(shape, reference, ks=(1, 2, 4, 8, 16)):
    """Relative errors of the floor's centre pixel under a 2 m x 1 m lamp 0.5 m above it,
    looked at from straight above, at each k."""
    albedo = 0.5
    w, h, d, power = 2.0, 1.0, 0.5, 100.0
    expect = albedo / math.pi * reference(power, w, h, d)
    errors = []
    for k in ks:
        lamp = {
            "type": "flap", "position": [0, 0, d], "direction": [0, 0, -1], "up": [0, 1, 0],
            "size": [w, h], "power_w": power, "samples": k, "shape": shape,
        }  # fmt: skip
        mat = {"name": "white", "albedo": [albedo] * 3}
        scene = load_scene(_floor_scene(mat, [lamp], eye=(0, 0, 0.4), size=9, up=(0, 1, 0)))
        got = float(render(scene, "A").image[4, 4, 0])
        errors.append(abs(got - expect) / expect)
    return errors


def test_area_lamp_cells_converge_to_the_rectangles_irradiance():
    # The floor's centre converges to albedo / pi x the closed-form near-field irradiance as k
    # grows; the point-lamp far field (k = 1) is far off this close.
    errors = _centre_pixel_errors("rectangle", _rectangle_irradiance)
    assert all(b < a for a, b in zip(errors, errors[1:], strict=False)), errors
    assert errors[0] > 0.3 and errors[-1] < 0.01, errors


def test_elliptical_lamp_cells_converge_to_the_ellipses_irradiance():
    # A disc or ellipse: the cells weighed by their share inside it converge too (not
    # monotonically at this symmetric point: some grids fit the ellipse by luck).
    errors = _centre_pixel_errors("ellipse", _ellipse_irradiance)
    assert errors[0] > 0.3 and max(errors[2:]) < 0.01 and errors[-1] < errors[1], errors


def test_one_sample_is_the_lamp_itself():
    from raytree_core.shading.calibrated import area_samples
    from raytree_core.shading.lights import Light

    lamp = Light.flap([0, 0, 1], [1, 1, 1], [0, 0, -1], [0, 1, 0], [2, 1])
    lamp.power = np.ones(3)
    assert area_samples(lamp) == [lamp]
    lamp.samples = 3
    cells = area_samples(lamp)
    assert len(cells) == 9
    np.testing.assert_allclose(sum(c.power for c in cells), lamp.power)
    centre = np.mean([c.position for c in cells], axis=0)
    np.testing.assert_allclose(centre, lamp.position, atol=1e-12)


def _ellipse_irradiance(power, w, h, d, n=2000):
    """The same for an elliptical lamp of area pi w h / 4, by a fine polar quadrature."""
    r = (np.arange(n) + 0.5) / n
    t = (np.arange(n) + 0.5) / n * 2 * np.pi
    rr, tt = np.meshgrid(r, t, indexing="ij")
    x, y = rr * np.cos(tt) * w / 2, rr * np.sin(tt) * h / 2
    dA = rr * (1.0 / n) * (2 * np.pi / n) * (w / 2) * (h / 2)
    radiance = power / (math.pi * math.pi * w * h / 4)
    dist2 = x * x + y * y + d * d
    return float(np.sum(radiance * d * d / dist2**2 * dA))


@pytest.mark.parametrize(
    "edge",
    [
        dict(roughness=0.0, ior=1e3, f0=[1, 1, 1]),
        dict(roughness=1.0, ior=1e-3, f0=[0, 0, 0]),
        dict(roughness=1e-4, ior=1.0, specular=1e3, metallic=1e3, metal_f0=[1, 1, 1]),
        dict(roughness=0.5, ior=1.5, multiscatter=False, metal_f82=[0, 0, 0]),
    ],
)
@pytest.mark.parametrize("version", [1, 2])
def test_principled_values_at_the_edges_render_without_warnings(edge, version):
    import warnings

    spec = {"version": version, "f0": [0.04] * 3, "multiscatter": True, **edge}
    mat = {"name": "edge", "albedo": [0.5] * 3, "principled": spec}
    lamp = {"type": "point", "position": [0, 1, 2], "power_w": 1000}
    scene = load_scene(_floor_scene(mat, [lamp], size=16))
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise", divide="raise"):
        warnings.simplefilter("error")
        image = render(scene, "A").image
    assert np.all(np.isfinite(image)) and np.all(image >= 0)
