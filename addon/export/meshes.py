"""The depsgraph's rendered instances -> the contract's meshes, in world space.

Meshes come from ``evaluated_object.to_mesh()`` (modifiers applied, freed in ``finally``),
arrays from ``foreach_get`` into numpy. Faces stay polygons (n-gons are not triangulated).
"""

from __future__ import annotations

import numpy as np

from ..mapping import ExportError, face_lists, matrix4, to_world
from . import images
from . import normals as corner
from .libraries import quoted

# Types whose evaluated objects can give a mesh through to_mesh(): curves, text and surfaces are
# rendered by Blender as their tessellated mesh, so RayTree does the same.
GEOMETRY_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META"}


def _mesh_arrays(obj, uv_map=None):
    """(vertices float64 (n, 3) in object space, corner vertex indices, starts, totals,
    material index per face, (corner normals of smooth faces, corner UVs of the map ``uv_map``
    when it is not None)) of an evaluated object, via to_mesh() and foreach_get."""
    mesh = obj.to_mesh()
    try:
        if mesh is None:
            return None
        nv, nl, nf = len(mesh.vertices), len(mesh.loops), len(mesh.polygons)
        co = np.empty(nv * 3, dtype=np.float32)
        mesh.vertices.foreach_get("co", co)
        corners = np.empty(nl, dtype=np.int32)
        mesh.loops.foreach_get("vertex_index", corners)
        starts = np.empty(nf, dtype=np.int32)
        totals = np.empty(nf, dtype=np.int32)
        mats = np.empty(nf, dtype=np.int32)
        mesh.polygons.foreach_get("loop_start", starts)
        mesh.polygons.foreach_get("loop_total", totals)
        mesh.polygons.foreach_get("material_index", mats)
        normals = corner.corner_normals(mesh)
        uvs = None if uv_map is None else images.corner_uvs(mesh, uv_map)
        return co.reshape(-1, 3).astype(np.float64), corners, starts, totals, mats, (normals, uvs)
    finally:
        obj.to_mesh_clear()


def check_finite(co, inst, obj):
    """Raises ExportError naming the Blender object and the vertex (its index in Blender's
    evaluated mesh) of the first coordinate that is NaN or infinite: the core would otherwise
    see an anonymous ``meshes[k].vertices[i]``. (Blender's float32 coordinates and transforms
    cannot overflow float64 in world space, so the object's own coordinates are checked.)"""
    finite = np.isfinite(co).all(axis=1)
    if finite.all():
        return
    index = int(np.flatnonzero(~finite)[0])
    where = f"object {quoted(obj.name)}"
    if inst.is_instance and inst.parent is not None:
        where += f" (instanced by {quoted(inst.parent.name)})"
    values = ", ".join(f"{v:g}" for v in co[index])
    raise ExportError(f"{where}, vertex {index}: not a finite number ({values})")


def _visible(instance):
    """Whether a depsgraph instance is rendered: hide_render is honoured here too because the
    operators read the viewport depsgraph, which only knows viewport visibility."""
    obj = instance.object
    if not instance.show_self:
        return False
    if obj.hide_render or (obj.original is not None and obj.original.hide_render):
        return False
    parent = instance.parent if instance.is_instance else None
    return not (parent is not None and parent.original.hide_render)


def _object_mesh(obj, materials):
    """(object-space vertices, faces, contract material per face, (corner normals, corner
    UVs)) of an evaluated object, or None when it has no face. UVs are read only where a
    material of the object has a texture (its UV map: the first textured material's)."""
    table = materials.slot_table(obj)
    maps = [materials.entries[i].get("base_color_texture", {}).get("uv_map") for i in table]
    maps = [m for m in maps if m is not None]
    arrays = _mesh_arrays(obj, maps[0] if maps else None)
    if arrays is None or len(arrays[2]) == 0:
        return None
    co, corners, starts, totals, mats, normals = arrays
    per_face = table[np.clip(mats, 0, len(table) - 1)]
    return co, face_lists(corners, starts, totals), per_face, normals


class MeshReader:
    """The meshes and lamps of a depsgraph's rendered instances, and the box around the meshes.

    The same evaluated object instanced many times gives the same mesh: it is read once.
    Instances are named "parent/object", repeats get "#2", "#3" and so on.
    """

    def __init__(self, materials):
        self.materials = materials
        self.meshes, self.lamps = [], []  # lamps: (object, 4 x 4 world matrix)
        self.lo, self.hi = np.full(3, np.inf), np.full(3, -np.inf)
        self._cache, self._counts = {}, {}

    def read(self, depsgraph):
        for inst in depsgraph.object_instances:
            obj = inst.object
            if obj.type not in GEOMETRY_TYPES and obj.type != "LIGHT":
                continue
            if not _visible(inst):
                continue
            matrix = matrix4(inst.matrix_world)
            if obj.type == "LIGHT":
                self.lamps.append((obj, matrix))
            else:
                self._add_mesh(inst, obj, matrix)
        return self

    def _name(self, inst, obj):
        base = inst.parent.name + "/" + obj.name if inst.is_instance else obj.name
        self._counts[base] = self._counts.get(base, 0) + 1
        return base if self._counts[base] == 1 else f"{base}#{self._counts[base]}"

    def _add_mesh(self, inst, obj, matrix):
        key = (obj.as_pointer(), obj.data.as_pointer() if obj.data is not None else 0)
        if key not in self._cache:
            self._cache[key] = _object_mesh(obj, self.materials)
        if self._cache[key] is None:
            return
        co, faces, per_face, normals = self._cache[key]
        check_finite(co, inst, obj)
        world = to_world(co, matrix)
        if len(world):
            self.lo = np.minimum(self.lo, world.min(axis=0))
            self.hi = np.maximum(self.hi, world.max(axis=0))
        uniform = bool(np.all(per_face == per_face[0]))
        self.meshes.append(
            {
                "name": self._name(inst, obj),
                "vertices": world.tolist(),
                "faces": faces,
                "material": int(per_face[0]) if uniform else per_face.tolist(),
                **corner.mesh_keys(normals[0], matrix),
                **({} if normals[1] is None else {"corner_uvs": normals[1].tolist()}),
            }
        )
