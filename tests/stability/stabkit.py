"""Scene builders and helpers shared by the stability suite (docs/stability.md), imported as
`stabkit` (not from conftest: another folder's conftest may hold that name first).

Every scene is built in code; every expected value in the tests is derived independently of the
renderer (by hand, by symmetry, in exact rational arithmetic, or by comparing a scene with its
own translated or scaled copy), never copied from the renderer's output.
"""

from __future__ import annotations

import copy
import math

import numpy as np

import raytree_core
from raytree_core.analysis.scenes import camera_json, material_json, scene_json

ALGORITHMS = ("A", "B", "B-adaptive")
EPS = float(np.finfo(np.float64).eps)


def material(
    name="m", color=(0.8, 0.8, 0.8), ka=0.0, kd=0.0, ks=0.0, shininess=10.0, kt=0.0, ior=1.0
):
    return material_json(name, list(color), ka, kd, ks, shininess, kt, ior)


def quad(center, u, v):
    """The square/rectangle center +- u +- v, counter-clockwise seen from u x v."""
    c, u, v = (np.asarray(a, dtype=float) for a in (center, u, v))
    return [list(c - u - v), list(c + u - v), list(c + u + v), list(c - u + v)]


def mesh(vertices, faces=None, mat=0, name="mesh"):
    vertices = [list(map(float, p)) for p in vertices]
    if faces is None:
        faces = [list(range(len(vertices)))]
    return {"name": name, "vertices": vertices, "faces": [list(f) for f in faces], "material": mat}


def scene(
    meshes,
    materials,
    lights=(),
    eye=(0, -5, 0),
    look_at=(0, 0, 0),
    up=(0, 0, 1),
    fov=60.0,
    width=32,
    height=24,
    ambient=(1, 1, 1),
    max_depth=1,
    **extra,
):
    s = scene_json(
        camera_json(
            list(map(float, eye)),
            list(map(float, look_at)),
            list(map(float, up)),
            float(fov),
            int(width),
            int(height),
        ),
        list(materials),
        list(meshes),
        list(lights),
        background=[0.0, 0.0, 0.0],
        ambient=list(map(float, ambient)),
        max_depth=int(max_depth),
    )
    s.update(extra)
    return s


def point_light(position, intensity=1.0, color=(1, 1, 1)):
    return {
        "type": "point",
        "position": list(map(float, position)),
        "color": list(color),
        "intensity": float(intensity),
    }


def transformed(s: dict, scale: float = 1.0, offset=(0.0, 0.0, 0.0)) -> dict:
    """The same scene with every position multiplied by ``scale`` then moved by ``offset``:
    vertices, the camera's eye and target, the lights' positions and a flap's size."""
    out = copy.deepcopy(s)
    off = np.asarray(offset, dtype=float)

    def tf(p):
        return list(np.asarray(p, dtype=float) * scale + off)

    for m in out["meshes"]:
        m["vertices"] = [tf(p) for p in m["vertices"]]
    out["camera"]["eye"] = tf(out["camera"]["eye"])
    out["camera"]["look_at"] = tf(out["camera"]["look_at"])
    for lt in out["lights"]:
        lt["position"] = tf(lt["position"])
        if lt["type"] == "flap":
            lt["size"] = [x * scale for x in lt["size"]]
    if "min_distance" in out:
        out["min_distance"] = out["min_distance"] * scale
    return out


def render(s, algorithm="A", mesh=4, **kw):
    return raytree_core.render(s, algorithm=algorithm, mesh=mesh, **kw)


def pixel_directions(cam: dict, rows=None, cols=None):
    """Unit directions of the pixel-centre rays, from the camera contract, computed
    here independently of raytree_core.geometry.camera: (H, W, 3)."""
    W, H = cam["width"], cam["height"]
    eye, look = np.asarray(cam["eye"], float), np.asarray(cam["look_at"], float)
    f = look - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(cam["up"], float))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(math.radians(cam["fov_deg"]) / 2)
    j = np.arange(W) if cols is None else np.asarray(cols)
    i = np.arange(H) if rows is None else np.asarray(rows)
    x = ((j + 0.5) / W * 2 - 1) * t
    y = (1 - (i + 0.5) / H * 2) * t * H / W
    d = f + x[None, :, None] * r + y[:, None, None] * u
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def assert_finite(result):
    assert np.isfinite(result.image).all(), "NaN or inf in the image"
    assert result.stats["non_finite_pixels"] == 0


def grid(n, size, z=0.0):
    """An n x n grid of quads in the plane z, sharing vertices (one mesh): (vertices, faces)."""
    xs = np.linspace(-size, size, n + 1)
    verts = [(x, y, z) for y in xs for x in xs]
    k = n + 1
    faces = [
        [j * k + i, j * k + i + 1, (j + 1) * k + i + 1, (j + 1) * k + i]
        for j in range(n)
        for i in range(n)
    ]
    return verts, faces


def box(center, half):
    """A closed cube (6 quads, outward normals): (vertices, faces)."""
    c = np.asarray(center, dtype=float)
    corners = [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1)]
    corners += [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]
    verts = [c + half * np.array(p, dtype=float) for p in corners]
    faces = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    return verts, faces


