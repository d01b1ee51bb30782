"""Image textures: a material's base colour read from an image through the mesh's UV map.

What Blender's Image Texture node does in Cycles (intern/cycles/kernel/device/cpu/image.h,
kernel/svm/image.h), for the Base Color of a Principled BSDF or the Color of a Diffuse BSDF:

* UVs: one (u, v) per face corner (``meshes[i].corner_uvs``), interpolated across the polygon
  at the hit point with the mean value coordinates the smooth normals use (geometry/normals.py;
  barycentric on triangles, bilinear-like on quads, defined for every n-gon).
* Texel centres: texel (i, j) covers u in [i / W, (i + 1) / W) and v in [j / H, (j + 1) / H);
  row 0 is the image's bottom (v = 0), as in Blender's ``Image.pixels``.
* ``Closest``: the texel holding (u W, v H). ``Linear``: bilinear between the four texels
  around (u W - 1/2, v H - 1/2). ``Cubic``: the uniform cubic B-spline over the 4 x 4 texels
  around that point (Cycles' ``interp_cubic``); ``Smart`` is Cubic too, as in Cycles' CPU
  kernel (only Blender's viewport and EEVEE tell them apart).
* Extension: ``REPEAT`` wraps the texel index periodically, ``EXTEND`` clamps it to the edge,
  ``MIRROR`` reflects it (Cycles' ``wrap_mirror``: ... 1 0 | 0 1 ... W-1 | W-1 ...), ``CLIP`` reads
  texels outside the image as black (so Linear fades to black over the last half texel).
* Colour space: an ``sRGB`` image is interpolated as stored and decoded to linear afterwards
  (Cycles keeps 8-bit sRGB images compressed and applies ``color_srgb_to_linear`` after
  ``kernel_tex_image_interp``: svm_image_texture); ``Linear`` and ``Non-Color`` are used as is.
* Alpha is ignored: the Color output is used, and the material's own Alpha input stays what
  the material says (the texture's alpha would need a second texture slot).

The texel multiplies the material's constant colour (paper: ``color``; calibrated: ``albedo``):
the add-on writes the constant of a white base colour, so that the texel is the base colour.
Hits are handled per textured material and per polygon width (a few array operations each),
never per pixel.
"""

from __future__ import annotations

import os
import stat
from dataclasses import dataclass

import numpy as np

from ..errors import SceneError, check_per_corner, shown
from ..geometry.normals import mean_value_coordinates

INTERPOLATIONS = ("Linear", "Closest", "Cubic", "Smart")  # the first is the default
EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")
COLORSPACES = ("sRGB", "Linear", "Non-Color")
# Texels are colours or gains like the materials' (scene.GAIN_LIMIT); the product of a texel and
# a material colour is kept within the same bound, so the ranges of docs/scene-format.md hold.
TEXEL_LIMIT = 1e3
# |u| and |v| at most this: u W is then at most 6.6e10 texels for the widest image (65536),
# exact in float64 to 1e-5 of a texel, and far from int64's range.
UV_LIMIT = 1e6
IMAGE_SIDE_MAX = 65536


@dataclass
class Image:
    name: str
    pixels: np.ndarray  # (H, W, 3) float32, row 0 at v = 0 (the bottom)
    srgb: bool  # interpolated as stored, then decoded (sRGB -> linear)


@dataclass
class Texture:
    image: Image
    interpolation: str
    extension: str


@dataclass
class Textures:
    """The images of a scene and the base-colour texture of each material that has one."""

    images: list[Image]
    by_material: dict[int, Texture]


# ---------------------------------------------------------------- reading the scene's keys


