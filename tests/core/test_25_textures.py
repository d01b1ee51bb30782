"""Image textures (shading/textures.py): Blender's Image Texture node as Cycles samples it.

What a correct program must show, every value worked by hand: on a 2 x 2 image, Closest reads
the texel under (u W, v H) and Linear blends the four around (u W - 1/2, v H - 1/2); REPEAT,
EXTEND, CLIP and MIRROR send outside indices where Blender does; an sRGB image is interpolated
as stored and decoded afterwards; UVs across a (concave) n-gon and across the triangles of a
split non-planar quad reproduce a linear UV map exactly; a textured plane renders its texels
in both shading models; bad keys are one-line SceneErrors.
"""

import json

import numpy as np
import pytest
from scenekit import material, scene

from raytree_core import SceneError, load_scene, render
from raytree_core.geometry.polygons import Polygons
from raytree_core.shading.textures import Image, Texture, sample, srgb_to_linear, uv_at

# Row 0 is the bottom (v = 0): A bottom-left, B bottom-right, C top-left, D top-right.
A, B, C, D = 0.0, 1.0, 0.5, 0.25
GREY = np.array([[[A] * 3, [B] * 3], [[C] * 3, [D] * 3]], dtype=np.float32)


def lookup(uv, interpolation="Closest", extension="REPEAT", pixels=GREY, srgb=False):
    texture = Texture(Image("t", pixels, srgb), interpolation, extension)
    return sample(texture, np.array(uv, dtype=np.float64).reshape(-1, 2))[:, 0]


def test_01_closest_reads_the_texel_under_the_uv():
    got = lookup([(0.25, 0.25), (0.75, 0.25), (0.25, 0.75), (0.9, 0.9), (0.5, 0.5)])
    assert got.tolist() == [A, B, C, D, D]  # u = 0.5 is the start of column 1


@pytest.mark.parametrize(
    "extension, expected",
    [
        # u = -0.25, 1.25, 1.75, -0.75 at v = 0.25: texel columns -1, 2, 3, -2
        ("REPEAT", [B, A, B, A]),
        ("EXTEND", [A, B, B, A]),
        ("CLIP", [0.0, 0.0, 0.0, 0.0]),
        ("MIRROR", [A, B, A, B]),  # ... 1 0 | 0 1 | 1 0 ...
    ],
)
def test_02_closest_outside_the_image_by_extension(extension, expected):
    got = lookup([(-0.25, 0.25), (1.25, 0.25), (1.75, 0.25), (-0.75, 0.25)], "Closest", extension)
    assert got.tolist() == expected


def test_03_linear_blends_the_four_texels_around_the_uv():
    got = lookup([(0.25, 0.25), (0.5, 0.25), (0.5, 0.5), (0.375, 0.25)], "Linear", "EXTEND")
    # on texel A's centre; halfway between A and B; the mean of all four; a quarter to B
    assert got == pytest.approx([A, 0.5 * (A + B), (A + B + C + D) / 4, 0.75 * A + 0.25 * B])


@pytest.mark.parametrize(
    "extension, expected",
    [
        # u = 0 at v = 0.75: halfway between texel column -1 and column 0 of the top row
        ("REPEAT", 0.5 * (D + C)),
        ("EXTEND", C),
        ("CLIP", 0.5 * C),  # the texel outside reads black
        ("MIRROR", C),
    ],
)
def test_04_linear_at_the_edge_by_extension(extension, expected):
    assert lookup([(0.0, 0.75)], "Linear", extension)[0] == pytest.approx(expected)


def test_05_cubic_is_the_b_spline_of_the_four_taps_around_and_smart_is_cubic():
    # A 4 x 1 row 0 1 0 0 (REPEAT): at the centre of texel 1 the B-spline weights of the taps
    # 0, 1, 2, 3 are 1/6, 2/3, 1/6, 0, so the value is 2/3 (Linear would give 1); halfway
    # between texels 1 and 2 (t = 1/2) they are 1/48, 23/48, 23/48, 1/48: 23/48.
    row = np.array([[[0.0] * 3, [1.0] * 3, [0.0] * 3, [0.0] * 3]], dtype=np.float32)
    uv = [(1.5 / 4, 0.5), (2 / 4, 0.5)]
    assert lookup(uv, "Cubic", "REPEAT", row) == pytest.approx([2 / 3, 23 / 48])
    assert lookup(uv, "Smart", "REPEAT", row) == pytest.approx([2 / 3, 23 / 48])
    # A linear ramp away from the edges is reproduced exactly (B-splines reproduce lines).
    ramp = np.arange(8, dtype=np.float32)[None, :, None].repeat(3, axis=2)
    u = np.array([0.3, 0.45, 0.6])
    got = lookup(np.column_stack([u, np.full(3, 0.5)]), "Cubic", "EXTEND", ramp)
    assert got == pytest.approx(u * 8 - 0.5)


