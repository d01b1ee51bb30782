"""Builders of small scenes in code, for tests (importable as `scenekit`)."""

from __future__ import annotations

import copy

import numpy as np

from raytree_core.analysis.scenes import camera_json, material_json, scene_json


def material(
    name="m", color=(0.8, 0.8, 0.8), ka=0.0, kd=1.0, ks=0.0, shininess=10.0, kt=0.0, ior=1.0
):
    return material_json(name, list(color), ka, kd, ks, shininess, kt, ior)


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
    s = scene_json(
        camera_json(list(eye), list(look_at), list(up), fov, width, height),
        copy.deepcopy(list(materials)),
        copy.deepcopy(list(meshes)),
        copy.deepcopy(list(lights)),
        background=list(background),
        ambient=list(ambient),
        max_depth=depth,
    )
    s.update(extra)
    return s


def point_light(position, intensity=1.0, color=(1, 1, 1)):
    return {
        "type": "point",
        "position": list(position),
        "color": list(color),
        "intensity": intensity,
    }


def facet_jumps(image, ids):
    """How far the colour step between horizontal neighbours on different faces departs from
    the steps just before and after it (within one face each): a jump in the colour shows, a
    smooth field's steady slope does not."""
    lum = image.max(axis=-1).astype(np.float64)
    step = lum[:, 1:] - lum[:, :-1]  # step[x]: from pixel x to x + 1
    a, b = ids[:, 1:-2], ids[:, 2:-1]  # the pair (x + 1, x + 2) for x from 0
    same_before = ids[:, :-3] == a
    same_after = ids[:, 3:] == b
    across = (a >= 0) & (b >= 0) & (a != b) & same_before & same_after
    slope = 0.5 * (step[:, :-2] + step[:, 2:])
    return np.abs(step[:, 1:-1] - slope)[across]