def parse(data: dict, faces: list, face_materials: list, source: str):
    """(Textures or None, corner UVs per mesh (or None), warnings) of a scene's ``images``,
    ``materials[i].base_color_texture`` and ``meshes[i].corner_uvs`` (docs/scene-format.md)."""
    meshes = data.get("meshes")
    uvs = [
        _corner_uvs(m, f, f"meshes[{i}]")
        for i, (m, f) in enumerate(zip(meshes, faces, strict=True))
    ]
    images = _images(data.get("images"), source)
    materials = data.get("materials") or []
    by_material = {}
    for i, m in enumerate(materials):
        if isinstance(m, dict) and "base_color_texture" in m:
            where = f"materials[{i}].base_color_texture"
            by_material[i] = _texture(m["base_color_texture"], images, where)
    warnings = []
    for i, (mats, uv) in enumerate(zip(face_materials, uvs, strict=True)):
        used = sorted(set(mats) & set(by_material))
        if used and uv is None:
            warnings.append(
                f"meshes[{i}] uses the textured materials[{used[0]}] but has no corner_uvs: "
                "the texture is read at UV (0, 0), as Blender does without a UV map"
            )
    if all(uv is None for uv in uvs):
        uvs = None
    return (Textures(images, by_material) if by_material else None), uvs, warnings


def _choice(value, options: tuple, where: str) -> str:
    if not isinstance(value, str) or value not in options:
        raise SceneError(where, f"unknown value {shown(value)} ({', '.join(options)})")
    return value


def _texture(spec, images: list[Image], where: str) -> Texture:
    if not isinstance(spec, dict):
        raise SceneError(where, "expected an object")
    if "image" not in spec:
        raise SceneError(where, "missing required key 'image'")
    ref = spec["image"]
    names = [im.name for im in images]
    if isinstance(ref, str) and ref in names:
        image = images[names.index(ref)]
    elif isinstance(ref, int) and not isinstance(ref, bool) and 0 <= ref < len(images):
        image = images[ref]
    else:
        raise SceneError(
            f"{where}.image", f"{shown(ref)} names no image (the scene has {len(images)})"
        )
    interpolation = _choice(
        spec.get("interpolation", "Linear"), INTERPOLATIONS, f"{where}.interpolation"
    )
    extension = _choice(spec.get("extension", "REPEAT"), EXTENSIONS, f"{where}.extension")
    return Texture(image, interpolation, extension)


def _corner_uvs(mesh, faces: list, where: str) -> np.ndarray | None:
    """A mesh's ``corner_uvs``: one [u, v] per face corner, in the faces' order, or None."""
    if not isinstance(mesh, dict) or "corner_uvs" not in mesh:
        return None
    place = f"{where}.corner_uvs"
    given = mesh["corner_uvs"]
    check_per_corner(given, faces, place, "[u, v] pairs")
    uv = _numbers(given, place)
    if uv.shape != (len(given), 2):
        raise SceneError(place, "expected a list of [u, v] pairs of numbers")
    _bounded(uv, place, -UV_LIMIT, UV_LIMIT)
    return uv


def _numbers(values, where: str) -> np.ndarray:
    """A regular array of JSON numbers (never strings or true), as float64; SceneError
    otherwise. numpy alone would take "1" and true for numbers, so the types are looked at."""
    try:
        items = np.asarray(values, dtype=object)
    except (ValueError, TypeError):
        items = None
    kinds = set(map(type, items.flat)) if items is not None else {list}
    if not kinds or not kinds <= {int, float}:
        raise SceneError(where, "expected a regular array of numbers")
    try:
        return items.astype(np.float64)
    except OverflowError:  # an integer beyond float64
        raise SceneError(where, "a number is beyond float64's range") from None


def _bounded(a: np.ndarray, where: str, lo: float, hi: float) -> None:
    flat = a.reshape(len(a), -1)
    bad = ~(np.isfinite(flat) & (flat >= lo) & (flat <= hi))
    if bad.any():
        at = int(np.argmax(bad.any(axis=1)))
        value = flat[at][bad[at]][0]
        raise SceneError(f"{where}[{at}]", f"{value:g} is out of range ({lo:g} to {hi:g})")


def _images(data, source: str) -> list[Image]:
    if data is None:
        return []
    if not isinstance(data, list):
        raise SceneError("images", "expected a list")
    images = []
    for i, spec in enumerate(data):
        where = f"images[{i}]"
        if not isinstance(spec, dict):
            raise SceneError(where, "expected an object")
        name = spec.get("name", f"image{i}")
        if not isinstance(name, str):
            raise SceneError(f"{where}.name", f"expected a string, got {shown(name)}")
        space = _choice(spec.get("colorspace", "sRGB"), COLORSPACES, f"{where}.colorspace")
        if ("file" in spec) == ("pixels" in spec):
            raise SceneError(where, "needs exactly one of 'file' (a .npy file) or 'pixels'")
        if "file" in spec:
            pixels = _read_npy(spec["file"], source, f"{where}.file")
        else:
            pixels = _inline(spec, f"{where}.pixels")
        images.append(Image(name, _rgb(pixels, where), space == "sRGB"))
    return images


