"""Scenes built in code as scene JSON dicts (the contract of geometry/scene.py): the shared
shape of a scene, its camera and its materials, the benchmark's synthetic terrain, and the
hand-made sample room of blend_samples/room.json. The standard library and numpy only; the
key order is the one the committed JSON files were written with, so they come out the same."""

from __future__ import annotations

import math

import numpy as np

MATERIAL_KEYS = ("name", "color", "ka", "kd", "ks", "shininess", "kt", "ior")


def material_json(name, color, ka, kd, ks, shininess, kt=0.0, ior=1.0) -> dict:
    """A material of the paper's model: ambient, diffuse, specular (Phong), transmission."""
    return dict(zip(MATERIAL_KEYS, (name, color, ka, kd, ks, shininess, kt, ior), strict=True))


def camera_json(eye, look_at, up, fov_deg, width, height) -> dict:
    return {
        "eye": eye,
        "look_at": look_at,
        "up": up,
        "fov_deg": fov_deg,
        "width": width,
        "height": height,
    }


def scene_json(camera, materials, meshes, lights, background, ambient, max_depth, head=None):
    """A whole scene; ``head`` (name, description) goes between the version and the camera."""
    return {
        "format": "raytree-scene",
        "version": 1,
        **(head or {}),
        "camera": camera,
        "background": background,
        "ambient": ambient,
        "max_depth": max_depth,
        "materials": materials,
        "meshes": meshes,
        "lights": lights,
    }


# ---------------------------------------------------------------- the benchmark's terrain


def _terrain_mesh(n_polygons):
    """About ``n_polygons - 5`` triangles: a grid of nx x ny quads cut in two (planar)."""
    tri = max(2, n_polygons - 5)
    ny = max(1, int(round(np.sqrt(tri / 2 * 3 / 4))))
    nx = max(1, int(round(tri / 2 / ny)))
    X, Y = np.meshgrid(np.linspace(-8, 8, nx + 1), np.linspace(-6, 6, ny + 1), indexing="xy")
    Z = 0.6 * np.sin(X * 1.3) * np.cos(Y * 1.1) + 0.25 * np.sin(3.1 * X + 2.3 * Y)
    verts = np.stack([X, Y, Z], -1).reshape(-1, 3)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return {"name": "terrain", "vertices": verts.tolist(), "faces": faces.tolist()}


def terrain_scene(n_polygons, width=640, height=480, depth=2, lights=2):
    """About ``n_polygons`` polygons: a rolling terrain of triangles (ks = 0.3, so every hit
    spawns a reflected ray) inside a box of five walls, seen from inside, ``lights`` point
    lights."""
    L = 10.0
    box = [[-L, -L, -2], [L, -L, -2], [L, L, -2], [-L, L, -2]]
    box += [[-L, -L, 8], [L, -L, 8], [L, L, 8], [-L, L, 8]]
    walls = [[0, 3, 2, 1], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]

    def mat(name, color, ks):
        return {"name": name, "color": color, "ka": 0.2, "kd": 0.7, "ks": ks}

    return scene_json(
        camera_json([0, -9.5, 6], [0, 0, 0], [0, 0, 1], 60, width, height),
        [mat("ground", [0.5, 0.7, 0.4], 0.3), mat("wall", [0.8, 0.7, 0.6], 0.0)],
        [
            _terrain_mesh(n_polygons),
            {"name": "box", "vertices": box, "faces": walls, "material": 1},
        ],
        [
            {"type": "point", "position": [4 * (-1) ** i, -3 + 2 * i, 6], "intensity": 0.6}
            for i in range(lights)
        ],
        background=[0.05, 0.05, 0.08],
        ambient=[0.1, 0.1, 0.1],
        max_depth=depth,
    )


# ---------------------------------------------------------------- the sample room


