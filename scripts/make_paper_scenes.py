"""Builds the eight scenes of the paper's Table 3 (da Cunha & Freitas 1987) in code, and writes
each as scene JSON and as a .blend file:

    python scripts/make_paper_scenes.py [--out DIR] [--no-blend] [--blender EXE]
    python scripts/make_paper_scenes.py --fit          # re-derive the cameras' fields of view
    python scripts/make_paper_scenes.py --check        # A's primary rays at 1024x768 vs the paper

writes ``DIR/paper_scene_<k>.json`` (default DIR: blend_samples/) and then, through Debian's
Blender 3.4 (``blender -b --factory-startup --python`` this same file), ``paper_scene_<k>.blend``
from those JSON files (a file saved by 3.4 opens in 3.4 and in 5.0).

Each scene matches one row of Table 3: the same number of polygons (n-gons where natural), the
same lights (a point and a spot; three points in scenes 7 and 8), the same tree depth, and a
camera whose field of view makes Algorithm A shoot, at 1024x768, within 5% of the paper's number
of rays (the paper counts primary rays: see docs/paper-tables.md). The fields of view in ``FOV``
were found by ``--fit`` (bisection on the covered pixel count, with raytree_core's own primary
visibility); the build itself is plain arithmetic, so the same files come out on every machine.

Reading of the paper's "Nivel da ART": the number of levels of the ray tree, counting the primary
hit as level 1, which is the contract's ``max_depth`` (1 = primary hit alone, 2 = one generation
of reflected and transmitted rays). So level 2 -> max_depth 2, level 3 -> max_depth 3.

The scenes (black background, objects lit by the paper's kinds of lamps):
  1  91 polygons: a glass cube, a mirror octagonal prism and two pyramids on an 8x8 checkerboard.
  2 102 polygons: a dodecahedron, a glass icosahedron and a cube on a 7x8 checkerboard before a
     mirror wall of eight panels.
  3  88 polygons: eleven hexagonal columns (glass, mirror, plastic) in a ring, small in the frame.
  4 648 polygons: a glass sphere of 432 facets over a 12x18 checkerboard, small in the frame.
  5   5 polygons: a floor, a mirror, a glass hexagon, a pentagon and a triangle.
  6  10 polygons: a floor, a mirror, a glass cube, an octagon and a triangle.
  7 scene 4 under three point lamps.
  8 scene 7 with one more level of the ray tree.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import shutil
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

DEFAULT_OUT = os.path.join(REPO, "blend_samples")
WIDTH, HEIGHT = 1024, 768

# The paper's Table 3, as far as the scenes are concerned: polygons, tree level, lights, rays_A.
PAPER = {
    1: {"polygons": 91, "depth": 2, "lights": {"point": 1, "spot": 1}, "rays_A": 292483},
    2: {"polygons": 102, "depth": 2, "lights": {"point": 1, "spot": 1}, "rays_A": 247570},
    3: {"polygons": 88, "depth": 2, "lights": {"point": 1, "spot": 1}, "rays_A": 61094},
    4: {"polygons": 648, "depth": 2, "lights": {"point": 1, "spot": 1}, "rays_A": 38506},
    5: {"polygons": 5, "depth": 2, "lights": {"point": 1, "spot": 1}, "rays_A": 189727},
    6: {"polygons": 10, "depth": 2, "lights": {"point": 1, "spot": 1}, "rays_A": 237923},
    7: {"polygons": 648, "depth": 2, "lights": {"point": 3}, "rays_A": 38506},
    8: {"polygons": 648, "depth": 3, "lights": {"point": 3}, "rays_A": 38506},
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
            out.append(
                {k: m[k] for k in ("name", "color", "ka", "kd", "ks", "shininess", "kt", "ior")}
            )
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
    return {
        "format": "raytree-scene",
        "version": 1,
        "name": f"paper_scene_{k}",
        "description": DESCRIPTIONS[k],
        "camera": {
            "eye": list(eye),
            "look_at": list(look_at),
            "up": [0.0, 0.0, 1.0],
            "fov_deg": FOV[k] if fov is None else fov,
            "width": WIDTH,
            "height": HEIGHT,
        },
        "background": [0.0, 0.0, 0.0],
        "ambient": [0.1, 0.1, 0.1],
        "max_depth": PAPER[k]["depth"],
        "materials": palette.entries(),
        "meshes": meshes,
        "lights": lights,
    }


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


def polygon_count(scene: dict) -> int:
    return sum(len(m["faces"]) for m in scene["meshes"])


def light_kinds(scene: dict) -> dict:
    kinds: dict = {}
    for lt in scene["lights"]:
        kinds[lt["type"]] = kinds.get(lt["type"], 0) + 1
    return kinds


# ---------------------------------------------------------------- coverage (needs numpy)


def primary_rays(scene: dict) -> int:
    """Algorithm A's primary rays: the pixels where a polygon is seen (raytree_core)."""
    import numpy as np

    from raytree_core import load_scene
    from raytree_core.algorithms.primary import primary_visibility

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


