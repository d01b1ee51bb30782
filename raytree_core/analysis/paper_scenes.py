"""The eight scenes of the paper's Table 3 (da Cunha & Freitas 1987), built in code as scene
JSON dicts (scripts/make_paper_scenes.py writes them to blend_samples/ and as .blend files).

Each scene matches one row of Table 3: the same number of polygons (n-gons where natural), the
same lights (a point and a spot; three points in scenes 7 and 8), the same tree depth, and a
camera whose field of view makes Algorithm A shoot, at 1024x768, within 5% of the paper's number
of rays (the paper counts primary rays: see docs/paper-tables.md). The fields of view in ``FOV``
were found by ``fit_fov`` (bisection on the covered pixel count, with the core's own primary
visibility); the build itself is plain arithmetic, so the same files come out on every machine.

Reading of the paper's "Nivel da ART": the number of levels of the ray tree, counting the primary
hit as level 1, which is the contract's ``max_depth`` (1 = primary hit alone, 2 = one generation
of reflected and transmitted rays). So level 2 -> max_depth 2, level 3 -> max_depth 3.

Plain Python arithmetic (numpy only for ``primary_rays``), so Blender's Python can run it.
"""

from __future__ import annotations

import copy
import math

from ..io.cliutil import UsageError
from .scenes import MATERIAL_KEYS, camera_json, scene_json

WIDTH, HEIGHT = 1024, 768

# The paper's Table 3 (../shared/seed/paper-tables.csv): polygons, ART level, lights, then
# (rays, seconds) for A and for B, at 1024 x 768.
TABLE3 = {
    1: (91, 2, {"point": 1, "spot": 1}, 292483, 2557.10, 73121, 858.09),
    2: (102, 2, {"point": 1, "spot": 1}, 247570, 2372.56, 61893, 765.34),
    3: (88, 2, {"point": 1, "spot": 1}, 61094, 637.77, 15274, 219.92),
    4: (648, 2, {"point": 1, "spot": 1}, 38506, 3623.54, 9627, 1228.32),
    5: (5, 2, {"point": 1, "spot": 1}, 189727, 1289.40, 47432, 415.94),
    6: (10, 2, {"point": 1, "spot": 1}, 237923, 1609.03, 59481, 519.04),
    7: (648, 2, {"point": 3}, 38506, 3230.45, 9627, 1113.95),
    8: (648, 3, {"point": 3}, 38506, 6752.31, 9627, 2328.38),
}
# As far as the scenes are concerned: polygons, tree level, lights, rays_A.
PAPER = {
    k: {"polygons": p, "depth": d, "lights": lights, "rays_A": rays_a}
    for k, (p, d, lights, rays_a, *_) in TABLE3.items()
}
SCENES = tuple(PAPER)
TOLERANCE = 0.05  # A's primary rays within 5% of the paper's

# Full horizontal field of view of each scene's camera (degrees), from --fit.
FOV = {
    1: 61.901,  # 293424 primary rays (+0.32% of the paper's)
    2: 64.033,  # 247569 primary rays (-0.00% of the paper's)
    3: 60.288,  # 61093 primary rays (-0.00% of the paper's)
    4: 53.446,  # 38416 primary rays (-0.23% of the paper's)
    5: 66.994,  # 190296 primary rays (+0.30% of the paper's)
    6: 63.602,  # 237932 primary rays (+0.00% of the paper's)
    7: 53.446,  # scene 4's camera
    8: 53.446,  # scene 4's camera
}

DESCRIPTIONS = {
    1: "A glass cube, a mirror octagonal prism, a pentagonal and a square pyramid standing on "
    "an 8 x 8 checkerboard (64 tiles).",
    2: "A dodecahedron (12 pentagons), a glass icosahedron (20 triangles) and a cube on a 7 x 8 "
    "checkerboard, before a mirror wall of 2 x 4 panels.",
    3: "Eleven hexagonal columns (two hexagons and six quads each) of glass, mirror and plastic "
    "in a ring, seen from above and small in the frame.",
    4: "A glass UV sphere of 432 facets (24 segments x 18 rings: triangles at the poles, quads "
    "between) over a 12 x 18 checkerboard, small in the frame.",
    5: "Five polygons: a floor square, a mirror standing behind, a glass hexagon, a red "
    "pentagon and a yellow triangle standing on the floor.",
    6: "Ten polygons: a floor square, a mirror standing behind, a glass cube, a blue octagon and "
    "a green triangle.",
    7: "Scene 4's geometry and camera under three point lamps instead of a point and a spot.",
    8: "Scene 7 with a ray tree one level deeper (max_depth 3).",
}