def box(cx, cy, z0, sx, sy, sz, material):
    x0, x1, y0, y1, z1 = cx - sx / 2, cx + sx / 2, cy - sy / 2, cy + sy / 2, z0 + sz
    v = [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]]
    v += [[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]
    # outward normals by right-handed winding
    f = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    return {"name": "box", "vertices": v, "faces": f, "material": material}


def prism(cx, cy, z0, radius, height, sides, material):
    ring = [
        [
            cx + radius * math.cos(2 * math.pi * k / sides),
            cy + radius * math.sin(2 * math.pi * k / sides),
        ]
        for k in range(sides)
    ]
    v = [[x, y, z0] for x, y in ring] + [[x, y, z0 + height] for x, y in ring]
    bottom = list(range(sides - 1, -1, -1))
    top = list(range(sides, 2 * sides))
    sides_f = [[k, (k + 1) % sides, sides + (k + 1) % sides, sides + k] for k in range(sides)]
    return {"name": "prism", "vertices": v, "faces": [bottom, top, *sides_f], "material": material}


def quad(name, corners, material):
    return {"name": name, "vertices": corners, "faces": [[0, 1, 2, 3]], "material": material}


# name, colour, ka, kd, ks, shininess, kt, ior
ROOM_MATERIALS = (
    ("floor", [0.75, 0.7, 0.6], 1.0, 0.8, 0.1, 20.0, 0.0, 1.0),
    ("wall", [0.6, 0.7, 0.8], 1.0, 0.8, 0.0, 10.0, 0.0, 1.0),
    ("mirror", [0.9, 0.9, 0.9], 0.2, 0.1, 0.9, 80.0, 0.0, 1.0),
    ("glass", [0.7, 0.9, 0.8], 0.3, 0.2, 0.2, 60.0, 0.6, 1.3),
    ("red", [0.85, 0.2, 0.15], 1.0, 0.8, 0.3, 30.0, 0.0, 1.0),
    ("blue", [0.2, 0.3, 0.85], 1.0, 0.8, 0.4, 40.0, 0.0, 1.0),
)


def _room_meshes():
    return [
        quad("floor", [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], 0),
        quad("back wall", [[-3, 3, 0], [3, 3, 0], [3, 3, 3], [-3, 3, 3]], 1),
        quad("left wall", [[-3, -3, 0], [-3, 3, 0], [-3, 3, 3], [-3, -3, 3]], 1),
        quad(
            "mirror",
            [[-2.98, -1.2, 0.4], [-2.98, 1.8, 0.4], [-2.98, 1.8, 2.2], [-2.98, -1.2, 2.2]],
            2,
        ),
        quad(
            "glass sheet",
            [[0.2, -1.2, 0.0], [1.6, -0.6, 0.0], [1.6, -0.6, 1.6], [0.2, -1.2, 1.6]],
            3,
        ),
        box(-0.9, 0.8, 0.0, 1.0, 1.0, 1.0, 4),
        prism(1.3, 1.3, 0.0, 0.6, 1.4, 6, 5),
    ]


def room(width=320, height=240):
    """A room (floor, back and left walls) with a mirror on the left wall, a transparent
    sheet, a box and a hexagonal prism (n-gon caps), under a point lamp and a spot lamp."""
    lights = [
        {"type": "point", "position": [1.5, -2.0, 2.8], "color": [1.0, 1.0, 1.0], "intensity": 0.7},
        {
            "type": "spot",
            "position": [-0.5, -0.5, 2.9],
            "direction": [-0.1, 0.35, -1.0],
            "angle_deg": 50.0,
            "blend": 0.2,
            "color": [1.0, 0.95, 0.8],
            "intensity": 0.6,
        },
    ]
    return scene_json(
        camera_json([1.6, -5.6, 1.9], [-0.2, 0.6, 0.9], [0, 0, 1], 55.0, width, height),
        [material_json(*m) for m in ROOM_MATERIALS],
        _room_meshes(),
        lights,
        background=[0.02, 0.02, 0.03],
        ambient=[0.12, 0.12, 0.12],
        max_depth=3,
    )


# ---------------------------------------------------------------- dense meshes and the Cornell box


def scan_mesh(n_polygons):
    """A scanned-like closed surface of about ``n_polygons`` small triangles: a cube's six faces
    gridded and projected on a sphere (no poles, so no slivers piling up), stretched into a
    standing figure (faces three times taller than wide on its sides: long thin faces) and
    displaced by a few octaves of sines (bumps at several scales, as a scan of a real object
    has). Returns (vertices (n, 3) float64, faces (m, 3) int64); ``n_polygons`` // 12 cells per
    cube face side squared, so 70,000 gives 69,312 triangles and 1,000,000 gives 1,002,252."""
    n = max(1, int(round(math.sqrt(n_polygons / 12))))
    s = np.linspace(-1.0, 1.0, n + 1)
    U, V = np.meshgrid(s, s, indexing="xy")
    one = np.ones_like(U)
    patches = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            p = [U, V * sign, one * sign]  # winding flips with the sign: outward normals
            patches.append(np.stack(p[3 - axis :] + p[: 3 - axis], -1).reshape(-1, 3))
    cube = np.concatenate(patches)
    d = cube / np.linalg.norm(cube, axis=1, keepdims=True)
    bump = 0.06 * np.sin(7 * d[:, 0] + 3 * d[:, 2]) * np.cos(5 * d[:, 1])
    bump += 0.025 * np.sin(23 * d[:, 1] + 11 * d[:, 2]) + 0.01 * np.sin(61 * d[:, 0] - 47 * d[:, 2])
    verts = d * (1.0 + bump)[:, None] * np.array([0.6, 0.6, 1.5]) + np.array([0.0, 0.0, 1.5])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, e = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    cell = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, e], 1)])
    faces = np.concatenate([cell + k * (n + 1) ** 2 for k in range(6)])
    return verts, faces


