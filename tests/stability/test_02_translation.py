"""Translation: the scene moved 1e5 and 1e7 units from the origin (docs/stability.md).

At 1e7 a float64 coordinate is rounded to ulp(1e7) = 1.9e-9: a hit point, a normal or a
direction to a light moves by about 1e-9 of the scene's size, so the image may change by about
1e-8 and nothing more: no shadow acne on the floor made of coplanar quads, no light leaking
under the box that stands on it. The floor's colour is derived by hand at every pixel (the
floor point seen, the segment to the light against the box, the paper's Phong).
"""

import numpy as np
import pytest
from stabkit import (
    ALGORITHMS,
    assert_finite,
    box,
    floor_points,
    grid,
    material,
    mesh,
    point_light,
    render,
    scene,
    segment_hits_box,
    transformed,
)

LIGHT = (2.5, -1.5, 1.2)
BOX_LO, BOX_HI = (-0.25, -0.25, 0.0), (0.75, 0.75, 1.0)
KA, KD, GREY = 0.1, 0.8, 0.8


def room():
    gv, gf = grid(8, 2.0)
    bv, bf = box((0.25, 0.25, 0.5), 0.5)  # its bottom face lies on the floor: they touch
    mats = [
        material("floor", (GREY,) * 3, ka=KA, kd=KD),
        material("box", (0.9, 0.4, 0.2), ka=KA, kd=KD),
    ]
    return scene(
        [mesh(gv, gf, 0, "floor"), mesh(bv, bf, 1, "box")],
        mats,
        [point_light(LIGHT)],
        eye=(-1, -4, 2.5),
        look_at=(0, 0, 0.3),
        width=48,
        height=36,
    )


def floor_by_hand(s):
    """Expected colour of every floor pixel: ambient, plus diffuse where the light is seen."""
    p, _ = floor_points(s["camera"])
    light = np.asarray(LIGHT)
    to_l = light - p
    n_dot_l = to_l[..., 2] / np.linalg.norm(to_l, axis=-1)
    lit = ~segment_hits_box(p, np.broadcast_to(light, p.shape), BOX_LO, BOX_HI)
    return GREY * (KA + KD * lit * np.maximum(n_dot_l, 0))


OFFSETS = [(0.0, 0.0, 0.0), (1e5, -7e4, 3e4), (1e7, -7e6, 3e6)]


@pytest.mark.parametrize("offset", OFFSETS, ids=["origin", "1e5", "1e7"])
def test_01_floor_by_hand_far_from_the_origin(offset):
    s = room()
    r = render(transformed(s, offset=offset), "A")
    assert_finite(r)
    floor = (r.polygon_ids >= 0) & (r.polygon_ids < 64)
    expect = floor_by_hand(s)
    got = r.image[..., 0]
    assert floor.sum() > 600
    shadowed = floor & (expect < GREY * KA + 1e-12)
    assert shadowed.sum() > 40  # the box casts a shadow, seen in the image
    np.testing.assert_allclose(got[floor], expect[floor], atol=1e-6)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_02_same_image_at_1e5_and_1e7(algorithm):
    ref = render(room(), algorithm)
    for off in OFFSETS[1:]:
        r = render(transformed(room(), offset=off), algorithm)
        assert_finite(r)
        np.testing.assert_array_equal(r.polygon_ids, ref.polygon_ids)
        np.testing.assert_allclose(r.image, ref.image, atol=1e-6)


def test_03_the_limit_of_float64_lies_beyond_1e11():
    """Pins where translation stops being harmless. Up to 1e11 (ulp 1.5e-5, 4e-6 of the scene)
    the image still agrees within 1e-5; at 1e12 (ulp 1.2e-4) vertices snap to a grid coarse
    enough to move edges across pixel centres: a few pixels at silhouettes and at the shadow's
    edge change by more than 1e-4, and only those
    (no acne, no leak inside the floor or the box)."""
    ref = render(room(), "A")
    r = render(transformed(room(), offset=(1e11, -7e10, 3e10)), "A")
    np.testing.assert_allclose(r.image, ref.image, atol=1e-5)
    r = render(transformed(room(), offset=(1e12, -7e11, 3e11)), "A")
    assert_finite(r)
    # Away from edges the smooth shading moves by about ulp(1e12) / scene size = 3e-5.
    changed = np.abs(r.image - ref.image).max(axis=-1) > 1e-4
    # Pixels next to a jump in the reference image: silhouettes, and the shadow's edge, which
    # moves with the box's edges.
    im = ref.image.max(axis=-1)
    pad = np.pad(im, 1, mode="edge")
    h, w = im.shape
    jump = np.zeros_like(changed)
    for dy, dx in ((0, 1), (2, 1), (1, 0), (1, 2), (0, 0), (0, 2), (2, 0), (2, 2)):
        jump |= np.abs(pad[dy : dy + h, dx : dx + w] - im) > 0.05
    assert changed.any()  # the limit is real
    assert not (changed & ~jump).any()