def _inline(spec: dict, where: str) -> np.ndarray:
    """``pixels`` given in the scene: nested [rows][columns][channels] (a numpy array in the
    dict form), or a flat list with ``width`` and ``height``."""
    given = spec["pixels"]
    a = given if isinstance(given, np.ndarray) else _numbers(given, where)
    if a.ndim == 1 and "width" in spec and "height" in spec:
        w, h = spec["width"], spec["height"]
        ok = all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in (w, h))
        if not ok or a.size % (w * h):
            raise SceneError(where, f"{a.size} values do not fill {shown(w)} x {shown(h)} texels")
        a = a.reshape(h, w, a.size // (w * h))
    return a


def _read_npy(path, source: str, where: str) -> np.ndarray:
    """An image saved with numpy.save (.npy, never pickled objects), relative to the scene
    file's folder (the current folder for a scene given as a dict)."""
    if not isinstance(path, str) or not path:
        raise SceneError(where, f"expected a file name, got {shown(path)}")
    base = os.path.dirname(source) if source != "<dict>" else ""
    full = os.path.join(base, path)
    try:
        if not stat.S_ISREG(os.stat(full).st_mode):  # a FIFO would block, a folder fails
            raise SceneError(where, f"{shown(path)} is not a regular file")
        array = np.load(full, allow_pickle=False)
    except OSError as exc:
        raise SceneError(where, f"cannot read {shown(path)} ({exc.strerror})") from None
    except (ValueError, EOFError):
        raise SceneError(where, f"{shown(path)} is not a .npy array file") from None
    if not isinstance(array, np.ndarray):  # a .npz archive holds several arrays
        array.close()
        raise SceneError(where, f"{shown(path)} is not a .npy array file (one array)")
    return array


def _rgb(a: np.ndarray, where: str) -> np.ndarray:
    """(H, W, 3) float32 texels from (H, W) or (H, W, C) with C in 1..4 (alpha dropped);
    8- and 16-bit integers are scaled to [0, 1] as Cycles reads them."""
    if a.dtype.kind not in "fiu" or a.ndim not in (2, 3) or 0 in a.shape:
        raise SceneError(where, f"expected rows x columns (x channels) of numbers, got {a.shape}")
    if a.ndim == 2:
        a = a[:, :, None]
    if a.shape[2] > 4 or max(a.shape[:2]) > IMAGE_SIDE_MAX:
        raise SceneError(where, f"shape {a.shape}: at most 4 channels, {IMAGE_SIDE_MAX} texels")
    rgb = a[:, :, :3] if a.shape[2] >= 3 else a[:, :, :1].repeat(3, axis=2)
    # float32, as Blender and Cycles hold texels: a large image is not copied at float64.
    scale = np.float32(np.iinfo(a.dtype).max if a.dtype.kind == "u" else 1)
    values = rgb.astype(np.float32) / scale
    _bounded(values.reshape(-1, 3), where + " texel", 0.0, TEXEL_LIMIT)
    return values


# ---------------------------------------------------------------- at the hits


def base_color(scene, hits, constant: np.ndarray) -> np.ndarray:
    """(n, 3) colour of each hit: the material's ``constant`` (materials.color or .albedo)
    times its texture's colour at the hit's UV where the material has a texture."""
    colour = constant[hits.material]
    textures = getattr(scene, "textures", None)
    if textures is None:
        return colour
    for m, texture in textures.by_material.items():
        at = np.nonzero(hits.material == m)[0]
        if len(at):
            uv = uv_at(scene.polygons, hits.poly[at], hits.point[at])
            texel = sample(texture, uv)
            colour[at] = np.minimum(colour[at] * texel, TEXEL_LIMIT)
    return colour


def uv_at(polygons, poly: np.ndarray, point: np.ndarray) -> np.ndarray:
    """(n, 2) UVs at points on the planes of polygons ``poly``: the corners' UVs weighted by the
    points' mean value coordinates, one bucket (polygon width) at a time; (0, 0) without UVs."""
    out = np.zeros((len(poly), 2))
    if polygons.uvs is None:
        return out
    bucket_of = polygons.bucket_of[poly]
    for b in np.unique(bucket_of):
        bucket = polygons.buckets[b]
        at = np.nonzero(bucket_of == b)[0]
        p = poly[at]
        lam = mean_value_coordinates(
            bucket.vertices[polygons.slot[p]], point[at], polygons.normal[p]
        )
        # The padding columns repeat the last corner, as the bucket's vertices do.
        col = np.minimum(np.arange(bucket.width)[None, :], (polygons.count[p] - 1)[:, None])
        out[at] = np.einsum("nk,nkj->nj", lam, polygons.uvs[polygons.offsets[p][:, None] + col])
    return out


def sample(texture: Texture, uv: np.ndarray) -> np.ndarray:
    """(n, 3) linear colour of ``texture`` at the UVs (n, 2), as Cycles' image lookup."""
    image = texture.image
    h, w = image.pixels.shape[:2]
    x, y = uv[:, 0] * w, uv[:, 1] * h
    if texture.interpolation == "Closest":
        c = _fetch(image.pixels, np.floor(x), np.floor(y), texture.extension)
    else:  # the taps around (x - 1/2, y - 1/2): 2 x 2 for Linear, 4 x 4 for Cubic and Smart
        fx, fy = np.floor(x - 0.5), np.floor(y - 0.5)
        tx, ty = x - 0.5 - fx, y - 0.5 - fy
        if texture.interpolation == "Linear":
            taps, wx, wy = (0, 1), [1 - tx, tx], [1 - ty, ty]
        else:
            taps, wx, wy = (-1, 0, 1, 2), _bspline(tx), _bspline(ty)
        c = np.zeros((len(uv), 3))
        for j, dy in enumerate(taps):
            for i, dx in enumerate(taps):
                texel = _fetch(image.pixels, fx + dx, fy + dy, texture.extension)
                c += (wx[i] * wy[j])[:, None] * texel
    return srgb_to_linear(c) if image.srgb else c


def _bspline(t: np.ndarray) -> list[np.ndarray]:
    """The uniform cubic B-spline's weights of the taps -1, 0, 1, 2 at fraction t (Cycles'
    SET_CUBIC_SPLINE_WEIGHTS; they sum to 1 and reproduce linear ramps)."""
    return [
        (((-1 / 6) * t + 0.5) * t - 0.5) * t + 1 / 6,
        ((0.5 * t - 1.0) * t) * t + 2 / 3,
        ((-0.5 * t + 0.5) * t + 0.5) * t + 1 / 6,
        (1 / 6) * t * t * t,
    ]


def _fetch(pixels: np.ndarray, ix: np.ndarray, iy: np.ndarray, extension: str) -> np.ndarray:
    """(n, 3) texels at integer indices (as floats) under Blender's extension modes."""
    h, w = pixels.shape[:2]
    ix, iy = ix.astype(np.int64), iy.astype(np.int64)
    inside = None
    if extension == "REPEAT":
        ix, iy = ix % w, iy % h
    elif extension == "MIRROR":
        ix, iy = _mirror(ix, w), _mirror(iy, h)
    else:  # EXTEND clamps; CLIP reads black outside (the clamped index is then unused)
        if extension == "CLIP":
            inside = (ix >= 0) & (ix < w) & (iy >= 0) & (iy < h)
        ix, iy = np.clip(ix, 0, w - 1), np.clip(iy, 0, h - 1)
    texel = pixels[iy, ix].astype(np.float64)
    if inside is not None:
        texel[~inside] = 0.0
    return texel


def _mirror(i: np.ndarray, n: int) -> np.ndarray:
    """Cycles' wrap_mirror: the index reflected at both edges, each edge texel repeated."""
    m = np.abs(i + (i < 0)) % (2 * n)
    return np.where(m >= n, 2 * n - m - 1, m)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function inverted (Cycles' color_srgb_to_linear; negatives to 0)."""
    c = np.asarray(c, dtype=np.float64)
    low = np.where(c < 0, 0.0, c / 12.92)
    return np.where(c < 0.04045, low, ((np.maximum(c, 0.04045) + 0.055) / 1.055) ** 2.4)
