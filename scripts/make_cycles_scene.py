"""Build blend_samples/cycles_reference.blend: a scene that RayTree's calibrated mode and Cycles
model alike (docs/cycles.md, "The reference scene").

    blender -b --factory-startup --python scripts/make_cycles_scene.py [-- OUT.blend]
    python scripts/make_cycles_scene.py [OUT.blend]            # with the bpy module (5.0)

Diffuse BSDF surfaces (a floor, a back wall, two boxes), a perfect mirror (Glossy BSDF,
roughness 0), a point lamp and a spot lamp of radius 0 (hard shadows), a black world. Built
with bpy.data only (no operators but the final save), so Blender 3.4 and 5.0 build the same
scene; a file saved by 3.4 opens in both.
"""

from __future__ import annotations

import math
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUT = os.path.join(REPO, "blend_samples", "cycles_reference.blend")
WIDTH, HEIGHT = 160, 120


def fail(message):
    print(f"make_cycles_scene: error: {message}", file=sys.stderr)
    sys.exit(2)


def out_path() -> str:
    args = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]
    if len(args) > 1 or any(not a.endswith(".blend") for a in args):
        fail(f"unexpected arguments {' '.join(args)} (usage: [OUT.blend])")
    return os.path.abspath(args[0]) if args else DEFAULT_OUT


def material(bpy, name, kind, color):
    """A node material whose surface is one Diffuse or Glossy (roughness 0) BSDF; its
    viewport values (what RayTree's paper mapping reads without a Principled BSDF) match."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):  # 5.0: node materials always (use_nodes deprecated)
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    for node in list(nodes):
        if node.bl_idname != "ShaderNodeOutputMaterial":
            nodes.remove(node)
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    if kind == "diffuse":
        bsdf = nodes.new("ShaderNodeBsdfDiffuse")
        mat.metallic, mat.roughness = 0.0, 1.0
    else:
        bsdf = nodes.new("ShaderNodeBsdfGlossy")
        bsdf.inputs["Roughness"].default_value = 0.0
        mat.metallic, mat.roughness = 1.0, 0.0
    bsdf.inputs["Color"].default_value = (*color, 1.0)
    mat.diffuse_color = (*color, 1.0)
    mat.node_tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
    return mat


def black_world(bpy, scene):
    """The scene's world (a new one if it has none) made black: its colour and its Background."""
    world = scene.world or bpy.data.worlds.new("World")
    scene.world = world
    world.color = (0.0, 0.0, 0.0)
    if world.node_tree is not None:
        for node in world.node_tree.nodes:
            if node.bl_idname == "ShaderNodeBackground":
                node.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    return world


def mesh_object(bpy, scene, name, verts, faces, mat, location=(0, 0, 0), rotation_z=0.0):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    me.materials.append(mat)
    obj = bpy.data.objects.new(name, me)
    obj.location = location
    obj.rotation_euler = (0.0, 0.0, rotation_z)
    scene.collection.objects.link(obj)
    return obj


def box(size):
    sx, sy, sz = (s / 2 for s in size)
    verts = [(x, y, z) for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return verts, faces


def lamp(bpy, scene, name, kind, power, location, target=None, **settings):
    data = bpy.data.lights.new(name, kind)
    data.energy = power
    data.color = (1.0, 1.0, 1.0)
    data.shadow_soft_size = 0.0  # radius 0: a true point, hard shadows
    if hasattr(data, "use_soft_falloff"):  # Blender 4.0+
        data.use_soft_falloff = False
    for key, value in settings.items():
        setattr(data, key, value)
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    scene.collection.objects.link(obj)
    if target is not None:
        from mathutils import Vector

        direction = Vector(target) - Vector(location)
        obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    return obj


def build(bpy):
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.lights, bpy.data.cameras):
        for item in list(coll):
            coll.remove(item)
    for mat in list(bpy.data.materials):
        bpy.data.materials.remove(mat)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = WIDTH, HEIGHT
    scene.render.resolution_percentage = 100
    black_world(bpy, scene)

    grey = material(bpy, "Floor", "diffuse", (0.7, 0.7, 0.7))
    wall = material(bpy, "Wall", "diffuse", (0.55, 0.6, 0.75))
    red = material(bpy, "Red", "diffuse", (0.8, 0.25, 0.15))
    green = material(bpy, "Green", "diffuse", (0.25, 0.65, 0.3))
    mirror = material(bpy, "Mirror", "mirror", (0.9, 0.9, 0.9))

    quad = [(0, 1, 2, 3)]
    mesh_object(bpy, scene, "Floor", [(-5, -4, 0), (5, -4, 0), (5, 4, 0), (-5, 4, 0)], quad, grey)
    mesh_object(bpy, scene, "BackWall", [(-5, 3, 0), (-5, 3, 4), (5, 3, 4), (5, 3, 0)], quad, wall)
    # The mirror stands at x = -2.4, facing +x (vertex order gives the normal; Cycles is
    # two-sided anyway), a little in front of the back wall.
    mesh_object(
        bpy,
        scene,
        "Mirror",
        [(-2.4, -1.2, 0.1), (-2.4, 2.6, 0.1), (-2.4, 2.6, 2.6), (-2.4, -1.2, 2.6)],
        quad,
        mirror,
    )
    v, f = box((1.0, 1.0, 1.0))
    mesh_object(bpy, scene, "RedBox", v, f, red, location=(0.7, 0.9, 0.5), rotation_z=0.5)
    v, f = box((0.7, 0.7, 1.4))
    mesh_object(bpy, scene, "GreenBox", v, f, green, location=(-0.9, 0.2, 0.7), rotation_z=-0.3)

    lamp(bpy, scene, "Point", "POINT", 600.0, (1.6, -1.2, 3.0))
    lamp(
        bpy,
        scene,
        "Spot",
        "SPOT",
        1500.0,
        (-1.2, -1.8, 3.6),
        target=(0.0, 0.9, 0.0),
        spot_size=math.radians(42.0),
        spot_blend=0.15,
    )

    cam_data = bpy.data.cameras.new("Camera")
    cam_data.lens = 28.0
    cam = bpy.data.objects.new("Camera", cam_data)
    cam.location = (0.8, -6.8, 2.7)
    scene.collection.objects.link(cam)
    from mathutils import Vector

    direction = Vector((-0.4, 0.9, 0.9)) - cam.location
    cam.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    return scene


def main() -> int:
    path = out_path()  # arguments checked before anything is built
    import bpy

    # The committed reference must open in both tested versions: a file saved by 4.x or 5.x
    # does not open in Blender 3.4.
    if path == DEFAULT_OUT and bpy.app.version >= (4, 0, 0):
        fail(
            f"Blender {bpy.app.version_string} would write {DEFAULT_OUT} in a format Blender 3.4 "
            "cannot open: run it with Debian's Blender 3.4, or give another OUT.blend"
        )
    build(bpy)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True)
    print(f"make_cycles_scene: wrote {path} (Blender {bpy.app.version_string})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
