"""The scene contract (version 1): reading, validating, and the Scene the renderers use.

A scene is a JSON file or a dict of the same shape (see docs/scene-format.md). Every value is
checked here, once, so that the renderers can trust their input; a bad value raises
:class:`SceneError` naming its place, e.g. ``meshes[0].faces[12]``.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import stat
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import SceneError, check_per_corner, shown
from ..shading import textures as image_textures
from ..shading.emission import emission_lights, use_emission_lights
from ..shading.lights import Light
from .camera import Camera
from .polygons import Polygons

FORMAT = "raytree-scene"
VERSION = 1
SHADING_MODELS = ("paper", "calibrated")
VISIBILITY_RULES = ("nearest", "paper")
COHERENCE_RULES = ("surface", "polygon")  # Algorithm B's cells (geometry/surfaces.py)
NORMAL_RULES = ("smooth", "flat")  # shading normals: interpolated corner normals, or the plane's
REFERENCE_POWER_W = 1000.0  # calibrated mode: a lamp of intensity 1.0 without power_w
MAX_TREE_DEPTH = 64  # a deeper tree is certainly a typo, and its cost is exponential
# Positions are kept within +-1e150 and the camera's look-at at least 1e-150 from its eye: the
# core squares distances, which beyond those overflow or underflow float64 (docs/stability.md).
COORD_LIMIT = 1e150
# The ranges below are where the renderer's float64 arithmetic stays finite and meaningful; the
# reasons and the measurements behind them are in docs/scene-format.md ("Ranges").
# fov: neighbouring pixels' rays differ by 2 tan(fov/2) / width, which must stay far above
# float64's resolution of a unit direction (2.2e-16) even at the widest image; at 1e-6 degree
# and 65536 pixels it is 2.7e-13, 1200 times that. Below 1e-292 degree, 1 / tan(fov/2)
# overflows in the screen projection (measured: fov 1e-300 warns in culling.cross_sign).
FOV_MIN_DEG = 1e-6
# Blender's own largest resolution (render.resolution_x and _y); larger images would not fit
# in memory anyway (a 65536 x 65536 image is 100 GB of float64 colour).
IMAGE_SIDE_MAX = 65536
# shift moves the view by 2 shift tan(fov/2): the pixel step 2 tan(fov/2) / width must stay far
# above the rounding of that sum (|shift| * 2.2e-16), and Blender's own range is +-10 (the add-on
# rescales it by the aspect ratio). Measured: 1e308 overflows in camera.pixel_coords.
SHIFT_LIMIT = 1e6
# Colours and coefficients (the paper's reaction to light, Blender's BSDF weights): physically
# at most 1; gains up to 1e3 are allowed. The ray tree multiplies a child's colour by ks (or a
# BSDF weight) at every level, and 1e3 ** 64 levels = 1e192 stays finite in float64 times any
# radiance below RADIANCE_LIMIT. Measured: ks 1e200 overflows in raytree's combination.
GAIN_LIMIT = 1e3
# Light intensities and powers, ambient and background: far beyond any scene (float32 images
# end at 3.4e38; brighter pixels are counted as non-finite), and 1e50 * 1e3 * 1e3 * 1e192 is
# still finite in float64. Measured: kd 1e308 with a 1000 W lamp overflows in calibrated.py.
RADIANCE_LIMIT = 1e50
# ior: real media lie between about 0.05 (silver's real index) and 4 (germanium); eta squared
# appears in Snell's law and Fresnel's equations (rays.refract, calibrated.fresnel_dielectric),
# and numpy overflows or loses the refracted direction from ior 1e100 or 1e-154 on (measured).
IOR_RANGE = (1e-3, 1e3)
# min_distance: the paper's ks / D is at most GAIN_LIMIT / min_distance, which must be finite
# (1e3 / 1e-300 = 1e303 < 1.8e308); what the tree sums from it is saturated (paper.py).
MIN_DISTANCE_MIN = 1e-300
# A scene file larger than this is refused before it is read (json would need ten times its
# size in memory); RAYTREE_MAX_SCENE_BYTES overrides it.
MAX_SCENE_BYTES = 1 << 30
MAX_SCENE_BYTES_VARIABLE = "RAYTREE_MAX_SCENE_BYTES"


@dataclass
class Materials:
    """The paper's "reaction to light", one row per material (structure of arrays)."""

    names: list[str]
    color: np.ndarray  # (M, 3)
    ka: np.ndarray
    kd: np.ndarray
    ks: np.ndarray
    shininess: np.ndarray
    kt: np.ndarray
    ior: np.ndarray
    # The calibrated model's BSDF weights (calibrated.py, docs/cycles.md), always filled: from
    # the optional keys albedo, mirror, glass, transparent, else derived from the paper's ones.
    albedo: np.ndarray | None = None  # (M, 3) Lambertian albedo
    mirror: np.ndarray | None = None  # (M, 3) perfect-mirror reflectance
    glass: np.ndarray | None = None  # (M, 3) Fresnel glass weight (tint), refracting with ior
    transparent: np.ndarray | None = None  # (M,) Transparent BSDF weight (passes shadow light)
    emission: np.ndarray | None = None  # (M, 3) emitted radiance, both models (emission.py)
    # The Principled BSDF's specular lobes (shading/principled.py): a dict per material, or None.
    principled: list | None = None

    def __len__(self) -> int:
        return len(self.names)