# ---------------------------------------------------------------- materials

MATERIALS = {
    "white": {"color": [0.8, 0.8, 0.8], "ka": 1.0, "kd": 0.7, "ks": 0.1, "shininess": 10.0},
    "checker dark": {
        "color": [0.15, 0.15, 0.2],
        "ka": 1.0,
        "kd": 0.7,
        "ks": 0.3,
        "shininess": 40.0,
    },
    "checker light": {
        "color": [0.85, 0.85, 0.8],
        "ka": 1.0,
        "kd": 0.7,
        "ks": 0.3,
        "shininess": 40.0,
    },
    "mirror": {"color": [0.9, 0.9, 0.9], "ka": 0.1, "kd": 0.1, "ks": 0.85, "shininess": 200.0},
    "glass": {
        "color": [0.8, 0.9, 1.0],
        "ka": 0.2,
        "kd": 0.1,
        "ks": 0.3,
        "shininess": 120.0,
        "kt": 0.7,
        "ior": 1.5,
    },
    "red": {"color": [0.8, 0.15, 0.1], "ka": 1.0, "kd": 0.7, "ks": 0.3, "shininess": 30.0},
    "blue": {"color": [0.15, 0.3, 0.8], "ka": 1.0, "kd": 0.7, "ks": 0.3, "shininess": 30.0},
    "green": {"color": [0.15, 0.65, 0.25], "ka": 1.0, "kd": 0.7, "ks": 0.3, "shininess": 30.0},
    "yellow": {"color": [0.85, 0.75, 0.2], "ka": 1.0, "kd": 0.7, "ks": 0.3, "shininess": 30.0},
}


class Palette:
    """The materials a scene uses, in first-use order (indices into the scene's list)."""

    def __init__(self):
        self.names: list[str] = []

    def __call__(self, name: str) -> int:
        if name not in self.names:
            self.names.append(name)
        return self.names.index(name)

    def entries(self) -> list[dict]:
        out = []
        for name in self.names:
            m = {"name": name, "kt": 0.0, "ior": 1.0, **copy.deepcopy(MATERIALS[name])}
            out.append({k: m[k] for k in MATERIAL_KEYS})
        return out


# ---------------------------------------------------------------- geometry (plain arithmetic)


def _sub(a, b):
    return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _newell(pts):
    n = [0.0, 0.0, 0.0]
    for i, p in enumerate(pts):
        q = pts[(i + 1) % len(pts)]
        n[0] += (p[1] - q[1]) * (p[2] + q[2])
        n[1] += (p[2] - q[2]) * (p[0] + q[0])
        n[2] += (p[0] - q[0]) * (p[1] + q[1])
    return n


def _mean(pts):
    k = len(pts)
    return [sum(p[0] for p in pts) / k, sum(p[1] for p in pts) / k, sum(p[2] for p in pts) / k]


def _outward(verts, faces):
    """Winds every face of a convex solid so that its normal (right-handed) points outwards:
    refraction enters where the normal points from (raytree_core/algorithms/raytree.py)."""
    centre = _mean(verts)
    out = []
    for f in faces:
        pts = [verts[i] for i in f]
        if _dot(_newell(pts), _sub(_mean(pts), centre)) < 0:
            f = list(reversed(f))
        out.append(list(f))
    return out


def _place(verts, location=(0, 0, 0), rot_z_deg=0.0, scale=1.0):
    c, s = math.cos(math.radians(rot_z_deg)), math.sin(math.radians(rot_z_deg))
    out = []
    for x, y, z in verts:
        x, y, z = x * scale, y * scale, z * scale
        out.append(
            [
                round(c * x - s * y + location[0], 9),
                round(s * x + c * y + location[1], 9),
                round(z + location[2], 9),
            ]
        )
    return out


def mesh(name, verts, faces, material):
    return {"name": name, "vertices": verts, "faces": faces, "material": material}