# ---------------------------------------------------------------- .blend (inside Blender)


def _blend_material(bpy, entry):
    mat = bpy.data.materials.new(entry["name"])
    color = entry["color"]
    mat.diffuse_color = (*color, 1.0)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    glass = entry["kt"] > 0
    mirror = entry["ks"] >= 0.5 and not glass
    values = {
        "Base Color": (*color, 1.0),
        "Metallic": 1.0 if mirror else 0.0,
        "Roughness": 0.02 if (mirror or glass) else 0.45,
        "IOR": entry["ior"] if glass else 1.45,
        "Transmission Weight|Transmission": entry["kt"] if glass else 0.0,
    }
    for names, value in values.items():
        for sock in names.split("|"):
            if node.inputs.get(sock) is not None:
                node.inputs[sock].default_value = value
                break
    # RayTree's own coefficients (the add-on's material.raytree, "Override" on): the paper's
    # values exactly, whatever the mapping from the Principled BSDF would give.
    mat["raytree"] = {
        "use_override": 1,
        **{k: float(entry[k]) for k in ("ka", "kd", "ks", "shininess", "kt", "ior")},
    }
    return mat


def _look_matrix(Matrix, eye, forward, up):
    """A world matrix whose -Z looks along forward with +Y as near ``up`` as possible."""
    import math as _m

    def norm(v):
        n = _m.sqrt(sum(c * c for c in v))
        return [c / n for c in v]

    f = norm(forward)
    r = norm(
        [f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]]
    )
    u = [r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]]
    z = [-c for c in f]
    return Matrix(
        (
            (r[0], u[0], z[0], eye[0]),
            (r[1], u[1], z[1], eye[1]),
            (r[2], u[2], z[2], eye[2]),
            (0.0, 0.0, 0.0, 1.0),
        )
    )


def write_blend(scene: dict, path: str) -> None:
    """Saves a contract scene as a .blend: one mesh object per mesh (n-gons kept), point and
    spot lamps, the camera (horizontal sensor fit: fov_deg is the full horizontal angle)."""
    import bpy
    from mathutils import Matrix

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.context.preferences.filepaths.save_version = 0  # no .blend1 beside the file
    sc = bpy.context.scene
    sc.name = scene["name"]
    sc.render.resolution_x = scene["camera"]["width"]
    sc.render.resolution_y = scene["camera"]["height"]
    sc.render.resolution_percentage = 100
    world = bpy.data.worlds.new("World")
    world.color = scene["background"]
    sc.world = world
    # RayTree's scene settings (the add-on's scene.raytree), stored as its properties are.
    sc["raytree"] = {
        "max_depth": int(scene["max_depth"]),
        "mesh": 4,
        "ambient": [float(c) for c in scene["ambient"]],
        "background": [float(c) for c in scene["background"]],
    }
    sc["raytree_description"] = scene["description"]
    mats = [_blend_material(bpy, e) for e in scene["materials"]]
    for entry in scene["meshes"]:
        data = bpy.data.meshes.new(entry["name"])
        data.from_pydata(
            [tuple(v) for v in entry["vertices"]], [], [tuple(f) for f in entry["faces"]]
        )
        per_face = entry["material"]
        if not isinstance(per_face, list):
            per_face = [per_face] * len(entry["faces"])
        used = sorted(set(per_face))
        for g in used:
            data.materials.append(mats[g])
        slot = {g: i for i, g in enumerate(used)}
        data.polygons.foreach_set("material_index", [slot[g] for g in per_face])
        data.update()
        obj = bpy.data.objects.new(entry["name"], data)
        sc.collection.objects.link(obj)
    for i, lt in enumerate(scene["lights"]):
        kind = {"point": "POINT", "spot": "SPOT"}[lt["type"]]
        name = f"{lt['type']} {i + 1}"
        light = bpy.data.lights.new(name, kind)
        light.color = lt["color"]
        light.energy = 1000.0 * lt["intensity"]  # the add-on's 1000 W = intensity 1
        light.shadow_soft_size = 0.0  # the paper's hard shadows
        obj = bpy.data.objects.new(name, light)
        if kind == "SPOT":
            light.spot_size = math.radians(lt["angle_deg"])
            light.spot_blend = lt["blend"]
            obj.matrix_world = _look_matrix(Matrix, lt["position"], lt["direction"], [0, 0, 1])
        else:
            obj.location = lt["position"]
        sc.collection.objects.link(obj)
    cam = scene["camera"]
    data = bpy.data.cameras.new("Camera")
    data.sensor_fit = "HORIZONTAL"
    data.sensor_width = 36.0
    data.lens = 18.0 / math.tan(math.radians(cam["fov_deg"]) / 2)
    data.clip_start, data.clip_end = 0.01, 1000.0
    obj = bpy.data.objects.new("Camera", data)
    forward = [cam["look_at"][i] - cam["eye"][i] for i in range(3)]
    obj.matrix_world = _look_matrix(Matrix, cam["eye"], forward, cam["up"])
    sc.collection.objects.link(obj)
    sc.camera = obj
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)