@dataclass
class Scene:
    camera: Camera
    polygons: Polygons
    materials: Materials
    lights: list[Light]
    background: np.ndarray
    ambient: np.ndarray
    max_depth: int
    shading: str = "paper"
    visibility: str = "nearest"
    coherence: str = "surface"  # Algorithm B's cells: "surface" (across polygons) or "polygon"
    min_distance: float = 1.0  # guard of the 1/D combination (see raytree.py)
    normals: str = "smooth"  # "flat": the plane's normal even where corner normals are given
    source: str = "<dict>"
    warnings: list[str] = field(default_factory=list)
    textures: image_textures.Textures | None = None  # images and base-colour textures

    @property
    def smooth(self) -> bool:
        """Whether some polygon is shaded with interpolated corner normals (normals.py)."""
        return self.polygons.smooth is not None and bool(self.polygons.smooth.any())

    @property
    def uses_reflection(self) -> bool:
        used = self.materials.ks[self.polygons.material]
        return bool(np.any(used > 0))

    @property
    def uses_transmission(self) -> bool:
        used = self.materials.kt[self.polygons.material]
        return bool(np.any(used > 0))


# ---------------------------------------------------------------- validation helpers


def _need(obj: dict, key: str, where: str) -> Any:
    if not isinstance(obj, dict):
        raise SceneError(where, f"expected an object, got {type(obj).__name__}")
    if key not in obj:
        raise SceneError(where, f"missing required key '{key}'")
    return obj[key]