def checkerboard(name, nx, ny, tile, centre, mats):
    """nx x ny square tiles in the plane z = centre[2], facing up, alternating two materials."""
    x0 = centre[0] - nx * tile / 2
    y0 = centre[1] - ny * tile / 2
    verts = [
        [round(x0 + i * tile, 9), round(y0 + j * tile, 9), float(centre[2])]
        for j in range(ny + 1)
        for i in range(nx + 1)
    ]
    faces, material = [], []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            faces.append([a, a + 1, a + nx + 2, a + nx + 1])
            material.append(mats[(i + j) % 2])
    return mesh(name, verts, faces, material)


def box(name, size, location, material, rot_z_deg=0.0):
    sx, sy, sz = (s / 2 for s in size)
    v = [[x, y, z] for z in (0.0, 2 * sz) for y in (-sy, sy) for x in (-sx, sx)]
    f = [[0, 1, 3, 2], [4, 5, 7, 6], [0, 1, 5, 4], [1, 3, 7, 5], [3, 2, 6, 7], [2, 0, 4, 6]]
    verts = _place(v, location, rot_z_deg)
    return mesh(name, verts, _outward(verts, f), material)


def _ring(n, radius, z, phase=0.0):
    return [
        [
            radius * math.cos(2 * math.pi * k / n + phase),
            radius * math.sin(2 * math.pi * k / n + phase),
            z,
        ]
        for k in range(n)
    ]


def prism(name, n, radius, height, location, material, rot_z_deg=0.0):
    """A regular n-sided prism standing on z = location[2]: two n-gon caps and n quads."""
    v = _ring(n, radius, 0.0) + _ring(n, radius, height)
    f = [list(range(n)), list(range(n, 2 * n))]
    f += [[k, (k + 1) % n, n + (k + 1) % n, n + k] for k in range(n)]
    verts = _place(v, location, rot_z_deg)
    return mesh(name, verts, _outward(verts, f), material)


def pyramid(name, n, radius, height, location, material, rot_z_deg=0.0):
    """A regular n-sided pyramid: an n-gon base and n triangles."""
    v = _ring(n, radius, 0.0) + [[0.0, 0.0, height]]
    f = [list(range(n))] + [[k, (k + 1) % n, n] for k in range(n)]
    verts = _place(v, location, rot_z_deg)
    return mesh(name, verts, _outward(verts, f), material)


def uv_sphere(name, segments, rings, radius, location, material):
    """segments x rings facets: a fan of triangles at each pole, quads between."""
    v = [[0.0, 0.0, radius]]
    for i in range(1, rings):
        theta = math.pi * i / rings
        v += _ring(segments, radius * math.sin(theta), radius * math.cos(theta))
    v.append([0.0, 0.0, -radius])
    south = len(v) - 1

    def at(i, k):  # vertex k of latitude circle i (1 .. rings-1)
        return 1 + (i - 1) * segments + k % segments

    f = [[0, at(1, k), at(1, k + 1)] for k in range(segments)]
    for i in range(1, rings - 1):
        f += [[at(i, k), at(i + 1, k), at(i + 1, k + 1), at(i, k + 1)] for k in range(segments)]
    f += [[at(rings - 1, k), south, at(rings - 1, k + 1)] for k in range(segments)]
    verts = _place(v, location)
    return mesh(name, verts, _outward(verts, f), material)


def _icosahedron_unit():
    phi = (1 + 5**0.5) / 2
    v = []
    for a in (-1.0, 1.0):
        for b in (-phi, phi):
            v += [[0.0, a, b], [a, b, 0.0], [b, 0.0, a]]

    # faces: the triples of vertices at mutual distance 2 (the edge length)
    def d2(i, j):
        return sum((v[i][k] - v[j][k]) ** 2 for k in range(3))

    n = len(v)
    faces = [
        [i, j, k]
        for i in range(n)
        for j in range(i + 1, n)
        for k in range(j + 1, n)
        if abs(d2(i, j) - 4) < 1e-9 and abs(d2(j, k) - 4) < 1e-9 and abs(d2(i, k) - 4) < 1e-9
    ]
    return v, faces


def icosahedron(name, radius, location, material, rot_z_deg=0.0):
    v, f = _icosahedron_unit()
    r0 = math.sqrt(_dot(v[0], v[0]))
    verts = _place([[c * radius / r0 for c in p] for p in v], location, rot_z_deg)
    return mesh(name, verts, _outward(verts, f), material)