def vertex_normals(verts, faces):
    """Per-corner normals (faces * 3, 3) of a triangle mesh shaded smooth: at each vertex the
    sum of its faces' area-weighted normals, as Blender's Shade Smooth gives."""
    face_normal = np.cross(
        verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]]
    )
    normal = np.zeros_like(verts)
    for k in range(3):
        np.add.at(normal, faces[:, k], face_normal)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    return normal[faces].reshape(-1, 3)


def scanned_scene(n_polygons, width=640, height=480, depth=2, lights=2, smooth=False):
    """About ``n_polygons`` polygons: scan_mesh's figure (slightly glossy, ks = 0.2, so every
    hit on it spawns a reflected ray) standing on a floor, ``lights`` point lights, the camera
    framing the figure; ``smooth``: the figure shaded smooth (vertex_normals), as a scan is."""
    verts, faces = scan_mesh(n_polygons - 1)
    floor = [[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]]
    figure = {"name": "scan", "vertices": verts.tolist(), "faces": faces.tolist(), "material": 0}
    if smooth:
        figure["corner_normals"] = vertex_normals(verts, faces).tolist()
    return scene_json(
        camera_json([0.0, -5.5, 2.6], [0.0, 0.0, 1.4], [0, 0, 1], 45, width, height),
        [
            material_json("scan", [0.8, 0.75, 0.7], 0.2, 0.7, 0.2, 30.0),
            material_json("floor", [0.5, 0.55, 0.6], 0.2, 0.8, 0.1, 10.0),
        ],
        [
            figure,
            quad("floor", floor, 1),
        ],
        [
            {"type": "point", "position": [3.0 * (-1) ** i, -3.0 + i, 4.5], "intensity": 0.6}
            for i in range(lights)
        ],
        background=[0.05, 0.05, 0.08],
        ambient=[0.1, 0.1, 0.1],
        max_depth=depth,
    )