def _number(value: Any, where: str, lo=None, hi=None, lo_open=False, hi_open=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(where, f"expected a number, got {shown(value)}")
    try:
        x = float(value)
    except OverflowError:  # an integer literal beyond float64, e.g. 10**400
        raise SceneError(where, f"{shown(value)} is beyond float64's range (1.8e308)") from None
    if not math.isfinite(x):
        raise SceneError(where, f"expected a finite number, got {shown(value)}")
    if lo is not None and (x < lo or (lo_open and x == lo)):
        raise SceneError(
            where, f"{x:g} is out of range (must be {'>' if lo_open else '>='} {lo:g})"
        )
    if hi is not None and (x > hi or (hi_open and x == hi)):
        raise SceneError(
            where, f"{x:g} is out of range (must be {'<' if hi_open else '<='} {hi:g})"
        )
    return x


def _integer(value: Any, where: str, lo=None, hi=None) -> int:
    given = value
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise SceneError(where, f"expected an integer, got {shown(value)}")
    if lo is not None and value < lo:
        raise SceneError(where, f"{shown(given)} is out of range (must be >= {lo})")
    if hi is not None and value > hi:
        raise SceneError(where, f"{shown(given)} is out of range (must be <= {hi})")
    return value


def _vector(value: Any, where: str, n: int = 3, lo=None, hi=None) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SceneError(where, f"expected a list of {n} numbers, got {shown(value)}")
    return np.array([_number(v, f"{where}[{i}]", lo=lo, hi=hi) for i, v in enumerate(value)])


def _direction(v: np.ndarray) -> np.ndarray:
    """A direction scaled by a power of two into [0.5, 1) when its size is extreme, so that its
    squares and cross products neither overflow nor underflow; the scaling is exact, and a
    direction of ordinary size is returned untouched (the same numbers, the same image)."""
    big = float(np.abs(v).max())
    if big == 0.0 or 1 / COORD_LIMIT <= big <= COORD_LIMIT:
        return v
    return np.ldexp(v, -math.frexp(big)[1])


def _unit(value: Any, where: str) -> np.ndarray:
    v = _direction(_vector(value, where))
    length = float(np.linalg.norm(v))
    if length == 0.0:
        raise SceneError(where, "direction has zero length")
    return v / length


def _in_range(p: np.ndarray, where: str) -> None:
    big = np.abs(p) > COORD_LIMIT
    if big.any():
        raise SceneError(
            where,
            f"coordinate {p[big][0]:g} is beyond +-{COORD_LIMIT:g}, the range the renderer "
            "computes in (squared distances must stay finite in float64)",
        )


def _optional(obj: dict, key: str, default: Any) -> Any:
    return obj.get(key, default) if isinstance(obj, dict) else default


def _text(value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise SceneError(where, f"expected a string, got {shown(value)}")
    return value


def _check_coordinates(meshes: Any, place: str | None = None) -> None:
    """Vertex coordinates must be JSON numbers. _parse_meshes converts a mesh's vertices in one
    numpy call, which would also take "5" and true; this looks at their types first."""
    if not isinstance(meshes, list):
        return
    for i, mesh in enumerate(meshes):
        verts = mesh.get("vertices") if isinstance(mesh, dict) else None
        if not isinstance(verts, list):
            continue
        try:  # the common case at C speed: all numbers, all within float64
            flat = list(itertools.chain.from_iterable(verts))
            if set(map(type, flat)) <= {float, int} and (
                not flat or (-1e308 < min(flat) and max(flat) < 1e308)
            ):
                continue
        except TypeError:  # a vertex that is not a list: _parse_meshes names it
            pass
        for k, v in enumerate(verts):  # the first bad one, to name it
            if isinstance(v, (list, tuple)):
                _vector(v, f"{place or f'meshes[{i}].vertices'}[{k}]", n=len(v))


# ---------------------------------------------------------------- the parts of a scene


def _parse_camera(data: Any) -> Camera:
    where = "camera"
    if not isinstance(data, dict):
        raise SceneError(where, "expected an object")
    eye = _vector(_need(data, "eye", where), f"{where}.eye")
    look_at = _vector(_need(data, "look_at", where), f"{where}.look_at")
    up = _direction(_vector(_optional(data, "up", [0, 0, 1]), f"{where}.up"))
    fov = _number(_need(data, "fov_deg", where), f"{where}.fov_deg", FOV_MIN_DEG, 180, False, True)
    width = _integer(_need(data, "width", where), f"{where}.width", lo=1, hi=IMAGE_SIDE_MAX)
    height = _integer(_need(data, "height", where), f"{where}.height", lo=1, hi=IMAGE_SIDE_MAX)
    shift = _vector(_optional(data, "shift", [0, 0]), f"{where}.shift", n=2)
    if np.abs(shift).max() > SHIFT_LIMIT:
        big = shift[np.abs(shift).argmax()]
        raise SceneError(
            f"{where}.shift",
            f"{big:g} is out of range (must be within +-{SHIFT_LIMIT:g} image widths)",
        )
    _in_range(eye, f"{where}.eye")
    _in_range(look_at, f"{where}.look_at")
    forward = look_at - eye
    gap = float(np.abs(forward).max())
    if 0 < gap < 1 / COORD_LIMIT:
        raise SceneError(
            f"{where}.look_at",
            f"is {gap:g} from camera.eye, below {1 / COORD_LIMIT:g}: squared distances "
            "underflow in float64 (scale the scene up)",
        )
    if not np.linalg.norm(forward) > 0:
        raise SceneError(f"{where}.look_at", "equals camera.eye (no viewing direction)")
    right = np.cross(forward, up)
    if not np.linalg.norm(right) > 1e-12 * np.linalg.norm(forward) * np.linalg.norm(up):
        raise SceneError(f"{where}.up", "is parallel to the viewing direction (or zero)")
    return Camera(eye, look_at, up, fov, width, height, shift)


def _parse_materials(data: Any) -> Materials:
    if data is None:
        data = []
    if not isinstance(data, list):
        raise SceneError("materials", "expected a list")
    if not data:
        # A scene without materials still renders: one neutral grey, documented in scene-format.
        data = [{"name": "default"}]
    names, rows, calibrated, emission, lobes = [], [], [], [], []
    for i, m in enumerate(data):
        w = f"materials[{i}]"
        if not isinstance(m, dict):
            raise SceneError(w, "expected an object")
        names.append(_text(m.get("name", f"material{i}"), f"{w}.name"))
        gain = {"lo": 0, "hi": GAIN_LIMIT}
        rows.append(
            (
                _vector(m.get("color", [0.8, 0.8, 0.8]), f"{w}.color", **gain),
                _number(m.get("ka", 1.0), f"{w}.ka", **gain),
                _number(m.get("kd", 0.7), f"{w}.kd", **gain),
                _number(m.get("ks", 0.0), f"{w}.ks", **gain),
                _number(m.get("shininess", 10.0), f"{w}.shininess", lo=0),
                _number(m.get("kt", 0.0), f"{w}.kt", lo=0, hi=1),
                _number(m.get("ior", 1.0), f"{w}.ior", *IOR_RANGE),
            )
        )
        calibrated.append(_calibrated_material(m, w, rows[-1]))
        glow = m.get("emission", [0, 0, 0])  # emitted radiance (shading/emission.py)
        emission.append(_vector(glow, f"{w}.emission", lo=0, hi=RADIANCE_LIMIT))
        lobes.append(_principled(m.get("principled"), f"{w}.principled"))
    cols = list(zip(*rows, strict=True))
    cal = list(zip(*calibrated, strict=True))
    return Materials(
        names=names,
        color=np.array(cols[0], dtype=np.float64).reshape(-1, 3),
        ka=np.array(cols[1]),
        kd=np.array(cols[2]),
        ks=np.array(cols[3]),
        shininess=np.array(cols[4]),
        kt=np.array(cols[5]),
        ior=np.array(cols[6]),
        albedo=np.array(cal[0], dtype=np.float64).reshape(-1, 3),
        mirror=np.array(cal[1], dtype=np.float64).reshape(-1, 3),
        glass=np.array(cal[2], dtype=np.float64).reshape(-1, 3),
        transparent=np.array(cal[3], dtype=np.float64),
        emission=np.array(emission, dtype=np.float64).reshape(-1, 3),
        principled=lobes,
    )


def _calibrated_material(m: dict, w: str, paper: tuple):
    """The calibrated model's weights of one material (optional keys, docs/cycles.md).

    Without them a paper material maps as: albedo = kd * color, mirror = ks (grey), and kt as
    a Transparent BSDF when ior == 1 (the ray goes straight on) or as glass otherwise.
    """
    color, _ka, kd, ks, _n, kt, ior = paper
    # albedo's default kd * color can reach GAIN_LIMIT squared: still far inside float64.
    albedo = _vector(m.get("albedo", (kd * color).tolist()), f"{w}.albedo", lo=0, hi=GAIN_LIMIT**2)
    mirror = _vector(m.get("mirror", [ks] * 3), f"{w}.mirror", lo=0, hi=GAIN_LIMIT)
    glass = _vector(
        m.get("glass", [kt if ior != 1.0 else 0.0] * 3), f"{w}.glass", lo=0, hi=GAIN_LIMIT
    )
    default_transparent = kt if ior == 1.0 else 0.0
    transparent = _number(m.get("transparent", default_transparent), f"{w}.transparent", lo=0, hi=1)
    return albedo, mirror, glass, transparent


def _principled(p: Any, w: str) -> dict | None:
    """The optional ``principled`` key of a material (docs/cycles.md), checked."""
    if p is None:
        return None
    if not isinstance(p, dict):
        raise SceneError(w, "expected an object")
    version = _integer(_need(p, "version", w), f"{w}.version", lo=1, hi=2)
    out = {
        "version": version,
        "roughness": _number(_need(p, "roughness", w), f"{w}.roughness", 0, 1),
        "specular": _number(p.get("specular", 1.0), f"{w}.specular", 0, GAIN_LIMIT),
        "f0": _vector(_need(p, "f0", w), f"{w}.f0", lo=0, hi=1),
        "ior": _number(_need(p, "ior", w), f"{w}.ior", *IOR_RANGE),
        "metallic": _number(p.get("metallic", 0.0), f"{w}.metallic", 0, GAIN_LIMIT),
        "metal_f0": _vector(p.get("metal_f0", [0, 0, 0]), f"{w}.metal_f0", lo=0, hi=1),
        "metal_f82": _vector(p.get("metal_f82", [1, 1, 1]), f"{w}.metal_f82", lo=0, hi=1),
        "multiscatter": p.get("multiscatter", False),
    }
    if not isinstance(out["multiscatter"], bool):
        raise SceneError(f"{w}.multiscatter", "expected true or false")
    return out


def _parse_meshes(data: Any, n_materials: int) -> tuple[list[np.ndarray], list[list], list, tuple]:
    """Returns, per mesh, its vertices, its faces (lists of indices), material per face, and
    (corner normals or None, smooth flag per face) of every mesh."""
    if not isinstance(data, list):
        raise SceneError("meshes", "expected a list")
    all_vertices, all_faces, all_materials, normals, smooth = [], [], [], [], []
    for i, mesh in enumerate(data):
        w = f"meshes[{i}]"
        if not isinstance(mesh, dict):
            raise SceneError(w, "expected an object")
        v = _parse_vertices(_need(mesh, "vertices", w), w)
        faces = _parse_faces(_need(mesh, "faces", w), len(v), w)
        all_vertices.append(v)
        all_faces.append(faces)
        all_materials.append(_parse_face_materials(mesh, len(faces), n_materials, w))
        normals.append(_parse_corner_normals(mesh, faces, w))
        smooth.append(_parse_smooth(mesh, len(faces), normals[-1] is not None, w))
    return all_vertices, all_faces, all_materials, (normals, smooth)


def _parse_corner_normals(mesh: dict, faces: list, w: str) -> np.ndarray | None:
    """A mesh's optional ``corner_normals``: one non-zero direction per face corner, in the
    faces' order, returned as unit vectors; None without the key."""
    if "corner_normals" not in mesh:
        return None
    place = f"{w}.corner_normals"
    given = mesh["corner_normals"]
    check_per_corner(given, faces, place, "normals")
    _check_coordinates([{"vertices": given}], place)
    n = _parse_vertices(given, place)
    length = np.linalg.norm(n, axis=1)
    # Blender's normals are unit vectors; one of extreme length is scaled exactly first.
    odd = np.nonzero(~((length > 1 / COORD_LIMIT) & (length < COORD_LIMIT)))[0]
    for k in odd:
        n[k] = _direction(n[k])
        if not np.linalg.norm(n[k]) > 0:
            raise SceneError(f"{place}[{k}]", "direction has zero length")
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def _parse_smooth(mesh: dict, n_faces: int, has_normals: bool, w: str) -> np.ndarray:
    """Which faces are shaded with their corner normals: ``smooth``, true/false for all or one
    per face; default true where the mesh has corner normals."""
    flag = mesh.get("smooth", has_normals)
    flags = flag if isinstance(flag, list) else [flag] * n_faces
    if len(flags) != n_faces:
        raise SceneError(f"{w}.smooth", f"has {len(flags)} entries for {n_faces} faces")
    for k, f in enumerate(flags):
        if not isinstance(f, bool):
            where = f"{w}.smooth" + (f"[{k}]" if isinstance(flag, list) else "")
            raise SceneError(where, f"expected true or false, got {shown(f)}")
    return np.array(flags, dtype=bool) & has_normals


def _parse_vertices(verts: Any, w: str) -> np.ndarray:
    """A mesh's vertices as an (n, 3) array of finite numbers within COORD_LIMIT."""
    if not isinstance(verts, list):
        raise SceneError(f"{w}.vertices", "expected a list of [x, y, z]")
    try:
        v = np.array(verts, dtype=np.float64)
    except (ValueError, TypeError):
        v = None
    if v is None or v.ndim != 2 or v.shape[1] != 3 or (len(verts) == 0):
        if len(verts) == 0:
            v = np.zeros((0, 3))
        else:
            for k, vert in enumerate(verts):  # find the first bad one, to name it
                _vector(vert, f"{w}.vertices[{k}]")
            raise SceneError(f"{w}.vertices", "expected a list of [x, y, z]")
    bad = np.nonzero(~np.isfinite(v).all(axis=1))[0]
    if len(bad):
        raise SceneError(f"{w}.vertices[{bad[0]}]", "expected finite numbers")
    far = np.nonzero((np.abs(v) > COORD_LIMIT).any(axis=1))[0]
    if len(far):
        _in_range(v[far[0]], f"{w}.vertices[{far[0]}]")
    return v


def _parse_faces(faces: Any, nv: int, w: str) -> list:
    """A mesh's faces: lists of at least 3 indices of its ``nv`` vertices."""
    if not isinstance(faces, list):
        raise SceneError(f"{w}.faces", "expected a list of lists of vertex indices")
    if _faces_fine(faces, nv):
        return list(faces)
    for k, face in enumerate(faces):
        fw = f"{w}.faces[{k}]"
        if not isinstance(face, list) or len(face) < 3:
            raise SceneError(fw, "a face needs a list of at least 3 vertex indices")
        for idx in face:
            if isinstance(idx, bool) or not isinstance(idx, int):
                raise SceneError(fw, f"vertex index {json.dumps(idx)[:20]} is not an integer")
            if idx < 0 or idx >= nv:
                raise SceneError(fw, f"vertex index {idx} out of range (mesh has {nv} vertices)")
    return list(faces)


def _faces_fine(faces: list, nv: int) -> bool:
    """The common case, checked in a few passes over the indices rather than a Python loop per
    index (a scanned mesh has hundreds of thousands of faces: 0.07 s of the 70k scan's 0.18 s
    load): every face a list of at least 3 ints (not bools), every index within the mesh. False
    on any doubt: the loop of _parse_faces then finds the first bad face and names it."""
    if not set(map(type, faces)) <= {list}:
        return False
    lengths = np.fromiter(map(len, faces), dtype=np.int64, count=len(faces))
    if not (lengths >= 3).all():
        return False
    if not set(map(type, itertools.chain.from_iterable(faces))) <= {int}:
        return False
    try:
        flat = np.fromiter(itertools.chain.from_iterable(faces), np.int64, int(lengths.sum()))
    except OverflowError:  # (an index beyond int64: out of range, named by the loop)
        return False
    return len(flat) == 0 or (int(flat.min()) >= 0 and int(flat.max()) < nv)


def _parse_face_materials(mesh: dict, n_faces: int, n_materials: int, w: str) -> list:
    """The material index of each face: the mesh's ``material``, one for all or one per face."""
    mat = mesh.get("material", 0)
    if isinstance(mat, list):
        if len(mat) != n_faces:
            raise SceneError(f"{w}.material", f"has {len(mat)} entries for {n_faces} faces")
        mats = [_integer(m, f"{w}.material[{k}]", lo=0) for k, m in enumerate(mat)]
    else:
        mats = [_integer(mat, f"{w}.material", lo=0)] * n_faces
    for k, m in enumerate(mats):
        if m >= n_materials:
            place = f"{w}.material" + (f"[{k}]" if isinstance(mat, list) else "")
            raise SceneError(place, f"material index {m} out of range (scene has {n_materials})")
    return mats


def _parse_lights(data: Any) -> list[Light]:
    if data is None:
        return []
    if not isinstance(data, list):
        raise SceneError("lights", "expected a list")
    lights = []
    for i, lt in enumerate(data):
        w = f"lights[{i}]"
        kind = _text(_need(lt, "type", w), f"{w}.type")
        position = _vector(_need(lt, "position", w), f"{w}.position")
        _in_range(position, f"{w}.position")
        color = _vector(lt.get("color", [1, 1, 1]), f"{w}.color", lo=0, hi=GAIN_LIMIT)
        intensity = _number(lt.get("intensity", 1.0), f"{w}.intensity", 0, RADIANCE_LIMIT)
        radiance = color * intensity
        # Calibrated mode (docs/cycles.md): Blender's Power in watts; without it, the add-on's
        # mapping backwards (intensity 1.0 is a 1000 W lamp, addon/export.py).
        power = lt.get("power_w", intensity * REFERENCE_POWER_W)
        power_w = _number(power, f"{w}.power_w", 0, RADIANCE_LIMIT * REFERENCE_POWER_W)
        axis_cosine = lt.get("axis_cosine", False)
        if not isinstance(axis_cosine, bool):
            raise SceneError(f"{w}.axis_cosine", "expected true or false")
        if kind == "point":
            lights.append(Light.point(position, radiance))
        elif kind == "spot":
            direction = _unit(_need(lt, "direction", w), f"{w}.direction")
            angle = _number(_need(lt, "angle_deg", w), f"{w}.angle_deg", 0, 180, True)
            blend = _number(lt.get("blend", 0.0), f"{w}.blend", 0, 1)
            lights.append(Light.spot(position, radiance, direction, angle, blend))
            lights[-1].axis_cosine = axis_cosine
        elif kind == "flap":
            direction = _unit(_need(lt, "direction", w), f"{w}.direction")
            up = _direction(_vector(lt.get("up", [0, 1, 0]), f"{w}.up"))
            size = _vector(_need(lt, "size", w), f"{w}.size", n=2, lo=0)
            right = np.cross(direction, up)
            if not np.linalg.norm(right) > 1e-12 * np.linalg.norm(up):
                raise SceneError(f"{w}.up", "is parallel to the light's direction (or zero)")
            lights.append(Light.flap(position, radiance, direction, up, size))
            # Calibrated: k x k shadow rays over the lamp (docs/cycles.md), its shape.
            lights[-1].samples = _integer(lt.get("samples", 1), f"{w}.samples", lo=1, hi=64)
            shape = lt.get("shape", "rectangle")
            if shape not in ("rectangle", "ellipse"):
                raise SceneError(f"{w}.shape", f"expected rectangle or ellipse, got {shown(shape)}")
            lights[-1].shape = shape
        else:
            raise SceneError(f"{w}.type", f"unknown light type {shown(kind)} (point, spot or flap)")
        lights[-1].power = color * power_w
    return lights


# ---------------------------------------------------------------- entry point


def load_scene(source: str | os.PathLike | dict) -> Scene:
    """Reads a scene from a JSON file path or a dict and checks every value.

    Raises SceneError with the file name, the place of the bad value and what is wrong.
    """
    name = "<dict>" if isinstance(source, dict) else os.fsdecode(os.fspath(source))
    try:
        try:
            data = source if isinstance(source, dict) else _parse_json(_read_text(name))
            return _build(data, name)
        except RecursionError:
            # Python's json (and anything walking its result) recurses once per level.
            raise SceneError(
                "", "nested too deeply (arrays or objects inside each other)"
            ) from None
    except SceneError as exc:
        if exc.source is None and name != "<dict>":
            raise exc.with_source(name) from None
        raise


def scene_size_limit() -> int:
    """The largest scene file read, in bytes: MAX_SCENE_BYTES or RAYTREE_MAX_SCENE_BYTES."""
    text = os.environ.get(MAX_SCENE_BYTES_VARIABLE, "").strip()
    if not text:
        return MAX_SCENE_BYTES
    if not text.isdigit():
        raise SceneError("", f"{MAX_SCENE_BYTES_VARIABLE}={shown(text)} is not a number of bytes")
    return int(text)


def _read_text(name: str) -> str:
    """The scene file's text. Only a regular file is read (a FIFO would block forever and
    /dev/zero never end), and only up to scene_size_limit() bytes."""
    limit = scene_size_limit()
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer before fstat can refuse it.
        fd = os.open(name, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0))
        try:
            _check_file(os.fstat(fd), limit)
        except SceneError:
            os.close(fd)
            raise
        with os.fdopen(fd, "rb") as fh:
            data = fh.read(limit + 1)  # the file may have grown since fstat
    except OSError as exc:
        raise SceneError("", f"cannot read the scene ({exc.strerror})") from None
    _check_file(None, limit, len(data))
    return _decode(data)


def _check_file(info: os.stat_result | None, limit: int, size: int | None = None) -> None:
    if info is not None and stat.S_ISDIR(info.st_mode):
        raise SceneError("", "is a folder, not a scene file")
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise SceneError("", "is not a regular file (a pipe, device or socket)")
    if (info.st_size if info is not None else size) > limit:
        raise SceneError(
            "", f"is larger than {limit} bytes (raise {MAX_SCENE_BYTES_VARIABLE} to read it)"
        )


def _decode(data: bytes) -> str:
    if data[:2] in (b"\xff\xfe", b"\xfe\xff") or b"\x00" in data[:4]:
        raise SceneError("", "is UTF-16 or UTF-32 text; save the scene as UTF-8")
    try:
        return data.decode("utf-8-sig")  # a byte-order mark, which some editors write, is skipped
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise SceneError(
            f"line {line} column {column}",
            f"not UTF-8 text (byte 0x{data[exc.start]:02x}); save the scene as UTF-8",
        ) from None


def _parse_json(text: str) -> Any:
    try:
        return json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        where = f"line {exc.lineno} column {exc.colno}"
        raise SceneError(where, f"invalid JSON ({exc.msg})") from None
    except SceneError:
        raise
    except ValueError:  # Python refuses to convert integer literals over 4300 digits
        raise SceneError("", "a number has too many digits (over 4300)") from None


def _reject_constant(token: str):
    raise SceneError("", f"{token} is not a finite number (NaN and Infinity are not allowed)")


def _choice(data: dict, key: str, options: tuple, noun: str) -> str:
    """One of the named ``options`` (the first is the default) of a top-level key."""
    value = _text(data.get(key, options[0]), key)
    if value not in options:
        raise SceneError(key, f"unknown {noun} {shown(value)} ({', '.join(options)})")
    return value


def _build(data: Any, name: str) -> Scene:
    if not isinstance(data, dict):
        raise SceneError("(top level)", "expected a JSON object")
    fmt = _need(data, "format", "(top level)")
    if fmt != FORMAT:
        raise SceneError("format", f"expected '{FORMAT}', got {shown(fmt)}")
    version = _integer(_need(data, "version", "(top level)"), "version")
    if version != VERSION:
        raise SceneError(
            "version", f"version {shown(version)} is not supported (this core reads 1)"
        )
    camera = _parse_camera(_need(data, "camera", "(top level)"))
    materials = _parse_materials(data.get("materials"))
    _check_coordinates(data["meshes"] if "meshes" in data else None)
    meshes = _parse_meshes(_need(data, "meshes", "(top level)"), len(materials))
    verts, faces, mats, (corner_normals, smooth) = meshes
    lights = _parse_lights(data.get("lights"))
    background = _vector(data.get("background", [0, 0, 0]), "background", lo=0, hi=RADIANCE_LIMIT)
    ambient = _vector(data.get("ambient", [0, 0, 0]), "ambient", lo=0, hi=RADIANCE_LIMIT)
    max_depth = _integer(data.get("max_depth", 2), "max_depth", lo=1)
    if max_depth > MAX_TREE_DEPTH:
        raise SceneError(
            "max_depth", f"{shown(max_depth)} is out of range (at most {MAX_TREE_DEPTH})"
        )
    shading = _choice(data, "shading", SHADING_MODELS, "model")
    visibility = _choice(data, "visibility", VISIBILITY_RULES, "rule")
    coherence = _choice(data, "coherence", COHERENCE_RULES, "rule")
    normals = _choice(data, "normals", NORMAL_RULES, "rule")
    if normals == "flat":  # the paper's look: each polygon's own plane normal
        corner_normals = None
    textures, uvs, warnings = image_textures.parse(data, faces, mats, name)
    polygons = Polygons.from_meshes(verts, faces, mats, corner_normals, smooth, uvs)
    if polygons.n_degenerate:
        warnings.append(
            f"{polygons.n_degenerate} degenerate face(s) skipped (fewer than 3 distinct "
            f"vertices or zero area), first: face {polygons.degenerate_faces[0]}"
        )
    # The guard of the paper's 1/D (raytree.py): by default a child's colour is divided by
    # max(D, 1 scene unit), so that the division attenuates and never amplifies.
    min_distance = _number(data.get("min_distance", 1.0), "min_distance", lo=MIN_DISTANCE_MIN)
    lights += emission_lights(polygons, materials, use_emission_lights(data), warnings)
    return Scene(
        camera=camera,
        polygons=polygons,
        materials=materials,
        lights=lights,
        background=background,
        ambient=ambient,
        max_depth=max_depth,
        shading=shading,
        visibility=visibility,
        coherence=coherence,
        min_distance=float(min_distance),
        normals=normals,
        source=name,
        warnings=warnings,
        textures=textures,
    )