def blender_main(argv) -> int:
    """Inside Blender: every paper_scene_<k>.json of --out to paper_scene_<k>.blend."""
    p = argparse.ArgumentParser(prog="make_paper_scenes.py (in Blender)")
    p.add_argument("--blend-only", action="store_true")
    p.add_argument("--out", default=DEFAULT_OUT)
    p.add_argument("--scenes", default="")
    args = p.parse_args(argv)
    wanted = _scene_list(args.scenes)
    for k in wanted:
        src = os.path.join(args.out, f"paper_scene_{k}.json")
        with open(src, encoding="utf-8") as fh:
            scene = json.load(fh)
        dst = os.path.join(os.path.abspath(args.out), f"paper_scene_{k}.blend")
        write_blend(scene, dst)
        print(f"make_paper_scenes: wrote {dst}", file=sys.stderr)
    return 0


# ---------------------------------------------------------------- command line


class UsageError(Exception):
    pass


def _scene_list(text: str) -> list[int]:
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
        out.append(k)
    return out


def write_json(scene: dict, path: str) -> None:
    """Through a temporary file beside ``path`` (the core's writer): never a half-written scene."""
    from raytree_core.io.imageio import write_text

    write_text(path, json.dumps(scene, indent=1) + "\n")


def main(argv=None) -> int:
    from raytree_core.io.cli import OneLineParser

    p = OneLineParser(
        description="Build the eight scenes of the paper's Table 3 (JSON and .blend)."
    )
    p.add_argument("--out", default=DEFAULT_OUT, help="output folder (default blend_samples/)")
    p.add_argument("--scenes", default="", help="comma-separated scene numbers (default all)")
    p.add_argument("--no-blend", action="store_true", help="write the JSON files only")
    p.add_argument("--blender", default="blender", help="Blender 3.4 executable for the .blend")
    p.add_argument(
        "--fit",
        action="store_true",
        help="print the fields of view that match "
        "the paper's rays_A (the FOV table of this script) and exit",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help="print A's primary rays at 1024x768 beside the paper's and exit",
    )
    args = p.parse_args(argv)
    try:
        wanted = _scene_list(args.scenes)
        if args.fit:
            for k in wanted:
                fov, rays = fit_fov(k)
                dev = 100 * (rays / PAPER[k]["rays_A"] - 1)
                print(f"    {k}: {fov},  # {rays} primary rays ({dev:+.2f}% of the paper's)")
            return 0
        if args.check:
            bad = 0
            for k in wanted:
                rays = primary_rays(build(k))
                dev = rays / PAPER[k]["rays_A"] - 1
                bad += abs(dev) > TOLERANCE
                print(
                    f"scene {k}: {polygon_count(build(k))} polygons, A's primary rays {rays} "
                    f"(paper {PAPER[k]['rays_A']}, {100 * dev:+.2f}%)"
                )
            return 1 if bad else 0
        os.makedirs(args.out, exist_ok=True)
        for k in wanted:
            path = os.path.join(args.out, f"paper_scene_{k}.json")
            write_json(build(k), path)
            print(f"make_paper_scenes: wrote {path}", file=sys.stderr)
        if args.no_blend:
            return 0
        exe = shutil.which(args.blender)
        if exe is None:
            raise UsageError(
                f"cannot find Blender ('{args.blender}'): the JSON files are written; install "
                "Debian's blender (3.4) or pass --blender EXE, or --no-blend"
            )
        cmd = [
            exe,
            "-b",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python",
            os.path.abspath(__file__),
            "--",
            "--blend-only",
            "--out",
            os.path.abspath(args.out),
        ]
        if args.scenes:
            cmd += ["--scenes", args.scenes]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            tail = (proc.stderr or proc.stdout).strip().splitlines()[-1:] or ["(no output)"]
            raise UsageError(f"Blender failed ({proc.returncode}): {tail[0]}")
        sys.stderr.write(
            "".join(line + "\n" for line in proc.stderr.splitlines() if "make_paper_scenes" in line)
        )
        return 0
    except UsageError as exc:
        print(f"make_paper_scenes.py: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"make_paper_scenes.py: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2


def _in_blender() -> bool:
    try:
        import bpy  # noqa: F401
    except ImportError:
        return False
    return "--blend-only" in sys.argv


if __name__ == "__main__":
    if _in_blender():
        argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
        try:
            code = blender_main(argv)
        except (UsageError, OSError) as exc:
            print(f"make_paper_scenes.py: error: {exc}", file=sys.stderr)
            code = 2
        sys.exit(code)
    sys.exit(main())
