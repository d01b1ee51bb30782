"""Scale: one scene scaled by 1e-6 ... 1e6, camera, lights and guard with it (docs/stability.md).

Without reflection and transmission nothing in the paper's model depends on the scene's size
(no fall-off with distance, no absolute tolerance), so the images must agree. With them on,
each child's colour is divided by its distance D, which scales with the scene: for a tree of
depth 2 the image at scale s is L + (I_1 - L) / s, where L is the local colour (the same scene
at depth 1) and I_1 the image at scale 1.
"""

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    assert_finite,
    material,
    mesh,
    point_light,
    quad,
    render,
    scene,
    transformed,
)

import raytree_core
from raytree_core.errors import SceneError

SCALES = (1e-6, 1e-3, 1.0, 1e3, 1e6)


def room(on: bool, depth: int = 2, **extra):
    """A floor, a box face, a mirror standing on the floor and a glass pane in front."""
    mats = [
        material("floor", (0.8, 0.6, 0.4), ka=0.1, kd=0.7),
        material("box", (0.3, 0.5, 0.9), ka=0.1, kd=0.8),
        material("mirror", (1, 1, 1), ks=0.5 if on else 0.0, shininess=50),
        material("glass", (1, 1, 1), kt=0.5 if on else 0.0, ior=1.0),
    ]
    meshes = [
        mesh(quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), mat=0, name="floor"),
        mesh(quad((-0.75, 0.25, 0.5), (0.25, 0, 0), (0, 0, 0.5)), mat=1, name="box"),
        mesh(quad((0.75, 1.5, 0.75), (0.5, 0, 0), (0, 0, 0.75)), mat=2, name="mirror"),
        mesh(quad((0.5, -1.0, 0.5), (0.25, 0, 0), (0, 0, 0.25)), mat=3, name="glass"),
    ]
    return scene(
        meshes,
        mats,
        [point_light((1.5, -2, 3))],
        eye=(0, -4, 1.5),
        look_at=(0, 0, 0.5),
        width=32,
        height=24,
        max_depth=depth if on else 1,
        **extra,
    )


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_01_diffuse_scene_is_the_same_image_at_every_scale(algorithm):
    ref = render(room(on=False), algorithm).image
    assert ref.max() > 0.3  # the scene is lit and seen
    for s in SCALES:
        r = render(transformed(room(on=False), scale=s), algorithm)
        assert_finite(r)
        np.testing.assert_allclose(r.image, ref, rtol=1e-4, atol=1e-4 * ref.max(), err_msg=f"{s}")


@pytest.mark.parametrize("algorithm", ("A", "B"))
def test_02_reflection_and_transmission_follow_one_over_d(algorithm):
    # min_distance scales with the scene (1e-3 of it), so D >= min_distance at every scale and
    # the paper's C = L + ks C_B / D + kt C_C / D holds: the child part scales by 1 / s.
    # (B with the paper's cells, which the geometry alone fixes: the cells across surfaces
    # also split on the trees and on colours, which change with the depth and the scale.)
    def paper(sc):
        return dict(sc, coherence="polygon")

    local = render(paper(room(on=True, depth=1, min_distance=1e-3)), algorithm).image
    local = local.astype(float)
    one = render(paper(room(on=True, min_distance=1e-3)), algorithm).image.astype(float)
    child = one - local
    assert child.max() > 0.1  # reflection and transmission show
    bare = (local == 0).all(axis=-1) & (one > 0).any(axis=-1)  # mirror and glass pixels
    assert bare.sum() >= 10
    for s in SCALES:
        img = render(paper(transformed(room(on=True, min_distance=1e-3), scale=s)), algorithm)
        assert_finite(img)
        im = img.image.astype(float)
        expect = local + child / s
        np.testing.assert_allclose(im, expect, rtol=1e-4, atol=1e-6 * max(1.0, 1 / s))
        # Where the local colour is 0 the whole pixel is the child's: exactly 1 / s of it.
        np.testing.assert_allclose(im[bare] * s, one[bare], rtol=1e-5)


def test_03_b_adaptive_with_one_over_d_stays_finite_at_every_scale():
    # B-adaptive splits cells whose corner colours differ by more than an absolute tolerance;
    # with 1/D on, colours scale with 1/s, so its cells (not its corner rays) change with s.
    for s in SCALES:
        r = render(transformed(room(on=True, min_distance=1e-3), scale=s), "B-adaptive")
        assert_finite(r)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_04_default_guard_is_one_scene_unit_and_caps_small_scenes(algorithm):
    # The default min_distance is 1 scene unit and does not scale: in a scene 1e-3 or 1e-6 the
    # size, every D < 1, so each child is divided by 1, and both small scales give one image,
    # bounded by L + ks * max child + kt * max child <= L + 1 * (max local colour).
    small = [render(transformed(room(on=True), scale=s), algorithm) for s in (1e-6, 1e-3)]
    for r in small:
        assert_finite(r)
    np.testing.assert_allclose(small[0].image, small[1].image, rtol=1e-5, atol=1e-6)
    local = render(room(on=True, depth=1), algorithm).image
    assert small[0].image.max() <= local.max() * (1 + 0.5 + 0.5) + 1e-6
    for s in (1e3, 1e6):
        assert_finite(render(transformed(room(on=True), scale=s), algorithm))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_05_far_beyond_the_issue_1e_minus_150_to_1e100_still_agree(algorithm):
    # Positions are squared (lengths, the sphere test), so float64 holds scenes whose sizes
    # and coordinates stay within 1e-150 .. 1e150; polygons' planes are computed in units of
    # their own size (polygons._planes), so nothing else limits the scale.
    ref = render(room(on=False), algorithm).image
    for s in (1e-150, 1e-100, 1e100, 2**490):
        r = render(transformed(room(on=False), scale=s), algorithm)
        assert r.stats["degenerate_faces_skipped"] == 0
        np.testing.assert_allclose(r.image, ref, rtol=1e-4, atol=1e-4 * ref.max(), err_msg=f"{s}")


@pytest.mark.parametrize(
    "scale, where, what",
    [
        (1e-160, "camera.look_at", "below 1e-150"),
        (1e160, "camera.eye", "beyond +-1e+150"),
    ],
)
def test_06_scales_beyond_float64s_squares_are_refused_in_one_line(scale, where, what):
    with pytest.raises(SceneError) as err:
        raytree_core.load_scene(transformed(room(on=False), scale=scale))
    line = str(err.value)
    assert "\n" not in line and line.startswith(f"{where}: ") and what in line
    s = room(on=False)
    s["meshes"][1]["vertices"][2][0] = 3e150
    with pytest.raises(SceneError, match=r"^meshes\[1\]\.vertices\[2\]: coordinate 3e\+150"):
        raytree_core.load_scene(s)