def dodecahedron(name, radius, location, material, rot_z_deg=0.0):
    """The dual of the icosahedron: its 20 face centres, one pentagon around each vertex."""
    iv, ifaces = _icosahedron_unit()
    centres = [_mean([iv[i] for i in f]) for f in ifaces]
    faces = []
    for vi, axis in enumerate(iv):
        around = [k for k, f in enumerate(ifaces) if vi in f]
        # order the five centres by angle about the vertex's axis
        ref = _sub(centres[around[0]], axis)
        a2 = _dot(axis, axis)

        def angle(k, ref=ref, axis=axis, a2=a2):
            p = _sub(centres[k], axis)
            p = [p[i] - _dot(p, axis) / a2 * axis[i] for i in range(3)]
            r = [ref[i] - _dot(ref, axis) / a2 * axis[i] for i in range(3)]
            cross = [
                r[1] * p[2] - r[2] * p[1],
                r[2] * p[0] - r[0] * p[2],
                r[0] * p[1] - r[1] * p[0],
            ]
            return math.atan2(_dot(cross, axis) / math.sqrt(a2), _dot(r, p))

        faces.append(sorted(around, key=angle))
    r0 = math.sqrt(_dot(centres[0], centres[0]))
    verts = _place([[c * radius / r0 for c in p] for p in centres], location, rot_z_deg)
    return mesh(name, verts, _outward(verts, faces), material)


def standing_ngon(name, n, radius, base_centre, yaw_deg, material, phase_deg=90.0):
    """A regular n-gon standing vertically, its lowest point at base_centre, facing -y rotated
    by yaw_deg about z."""
    pts = []
    lowest = min(math.sin(2 * math.pi * k / n + math.radians(phase_deg)) for k in range(n))
    for k in range(n):
        a = 2 * math.pi * k / n + math.radians(phase_deg)
        pts.append([radius * math.cos(a), 0.0, radius * (math.sin(a) - lowest)])
    verts = _place(pts, base_centre, yaw_deg)
    return mesh(name, verts, [list(range(n))], material)


def rectangle(name, corners, material):
    return mesh(name, [list(map(float, c)) for c in corners], [[0, 1, 2, 3]], material)


# ---------------------------------------------------------------- lights and camera


def point(position, intensity):
    return {
        "type": "point",
        "position": list(position),
        "color": [1.0, 1.0, 1.0],
        "intensity": intensity,
    }


def spot(position, target, angle_deg, intensity, blend=0.15):
    direction = [round(c, 9) for c in _sub(target, position)]
    return {
        "type": "spot",
        "position": list(position),
        "direction": direction,
        "angle_deg": angle_deg,
        "blend": blend,
        "color": [1.0, 1.0, 1.0],
        "intensity": intensity,
    }


def scene_dict(k, meshes, palette, lights, eye, look_at, fov=None):
    camera = camera_json(
        list(eye), list(look_at), [0.0, 0.0, 1.0], FOV[k] if fov is None else fov, WIDTH, HEIGHT
    )
    return scene_json(
        camera,
        palette.entries(),
        meshes,
        lights,
        background=[0.0, 0.0, 0.0],
        ambient=[0.1, 0.1, 0.1],
        max_depth=PAPER[k]["depth"],
        head={"name": f"paper_scene_{k}", "description": DESCRIPTIONS[k]},
    )


# ---------------------------------------------------------------- the eight scenes


def scene_1(fov=None):
    m = Palette()
    meshes = [
        checkerboard("checkerboard", 8, 8, 1.0, (0, 0, 0), (m("checker dark"), m("checker light"))),
        box("glass cube", (1.6, 1.6, 1.6), (-1.4, 0.6, 0.0), m("glass"), rot_z_deg=30),
        prism("mirror octagonal prism", 8, 0.8, 2.2, (1.4, 1.4, 0.0), m("mirror")),
        pyramid("pentagonal pyramid", 5, 0.8, 1.5, (1.6, -1.6, 0.0), m("yellow"), 10),
        pyramid("square pyramid", 4, 0.9, 1.3, (-1.5, -1.8, 0.0), m("red"), 20),
    ]
    lights = [point((3.0, -5.0, 6.0), 0.6), spot((-2.5, -2.5, 6.0), (-1.0, 0.5, 0.0), 40, 0.5)]
    return scene_dict(1, meshes, m, lights, (0.0, -9.0, 5.5), (0.0, 0.0, 0.4), fov)


