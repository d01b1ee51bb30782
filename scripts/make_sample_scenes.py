"""Builds the hand-made sample scenes of blend_samples/ as scene JSON (no Blender needed).

    python scripts/make_sample_scenes.py            # writes blend_samples/room.json

room.json: a room (floor, back and left walls) with a mirror on the left wall, a transparent
sheet, a box and a hexagonal prism (n-gon caps), under a point lamp and a spot lamp.
"""

from __future__ import annotations

import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "blend_samples")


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


def room(width=320, height=240):
    materials = [
        {
            "name": "floor",
            "color": [0.75, 0.7, 0.6],
            "ka": 1.0,
            "kd": 0.8,
            "ks": 0.1,
            "shininess": 20.0,
            "kt": 0.0,
            "ior": 1.0,
        },
        {
            "name": "wall",
            "color": [0.6, 0.7, 0.8],
            "ka": 1.0,
            "kd": 0.8,
            "ks": 0.0,
            "shininess": 10.0,
            "kt": 0.0,
            "ior": 1.0,
        },
        {
            "name": "mirror",
            "color": [0.9, 0.9, 0.9],
            "ka": 0.2,
            "kd": 0.1,
            "ks": 0.9,
            "shininess": 80.0,
            "kt": 0.0,
            "ior": 1.0,
        },
        {
            "name": "glass",
            "color": [0.7, 0.9, 0.8],
            "ka": 0.3,
            "kd": 0.2,
            "ks": 0.2,
            "shininess": 60.0,
            "kt": 0.6,
            "ior": 1.3,
        },
        {
            "name": "red",
            "color": [0.85, 0.2, 0.15],
            "ka": 1.0,
            "kd": 0.8,
            "ks": 0.3,
            "shininess": 30.0,
            "kt": 0.0,
            "ior": 1.0,
        },
        {
            "name": "blue",
            "color": [0.2, 0.3, 0.85],
            "ka": 1.0,
            "kd": 0.8,
            "ks": 0.4,
            "shininess": 40.0,
            "kt": 0.0,
            "ior": 1.0,
        },
    ]
    meshes = [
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
    return {
        "format": "raytree-scene",
        "version": 1,
        "camera": {
            "eye": [1.6, -5.6, 1.9],
            "look_at": [-0.2, 0.6, 0.9],
            "up": [0, 0, 1],
            "fov_deg": 55.0,
            "width": width,
            "height": height,
        },
        "background": [0.02, 0.02, 0.03],
        "ambient": [0.12, 0.12, 0.12],
        "max_depth": 3,
        "materials": materials,
        "meshes": meshes,
        "lights": lights,
    }


def main(argv=None) -> int:
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    if repo not in sys.path:
        sys.path.insert(0, repo)
    from raytree_core.io.cli import OneLineParser

    p = OneLineParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=OUT)
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "room.json")
    with open(path, "w") as fh:
        json.dump(room(), fh, indent=1)
        fh.write("\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