def test_06_srgb_decode_of_known_bytes():
    # IEC 61966-2-1: 128/255 -> 0.2158605, 10/255 -> (10/255)/12.92, 255 -> 1
    assert srgb_to_linear(np.array([0.0, 10 / 255, 128 / 255, 1.0])) == pytest.approx(
        [0.0, 10 / 255 / 12.92, 0.2158605, 1.0], rel=1e-6
    )


def test_07_an_srgb_image_is_interpolated_before_it_is_decoded():
    # Bytes 0 and 255 side by side, halfway: the stored value 0.5 decoded (0.2140), not the
    # mean 0.5 of the decoded ends (Cycles: interp, then color_srgb_to_linear).
    pixels = np.array([[[0.0] * 3, [1.0] * 3]], dtype=np.float32)
    got = lookup([(0.5, 0.5)], "Linear", "EXTEND", pixels, srgb=True)[0]
    assert got == pytest.approx(((0.5 + 0.055) / 1.055) ** 2.4, rel=1e-6)


def test_08_uvs_across_a_concave_ngon_reproduce_a_linear_map():
    # A concave hexagon in the plane z = 1 with UVs u = 0.2 x + 0.1, v = 0.3 y - 0.05 x + 0.5:
    # mean value coordinates reproduce linear functions, so every inside point gets them.
    xy = np.array([[0, 0], [4, 0], [4, 3], [2, 1.2], [0, 3], [-1, 1.5]], dtype=np.float64)
    verts = np.column_stack([xy, np.ones(len(xy))])
    uvs = np.column_stack([0.2 * xy[:, 0] + 0.1, 0.3 * xy[:, 1] - 0.05 * xy[:, 0] + 0.5])
    polys = Polygons.from_meshes([verts], [[list(range(6))]], [[0]], uvs=[uvs])
    pts = np.array([[1, 0.5, 1], [3.5, 2.0, 1], [0.2, 2.5, 1], [-0.5, 1.5, 1.0]])
    got = uv_at(polys, np.zeros(len(pts), dtype=np.int64), pts)
    expected = np.column_stack([0.2 * pts[:, 0] + 0.1, 0.3 * pts[:, 1] - 0.05 * pts[:, 0] + 0.5])
    assert got == pytest.approx(expected, abs=1e-12)


def test_09_a_split_non_planar_quad_keeps_its_corners_uvs():
    # Lifting one corner by 0.5 splits the quad into two triangles; UVs u = x / 2, v = y / 2
    # follow the corners, so a point on either triangle still reads (x / 2, y / 2).
    verts = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0.5], [0, 2, 0]], dtype=np.float64)
    uvs = verts[:, :2] / 2
    polys = Polygons.from_meshes([verts], [[[0, 1, 2, 3]]], [[0]], uvs=[uvs])
    assert polys.n_split == 1 and len(polys) == 2
    for p in range(2):
        tri = polys.polygon_vertices(p)
        point = tri.mean(axis=0)  # the centroid of each triangle lies on it
        got = uv_at(polys, np.array([p]), point[None, :])
        assert got[0] == pytest.approx(point[:2] / 2, abs=1e-12)


def textured_plane(shading, colorspace="Non-Color"):
    """A 2 x 2 plane seen straight from above, filling the view; UV (0, 0) at (-1, -1)."""
    pixels = [[[0.9, 0.1, 0.1], [0.1, 0.9, 0.1]], [[0.1, 0.1, 0.9], [0.7, 0.7, 0.2]]]
    mesh = {
        "vertices": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
        "faces": [[0, 1, 2, 3]],
        "corner_uvs": [[0, 0], [1, 0], [1, 1], [0, 1]],
    }
    mat = material(color=(1, 1, 1), ka=1.0, kd=0.0)
    mat["albedo"] = [1.0, 1.0, 1.0]
    mat["base_color_texture"] = {"image": "checker", "interpolation": "Closest"}
    s = scene(
        [mesh],
        [mat],
        eye=(0, 0, 3),
        look_at=(0, 0, 0),
        up=(0, 1, 0),
        fov=30,
        width=20,
        height=20,
        ambient=(0.5, 0.5, 0.5),
        shading=shading,
    )
    s["images"] = [{"name": "checker", "pixels": pixels, "colorspace": colorspace}]
    return s, np.array(pixels)


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
def test_10_a_textured_plane_renders_its_texels(shading):
    # Ambient only: paper ka Ia color texel, calibrated albedo texel ambient; both 0.5 texel.
    s, texels = textured_plane(shading)
    image = render(load_scene(s), "A").image
    # The image's top-left quarter is x < 0, y > 0: u < 0.5, v > 0.5, texel row 1, column 0.
    quarters = {(5, 5): texels[1, 0], (5, 14): texels[1, 1], (14, 5): texels[0, 0]}
    quarters[(14, 14)] = texels[0, 1]
    for (row, col), texel in quarters.items():
        assert image[row, col] == pytest.approx(0.5 * texel, rel=1e-6)


