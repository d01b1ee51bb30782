"""Builders of small scenes in code, for tests (importable as `scenekit`)."""

from __future__ import annotations

import copy


def material(
    name="m", color=(0.8, 0.8, 0.8), ka=0.0, kd=1.0, ks=0.0, shininess=10.0, kt=0.0, ior=1.0
):
    return {
        "name": name,
        "color": list(color),
        "ka": ka,
        "kd": kd,
        "ks": ks,
        "shininess": shininess,
        "kt": kt,
        "ior": ior,
    }


def quad(name, corners, mat=0):
    return {
        "name": name,
        "vertices": [list(map(float, c)) for c in corners],
        "faces": [[0, 1, 2, 3]],
        "material": mat,
    }


def scene(
    meshes,
    materials,
    lights=(),
    eye=(0, -6, 2),
    look_at=(0, 0, 1),
    up=(0, 0, 1),
    fov=50.0,
    width=32,
    height=24,
    ambient=(0, 0, 0),
    background=(0, 0, 0),
    depth=2,
    **extra,
):
    s = {
        "format": "raytree-scene",
        "version": 1,
        "camera": {
            "eye": list(eye),
            "look_at": list(look_at),
            "up": list(up),
            "fov_deg": fov,
            "width": width,
            "height": height,
        },
        "background": list(background),
        "ambient": list(ambient),
        "max_depth": depth,
        "materials": copy.deepcopy(list(materials)),
        "meshes": copy.deepcopy(list(meshes)),
        "lights": copy.deepcopy(list(lights)),
    }
    s.update(extra)
    return s


def point_light(position, intensity=1.0, color=(1, 1, 1)):
    return {
        "type": "point",
        "position": list(position),
        "color": list(color),
        "intensity": intensity,
    }
