"""Blender's corner normals of the smooth-shaded faces -> the contract's ``corner_normals``.

Blender shades a face smooth when its ``use_smooth`` flag is set; its corner ("split") normals
then carry the smooth flag, Auto Smooth's angle (3.x) or the Smooth by Angle modifier (4.1+),
sharp edges and custom split normals. Blender 4.1+ has them in ``mesh.corner_normals``; 3.x in
``mesh.loops[i].normal`` after ``mesh.calc_normals_split()`` (on the temporary mesh of
``to_mesh()``, never on the user's). Flat faces export no smooth flag, so the core shades them
with their plane's normal, as Blender does.
"""

from __future__ import annotations

import numpy as np


def corner_normals(mesh):
    """(corner normals float64 (loops, 3) in object space, use_smooth per face) of a mesh, or
    None when no face is smooth."""
    smooth = np.zeros(len(mesh.polygons), dtype=bool)
    mesh.polygons.foreach_get("use_smooth", smooth)
    if not smooth.any():
        return None
    n = np.empty(len(mesh.loops) * 3, dtype=np.float32)
    if hasattr(mesh, "corner_normals"):  # Blender 4.1+
        mesh.corner_normals.foreach_get("vector", n)
    else:  # Blender 3.x: split normals are computed on request
        mesh.calc_normals_split()
        mesh.loops.foreach_get("normal", n)
    return n.reshape(-1, 3).astype(np.float64), smooth


def to_world(normals, matrix):
    """Object-space normals -> world space: by the inverse transpose of the matrix's 3 x 3 part
    (normals stay perpendicular to the surface under non-uniform scale), normalised."""
    world = normals @ np.linalg.inv(matrix[:3, :3])
    length = np.linalg.norm(world, axis=1, keepdims=True)
    return np.divide(world, length, out=np.zeros_like(world), where=length > 0)


def mesh_keys(normals, matrix) -> dict:
    """The contract's ``corner_normals`` (and ``smooth`` when some faces are flat) of one
    instance, from ``corner_normals``' result."""
    if normals is None:
        return {}
    n, smooth = normals
    keys = {"corner_normals": to_world(n, matrix).tolist()}
    if not smooth.all():
        keys["smooth"] = smooth.tolist()
    return keys