def floor_points(cam: dict, z=0.0):
    """Where each pixel's centre ray meets the plane z (H, W, 3), and the ray's t."""
    d = pixel_directions(cam)
    eye = np.asarray(cam["eye"], dtype=float)
    t = (z - eye[2]) / d[..., 2]
    return eye + t[..., None] * d, t


def segment_hits_box(p, q, lo, hi):
    """True where the segment p -> q meets the axis-aligned box [lo, hi] (slab method)."""
    d = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (np.asarray(lo) - p) / d
        t2 = (np.asarray(hi) - p) / d
    tn = np.nanmax(np.minimum(t1, t2), axis=-1)
    tf = np.nanmin(np.maximum(t1, t2), axis=-1)
    return (tn <= tf) & (tf > 0) & (tn < 1)


def exact_even_odd(poly, px, py):
    """Even-odd rule in exact rational arithmetic: is (px, py) inside the 2D polygon ``poly``
    (a list of (x, y) values, Fractions or floats)? Returns None for a point on the boundary:
    there the answer is a convention (the half-open rule), not geometry."""
    from fractions import Fraction as F

    px, py = F(px), F(py)
    pts = [(F(x) - px, F(y) - py) for x, y in poly]
    inside = False
    for k in range(len(pts)):
        (x1, y1), (x2, y2) = pts[k], pts[(k + 1) % len(pts)]
        cross = x1 * y2 - y1 * x2
        if cross == 0 and min(x1, x2) <= 0 <= max(x1, x2) and min(y1, y2) <= 0 <= max(y1, y2):
            return None  # on this edge (or a vertex)
        if (y1 > 0) != (y2 > 0):
            # x of the edge at y = 0, compared with 0: sign(cross) * sign(y2 - y1)
            if (cross > 0) == (y2 > y1):
                inside = not inside
    return inside


def screen_reference(cam: dict, poly_xz, margin=1e-9):
    """Pixels whose centre ray meets the polygon ``poly_xz`` (vertices (X, Z) in the plane
    y = 0), for the camera eye (0, -e, 0) looking along +y with up +z: the ray through pixel
    (i, j) meets y = 0 at e * (x_j, y_i), with x, y the camera contract's image-plane values.
    Returns (inside, sure): the even-odd rule at each hit point, and False in ``sure`` for the
    pixels whose hit point lies within ``margin`` (relative to the polygon's size) of an edge,
    where rounding may decide either way. Elsewhere the float even-odd rule is the exact one
    (its rounding is ~1e-16 of the size)."""
    W, H = cam["width"], cam["height"]
    e = -float(cam["eye"][1])
    t = math.tan(math.radians(cam["fov_deg"]) / 2)
    x = ((np.arange(W) + 0.5) / W * 2 - 1) * t * e
    y = (1 - (np.arange(H) + 0.5) / H * 2) * t * H / W * e
    X, Y = np.meshgrid(x, y)
    pts = np.asarray(poly_xz, dtype=float)
    a, b = pts, np.roll(pts, -1, axis=0)
    ax, ay = a[:, 0] - X[..., None], a[:, 1] - Y[..., None]
    bx, by = b[:, 0] - X[..., None], b[:, 1] - Y[..., None]
    crosses = (ay > 0) != (by > 0)
    right = (ax * by - ay * bx > 0) == (by > ay)
    inside = (np.count_nonzero(crosses & right, axis=-1) % 2).astype(bool)
    ab = b - a
    L2 = np.einsum("ij,ij->i", ab, ab)
    s = np.clip((-ax * ab[:, 0] - ay * ab[:, 1]) / np.where(L2 > 0, L2, 1), 0, 1)
    dist = np.hypot(ax + s * ab[:, 0], ay + s * ab[:, 1]).min(axis=-1)
    sure = dist > margin * float(np.abs(pts).max())
    return inside, sure


def assert_blend_of_a(b_img, a_img, mask, n=4, rtol=1e-6):
    """Algorithm B's pixel is the bilinear blend of its cell's corner colours (a convex
    combination), and a corner is A's colour at a pixel at most n - 1 away where it lies on the
    same surface with the same shading: so at each pixel whose (2n - 1)^2 window lies in
    ``mask`` (one shading function), B lies within A's range over that window."""
    from numpy.lib.stride_tricks import sliding_window_view as windows

    r = n - 1
    a = np.asarray(a_img, dtype=float)
    m = np.pad(mask, r, constant_values=False)
    hi = np.pad(np.where(mask[..., None], a, -np.inf), ((r, r), (r, r), (0, 0)))
    lo = np.pad(np.where(mask[..., None], a, np.inf), ((r, r), (r, r), (0, 0)))
    full = windows(m, (2 * r + 1, 2 * r + 1)).all(axis=(-1, -2))
    top = windows(hi, (2 * r + 1, 2 * r + 1), axis=(0, 1)).max(axis=(-1, -2))
    bot = windows(lo, (2 * r + 1, 2 * r + 1), axis=(0, 1)).min(axis=(-1, -2))
    b = np.asarray(b_img, dtype=float)
    assert full.sum() > 0.2 * mask.sum(), "too few pixels to check"
    slack = rtol * np.abs(a).max()
    assert (b[full] <= top[full] + slack).all() and (b[full] >= bot[full] - slack).all()