def cornell_box(width=640, height=480, depth=2):
    """The Cornell box in 18 polygons: floor, ceiling, back, left (red) and right (green) walls,
    a light panel under the ceiling (a quad; the lighting is two point lights below it), a short
    and a tall box (six faces each)."""
    L = 2.0
    c = [[0, 0, 0], [L, 0, 0], [L, L, 0], [0, L, 0], [0, 0, L], [L, 0, L], [L, L, L], [0, L, L]]
    walls = [
        {"name": "floor", "vertices": c, "faces": [[0, 1, 2, 3]], "material": 0},
        {"name": "ceiling", "vertices": c, "faces": [[4, 7, 6, 5]], "material": 0},
        {"name": "back", "vertices": c, "faces": [[3, 2, 6, 7]], "material": 0},
        {"name": "left", "vertices": c, "faces": [[0, 3, 7, 4]], "material": 1},
        {"name": "right", "vertices": c, "faces": [[1, 5, 6, 2]], "material": 2},
        quad("panel", [[0.7, 0.7, 1.99], [0.7, 1.3, 1.99], [1.3, 1.3, 1.99], [1.3, 0.7, 1.99]], 0),
    ]
    boxes = [box(1.35, 0.7, 0.0, 0.55, 0.55, 0.6, 0), box(0.65, 1.25, 0.0, 0.55, 0.55, 1.2, 0)]
    return scene_json(
        camera_json([1.0, -2.8, 1.0], [1.0, 1.0, 1.0], [0, 0, 1], 40, width, height),
        [
            material_json("white", [0.75, 0.75, 0.75], 0.2, 0.8, 0.1, 10.0),
            material_json("red", [0.65, 0.06, 0.05], 0.2, 0.8, 0.1, 10.0),
            material_json("green", [0.12, 0.45, 0.15], 0.2, 0.8, 0.1, 10.0),
        ],
        walls + boxes,
        [
            {"type": "point", "position": [0.6 + 0.8 * i, 0.4, 1.9], "intensity": 0.5}
            for i in range(2)
        ],
        background=[0.0, 0.0, 0.0],
        ambient=[0.1, 0.1, 0.1],
        max_depth=depth,
    )


def box_field(n_boxes, seed, width=640, height=480, depth=2):
    """Held-out scenes for B's speed: ``n_boxes`` boxes of random sizes and four materials
    (one glossy, ks = 0.4) scattered by ``seed`` on a floor, two point lights, seen from a
    corner of the field."""
    rng = np.random.default_rng(seed)
    mats = [
        material_json("floor", [0.6, 0.6, 0.55], 0.2, 0.8, 0.1, 20.0),
        material_json("red", [0.8, 0.25, 0.2], 0.2, 0.8, 0.0, 10.0),
        material_json("blue", [0.2, 0.3, 0.8], 0.2, 0.7, 0.4, 40.0),
        material_json("white", [0.85, 0.85, 0.85], 0.2, 0.8, 0.1, 20.0),
    ]
    meshes = [quad("floor", [[-12, -12, 0], [12, -12, 0], [12, 12, 0], [-12, 12, 0]], 0)]
    for k in range(n_boxes):
        cx, cy = rng.uniform(-8, 8, size=2)
        sx, sy, sz = rng.uniform(0.4, 1.6, size=3)
        meshes.append(box(cx, cy, 0.0, sx, sy, sz * 1.5, 1 + k % 3))
    eye = [-11.0 + 3 * (seed % 3), -13.0, 6.0 + seed % 2]
    return scene_json(
        camera_json(eye, [0.0, 0.0, 0.5], [0, 0, 1], 50, width, height),
        mats,
        meshes,
        [
            {"type": "point", "position": [5.0 * (-1) ** i, 4.0 - 6 * i, 7.0], "intensity": 0.6}
            for i in range(2)
        ],
        background=[0.05, 0.05, 0.08],
        ambient=[0.1, 0.1, 0.1],
        max_depth=depth,
    )