def scene_2(fov=None):
    m = Palette()
    meshes = [
        checkerboard("checkerboard", 7, 8, 1.0, (0, 0, 0), (m("checker light"), m("checker dark"))),
    ]
    # the mirror wall: 2 rows x 4 panels at y = 4, a small gap between panels
    panels, pf = [], []
    for r in range(2):
        for c in range(4):
            x0, z0 = -3.5 + c * 1.75 + 0.03, r * 1.25 + 0.03
            x1, z1 = x0 + 1.69, z0 + 1.19
            b = len(panels)
            panels += [[x0, 4.0, z0], [x1, 4.0, z0], [x1, 4.0, z1], [x0, 4.0, z1]]
            pf.append([b, b + 3, b + 2, b + 1])  # facing -y, towards the camera
    meshes.append(mesh("mirror wall", panels, pf, m("mirror")))
    meshes += [
        dodecahedron("dodecahedron", 0.9, (-1.7, 0.8, 0.9), m("blue"), 15),
        icosahedron("glass icosahedron", 0.95, (0.4, -0.6, 0.95), m("glass"), 5),
        box("cube", (1.1, 1.1, 1.1), (1.9, 1.3, 0.0), m("yellow"), rot_z_deg=-25),
    ]
    lights = [point((-3.0, -5.0, 6.0), 0.6), spot((3.0, -3.0, 5.0), (0.5, 0.0, 0.0), 45, 0.5)]
    return scene_dict(2, meshes, m, lights, (1.0, -9.5, 4.5), (0.0, 0.5, 0.9), fov)


def scene_3(fov=None):
    m = Palette()
    kinds = ("glass", "mirror", "red", "blue", "green", "yellow")
    meshes = []
    for k in range(11):
        a = 2 * math.pi * k / 11
        h = 0.8 + 0.25 * (k % 4)
        meshes.append(
            prism(
                f"column {k + 1}",
                6,
                0.35,
                h,
                (2.2 * math.cos(a), 2.2 * math.sin(a), 0.0),
                m(kinds[k % len(kinds)]),
                rot_z_deg=11 * k,
            )
        )
    lights = [point((2.0, -4.0, 7.0), 0.6), spot((-1.0, 1.0, 6.0), (0.0, 0.0, 0.0), 50, 0.5)]
    return scene_dict(3, meshes, m, lights, (0.0, -8.0, 7.0), (0.0, 0.0, 0.5), fov)


def _scene_648(k, lights, fov=None):
    m = Palette()
    meshes = [
        checkerboard(
            "checkerboard", 12, 18, 0.5, (0, 0, 0), (m("checker dark"), m("checker light"))
        ),
        uv_sphere("glass sphere", 24, 18, 1.2, (0.0, 0.3, 1.4), m("glass")),
    ]
    return scene_dict(k, meshes, m, lights, (0.0, -24.0, 12.0), (0.0, 0.0, 0.8), fov)


def scene_4(fov=None):
    lights = [point((3.0, -4.0, 6.0), 0.6), spot((-2.0, -1.0, 6.0), (0.0, 0.3, 0.0), 40, 0.5)]
    return _scene_648(4, lights, fov)


def _three_points():
    return [
        point((3.0, -4.0, 6.0), 0.4),
        point((-4.0, -2.0, 5.0), 0.35),
        point((0.0, 5.0, 7.0), 0.3),
    ]


def scene_7(fov=None):
    return _scene_648(7, _three_points(), fov)


def scene_8(fov=None):
    return _scene_648(8, _three_points(), fov)


def scene_5(fov=None):
    m = Palette()
    meshes = [
        rectangle("floor", [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], m("white")),
        rectangle(
            "mirror",
            [[-2.6, 2.2, 0], [0.6, 3.0, 0], [0.6, 3.0, 2.4], [-2.6, 2.2, 2.4]],
            m("mirror"),
        ),
        standing_ngon("glass hexagon", 6, 0.9, (0.9, -0.3, 0.0), -20, m("glass")),
        standing_ngon("red pentagon", 5, 0.8, (-1.3, 0.2, 0.0), 25, m("red")),
        standing_ngon("yellow triangle", 3, 0.8, (1.8, 1.4, 0.0), -40, m("yellow")),
    ]
    lights = [point((2.5, -4.0, 5.0), 0.6), spot((-2.0, -2.0, 5.0), (-0.8, 0.5, 0.0), 45, 0.5)]
    return scene_dict(5, meshes, m, lights, (0.0, -8.0, 4.0), (0.0, 0.0, 0.6), fov)