def test_11_an_image_file_beside_the_scene_is_read(tmp_path):
    s, texels = textured_plane("paper", colorspace="sRGB")
    np.save(tmp_path / "checker.npy", (texels * 255).round().astype(np.uint8))
    s["images"] = [{"name": "checker", "file": "checker.npy"}]  # sRGB by default
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(s))
    image = render(load_scene(path), "A").image
    expected = 0.5 * srgb_to_linear((texels[0, 0] * 255).round() / 255)
    assert image[14, 5] == pytest.approx(expected, rel=1e-5)


@pytest.mark.parametrize(
    "write",
    [
        lambda path: np.savez(path, a=np.zeros((2, 2))),
        lambda path: path.write_text("not an array"),
        lambda path: np.save(path, np.array([{"a": 1}], dtype=object), allow_pickle=True),
        lambda path: np.save(path, np.zeros((2, 2, 5))),
        lambda path: np.save(path, np.full((2, 2, 3), np.nan)),
        lambda path: np.save(path, np.zeros((2, 2, 3), dtype=bool)),
        lambda path: path.mkdir(),
    ],
)
def test_11b_a_bad_image_file_is_a_one_line_scene_error(tmp_path, write):
    s, _ = textured_plane("paper")
    write(tmp_path / "image.npy")
    s["images"] = [{"name": "checker", "file": "image.npy"}]
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(s))
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    line = str(caught.value)
    assert "images[0]" in line and "\n" not in line


def test_12_scenes_without_textures_carry_none():
    s, _ = textured_plane("paper")
    del s["materials"][0]["base_color_texture"]
    loaded = load_scene(s)
    assert loaded.textures is None


@pytest.mark.parametrize(
    "change, place",
    [
        (lambda s: s["images"][0].update(pixels=[[1, "x"]]), "images[0].pixels"),
        (lambda s: s["images"][0].update(pixels=[[[2000.0] * 3]]), "images[0] texel"),
        (lambda s: s["images"][0].update(colorspace="Filmic"), "images[0].colorspace"),
        (lambda s: s["images"][0].update(file="gone.npy"), "images[0]"),
        (
            lambda s: s["images"][0].pop("pixels") and s["images"][0].update(file="gone.npy"),
            "images[0].file",
        ),
        (
            lambda s: s["materials"][0]["base_color_texture"].update(image="nope"),
            "materials[0].base_color_texture.image",
        ),
        (
            lambda s: s["materials"][0]["base_color_texture"].update(extension="WRAP"),
            "materials[0].base_color_texture.extension",
        ),
        (
            lambda s: s["materials"][0]["base_color_texture"].update(interpolation=3),
            "materials[0].base_color_texture.interpolation",
        ),
        (lambda s: s["meshes"][0].update(corner_uvs=[[0, 0]]), "meshes[0].corner_uvs"),
        (lambda s: s["meshes"][0]["corner_uvs"].__setitem__(2, [1, True]), "meshes[0].corner_uvs"),
        (
            lambda s: s["meshes"][0]["corner_uvs"].__setitem__(2, [1e7, 0]),
            "meshes[0].corner_uvs[2]",
        ),
    ],
)
def test_13_bad_texture_keys_are_one_line_scene_errors(change, place):
    s, _ = textured_plane("paper")
    change(s)
    with pytest.raises(SceneError) as caught:
        load_scene(s)
    line = str(caught.value)
    assert place in line and "\n" not in line


def test_14_a_textured_mesh_without_uvs_warns_and_reads_uv_zero():
    s, texels = textured_plane("paper")
    del s["meshes"][0]["corner_uvs"]
    loaded = load_scene(s)
    assert any("corner_uvs" in w for w in loaded.warnings)
    image = render(loaded, "A").image
    assert image[5, 5] == pytest.approx(0.5 * texels[0, 0], rel=1e-6)