def scene_6(fov=None):
    m = Palette()
    meshes = [
        rectangle("floor", [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], m("white")),
        rectangle(
            "mirror",
            [[-3.0, 2.8, 0], [3.0, 2.8, 0], [3.0, 2.8, 2.2], [-3.0, 2.8, 2.2]],
            m("mirror"),
        ),
        box("glass cube", (1.3, 1.3, 1.3), (0.6, 0.0, 0.0), m("glass"), rot_z_deg=35),
        standing_ngon("blue octagon", 8, 0.8, (-1.5, 0.8, 0.0), 20, m("blue"), phase_deg=22.5),
        standing_ngon("green triangle", 3, 0.7, (-1.0, -1.5, 0.0), -30, m("green")),
    ]
    lights = [point((-2.5, -4.0, 5.0), 0.6), spot((2.5, -2.0, 5.0), (0.6, 0.0, 0.0), 40, 0.5)]
    return scene_dict(6, meshes, m, lights, (0.5, -8.0, 4.0), (0.0, 0.3, 0.6), fov)


BUILDERS = {
    1: scene_1,
    2: scene_2,
    3: scene_3,
    4: scene_4,
    5: scene_5,
    6: scene_6,
    7: scene_7,
    8: scene_8,
}


def build(k: int, fov: float | None = None) -> dict:
    """Scene k of Table 3 as a contract dict (1024 x 768)."""
    return BUILDERS[k](fov)


def material_slots(entry: dict) -> tuple[list[int], list[int]]:
    """A mesh's materials as Blender's slots: the scene's material indices its faces use
    (sorted), and each face's slot among them."""
    per_face = entry["material"]
    if not isinstance(per_face, list):
        per_face = [per_face] * len(entry["faces"])
    used = sorted(set(per_face))
    slot = {g: i for i, g in enumerate(used)}
    return used, [slot[g] for g in per_face]


def polygon_count(scene: dict) -> int:
    return sum(len(m["faces"]) for m in scene["meshes"])


def light_kinds(scene: dict) -> dict:
    kinds: dict = {}
    for lt in scene.get("lights", []):
        kinds[lt["type"]] = kinds.get(lt["type"], 0) + 1
    return kinds


# ---------------------------------------------------------------- coverage (needs numpy)


def primary_rays(scene: dict) -> int:
    """Algorithm A's primary rays: the pixels where a polygon is seen (raytree_core)."""
    import numpy as np

    from ..algorithms.primary import primary_visibility
    from ..geometry.scene import load_scene

    ids, _ = primary_visibility(load_scene(scene))
    return int(np.count_nonzero(ids >= 0))


def fit_fov(k: int, lo=5.0, hi=120.0, iterations=40) -> tuple[float, int]:
    """The field of view (rounded to 1e-3 degree) whose coverage is nearest the paper's rays_A:
    bisection, coverage falling as the field of view widens."""
    target = PAPER[k]["rays_A"]
    for _ in range(iterations):
        mid = (lo + hi) / 2
        if primary_rays(build(k, mid)) > target:
            lo = mid
        else:
            hi = mid
        if hi - lo < 1e-3:
            break
    fov = round((lo + hi) / 2, 3)
    return fov, primary_rays(build(k, fov))


def scene_numbers(text: str) -> list[int]:
    """``--scenes 1,4``: the scene numbers of Table 3, each once, in the order given (all
    eight for an empty text); UsageError for anything else."""
    if not text:
        return list(SCENES)
    out = []
    for part in text.split(","):
        try:
            k = int(part)
        except ValueError:
            raise UsageError(f"--scenes: '{part}' is not a scene number (1 to 8)") from None
        if k not in PAPER:
            raise UsageError(f"--scenes: there is no scene {k} in Table 3 (1 to 8)")
        if k not in out:
            out.append(k)
    return out
