"""Build the small .blend samples in blend_samples/ and export each to blend_samples/<name>.json.

    blender -b --factory-startup --python scripts/make_blend_samples.py [-- OUT_DIR]

Run it with Debian's Blender 3.4: a file saved by 3.4 opens in 3.4 and in 5.0, one saved by 5.0
may not open in 3.4. Each scene is built from the empty factory scene with bpy.data (no
operators that depend on the interface). Materials avoid values whose mapping differs between
Blender 3.x and 4+ (the Principled BSDF's specular changed meaning in 4.0): dielectrics are fully
rough (no mirror term), mirrors are metallic, so both versions export the same JSON.

Samples:
  room_mirror     a room with a mirror and a half-transparent sheet, a point and a spot lamp
  area_lamp       boxes on a floor under an area lamp (a flap)
  ngons_subsurf   n-gon prisms, and a cube and a hexagonal prism under a subdivision modifier
  instances       linked duplicates, an array modifier and a collection instance
  textured_floor  a checker-textured floor (Image Texture, Closest, REPEAT) and wall (Diffuse
                  BSDF, Linear, EXTEND), a box, a point and a spot lamp; the checker is made
                  here with numpy and packed into the .blend
  cornell_emissive  the Cornell box lit only by its emissive ceiling panel (emission lights on)
  glass_objects   a glass cube and slab over stripes, seen through at the raised depth 3
  artist_sphere   a smooth-shaded sphere with the default Principled BSDF, a textured floor,
                  a box, a point and a spot lamp, Blender's grey world; calibrated shading
"""

from __future__ import annotations

import math
import os
import sys

import bpy
import numpy as np
from mathutils import Vector

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROG = "scripts/make_blend_samples.py"
if REPO not in sys.path:
    sys.path.insert(0, REPO)

RESOLUTION = (160, 120)


def material(name, color, metallic=0.0, roughness=1.0, alpha=1.0, transmission=0.0, ior=1.45):
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    values = {
        "Base Color": (*color, 1.0),
        "Metallic": metallic,
        "Roughness": roughness,
        "Alpha": alpha,
        "IOR": ior,
        "Transmission Weight|Transmission": transmission,
    }
    for names, value in values.items():
        for sock in names.split("|"):
            if node.inputs.get(sock) is not None:
                node.inputs[sock].default_value = value
                break
    mat.diffuse_color = (*color, alpha)  # the viewport shows the same colour
    if alpha < 1.0 and hasattr(mat, "blend_method"):
        mat.blend_method = "BLEND"
    return mat


def mesh_object(name, verts, faces, location=(0, 0, 0), rotation=(0, 0, 0), mats=(), data=None):
    if data is None:
        data = bpy.data.meshes.new(name)
        data.from_pydata([tuple(v) for v in verts], [], [tuple(f) for f in faces])
        data.update()
        for m in mats:
            data.materials.append(m)
    obj = bpy.data.objects.new(name, data)
    obj.location, obj.rotation_euler = location, rotation
    bpy.context.scene.collection.objects.link(obj)
    return obj


def box(name, size, location, mats=(), rotation=(0, 0, 0)):
    sx, sy, sz = (s / 2 for s in size)
    verts = [(x, y, z) for x in (-sx, sx) for y in (-sy, sy) for z in (-sz, sz)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return mesh_object(name, verts, faces, location, rotation, mats)


def prism(name, sides, radius, height, location, mats=(), rotation=(0, 0, 0)):
    """An n-sided prism: two n-gon caps and n quads (the caps stay n-gons)."""
    ring = [
        (radius * math.cos(2 * math.pi * k / sides), radius * math.sin(2 * math.pi * k / sides))
        for k in range(sides)
    ]
    verts = [(x, y, 0.0) for x, y in ring] + [(x, y, height) for x, y in ring]
    faces = [tuple(range(sides - 1, -1, -1)), tuple(range(sides, 2 * sides))]
    faces += [(k, (k + 1) % sides, sides + (k + 1) % sides, sides + k) for k in range(sides)]
    return mesh_object(name, verts, faces, location, rotation, mats)


def plane(name, size, location, rotation=(0, 0, 0), mats=()):
    sx, sy = size[0] / 2, size[1] / 2
    verts = [(-sx, -sy, 0), (sx, -sy, 0), (sx, sy, 0), (-sx, sy, 0)]
    return mesh_object(name, verts, [(0, 1, 2, 3)], location, rotation, mats)


def camera(location, target, lens=35.0):
    cam = bpy.data.cameras.new("Camera")
    cam.lens, cam.sensor_width, cam.sensor_fit = lens, 36.0, "AUTO"
    obj = bpy.data.objects.new("Camera", cam)
    obj.location = location
    obj.rotation_euler = (Vector(target) - Vector(location)).to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def lamp(kind, name, location, rotation=(0, 0, 0), **values):
    light = bpy.data.lights.new(name, kind)
    if kind in ("POINT", "SPOT"):
        # The paper's hard shadows (for an area lamp this property would be its size).
        light.shadow_soft_size = 0.0
    for key, value in values.items():
        setattr(light, key, value)
    obj = bpy.data.objects.new(name, light)
    obj.location, obj.rotation_euler = location, rotation
    bpy.context.scene.collection.objects.link(obj)
    return obj


def aim(obj, target):
    obj.rotation_euler = (Vector(target) - obj.location).to_track_quat("-Z", "Y").to_euler()


def start(name):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = name
    scene.render.resolution_x, scene.render.resolution_y = RESOLUTION
    scene.render.resolution_percentage = 100
    scene.render.engine = "RAYTREE"
    scene.raytree.max_depth = 2
    scene.raytree.ambient = (0.08, 0.08, 0.08)
    return scene


def room_mirror():
    start("room_mirror")
    white = material("white wall", (0.8, 0.8, 0.8))
    floor = material("floor", (0.6, 0.55, 0.45))
    red = material("red box", (0.8, 0.12, 0.1))
    mirror = material("mirror", (0.95, 0.95, 0.95), metallic=1.0, roughness=0.0)
    sheet = material("blue sheet", (0.2, 0.4, 0.9), alpha=0.5)
    plane("floor", (8, 8), (0, 0, 0), mats=[floor])
    plane("back wall", (8, 4), (0, 3, 2), rotation=(math.pi / 2, 0, 0), mats=[white])
    plane("left wall", (8, 4), (-3, 0, 2), rotation=(math.pi / 2, 0, math.pi / 2), mats=[white])
    plane("mirror", (2.2, 2.0), (2.0, 2.0, 1.3), rotation=(math.pi / 2, 0, -0.6), mats=[mirror])
    plane("sheet", (1.4, 1.6), (-1.1, -0.6, 0.8), rotation=(math.pi / 2, 0, 0.3), mats=[sheet])
    box("box", (1, 1, 1), (0.4, 0.8, 0.5), mats=[red], rotation=(0, 0, 0.4))
    camera((0.5, -6.5, 2.4), (0, 0.5, 1.0))
    room_lamps(800.0, 700.0)


def room_lamps(point_power, spot_power):
    """The room's point lamp and spot (aimed at the floor left of the box)."""
    lamp("POINT", "Lamp", (1.5, -2.5, 3.8), energy=point_power)
    spot = lamp(
        "SPOT",
        "Spot",
        (-1.5, -1.0, 3.8),
        energy=spot_power,
        spot_size=math.radians(55),
        spot_blend=0.2,
    )
    aim(spot, (-0.5, 0.8, 0.0))


def area_lamp():
    start("area_lamp")
    grey = material("grey", (0.7, 0.7, 0.7))
    green = material("green", (0.2, 0.7, 0.3))
    orange = material("orange", (0.9, 0.5, 0.1))
    plane("floor", (10, 10), (0, 0, 0), mats=[grey])
    box("tall box", (0.8, 0.8, 1.6), (-0.8, 0.5, 0.8), mats=[green], rotation=(0, 0, 0.3))
    box("low box", (1.2, 1.0, 0.6), (1.0, -0.2, 0.3), mats=[orange], rotation=(0, 0, -0.2))
    camera((3.5, -6.0, 3.5), (0, 0, 0.5))
    area = lamp(
        "AREA", "Area", (0.2, 0.0, 3.5), energy=400.0, shape="RECTANGLE", size=4.0, size_y=2.5
    )
    area.rotation_euler = (0.0, 0.15, 0.3)


def ngons_subsurf():
    start("ngons_subsurf")
    blue = material("blue", (0.15, 0.3, 0.8))
    yellow = material("yellow", (0.9, 0.8, 0.2))
    grey = material("grey", (0.6, 0.6, 0.6))
    ring = [(5 * math.cos(math.pi * k / 4), 5 * math.sin(math.pi * k / 4), 0) for k in range(8)]
    mesh_object("octagon floor", ring, [tuple(range(8))], mats=[grey])  # one 8-gon face
    prism("pentagon prism", 5, 0.7, 1.2, (-1.6, 0.5, 0), mats=[blue])
    hexa = prism("hexagon subsurf", 6, 0.8, 1.0, (1.4, 0.6, 0), mats=[yellow])
    mod = hexa.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = mod.render_levels = 1  # the same in the viewport and for F12
    cube = box("cube subsurf", (1.0, 1.0, 1.0), (0.0, -0.8, 0.5), mats=[blue])
    mod = cube.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = mod.render_levels = 2
    camera((0.0, -6.0, 3.0), (0, 0, 0.4))
    lamp("POINT", "Lamp", (2.0, -3.0, 4.0), energy=1000.0)


def instances():
    start("instances")
    grey = material("grey", (0.7, 0.7, 0.7))
    teal = material("teal", (0.1, 0.6, 0.6))
    pink = material("pink", (0.9, 0.3, 0.5))
    plane("floor", (12, 12), (0, 0, 0), mats=[grey])
    first = box("pillar", (0.5, 0.5, 1.5), (-2.0, 1.5, 0.75), mats=[teal])
    for k in range(1, 3):  # linked duplicates (Alt+D): three objects, one mesh
        mesh_object(f"pillar.{k:03d}", None, None, (-2.0 + 1.2 * k, 1.5, 0.75), data=first.data)
    row = box("array row", (0.4, 0.4, 0.4), (-2.0, -0.5, 0.2), mats=[pink])
    arr = row.modifiers.new("Array", "ARRAY")
    arr.count, arr.use_relative_offset = 5, True
    arr.relative_offset_displace = (2.0, 0.0, 0.0)
    coll = bpy.data.collections.new("Stack")
    for k in range(2):
        obj = box(f"stack cube {k}", (0.5, 0.5, 0.5), (0, 0, 0.25 + 0.5 * k), mats=[teal])
        bpy.context.scene.collection.objects.unlink(obj)
        coll.objects.link(obj)
    for k, x in enumerate((2.0, 3.0)):
        empty = bpy.data.objects.new(f"stack instance {k}", None)
        empty.instance_type = "COLLECTION"
        empty.instance_collection = coll
        empty.location = (x, -1.0 + k, 0)
        bpy.context.scene.collection.objects.link(empty)
    camera((1.0, -7.0, 3.5), (0.3, 0.2, 0.5))
    lamp("POINT", "Lamp", (-1.0, -3.0, 4.0), energy=900.0)
    spot = lamp(
        "SPOT", "Spot", (3.0, -2.0, 3.5), energy=500.0, spot_size=math.radians(40), spot_blend=0.3
    )
    aim(spot, (2.5, -0.5, 0.0))


def checker_image(name, size=8, colours=((0.8, 0.35, 0.2), (0.9, 0.85, 0.7))):
    """A size x size checker of two sRGB colours, packed into the .blend (it has no file)."""
    img = bpy.data.images.new(name, size, size, alpha=False)
    ij = np.add.outer(np.arange(size), np.arange(size)) % 2
    rgb = np.array(colours)[ij]
    rgba = np.concatenate([rgb, np.ones((size, size, 1))], axis=2).astype(np.float32)
    img.pixels.foreach_set(rgba.ravel())
    img.pack()
    return img


def textured(name, img, bsdf, interpolation, extension):
    """A material whose BSDF (Principled or Diffuse) takes its colour from ``img``."""
    mat = material(name, (0.8, 0.8, 0.8))
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    shader = next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    if bsdf == "DIFFUSE":
        nodes.remove(shader)
        shader = nodes.new("ShaderNodeBsdfDiffuse")
        out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
        links.new(shader.outputs[0], out.inputs["Surface"])
    tex = nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation, tex.extension = img, interpolation, extension
    links.new(tex.outputs["Color"], shader.inputs.get("Base Color") or shader.inputs["Color"])
    return mat


def set_uvs(obj, uvs):
    layer = obj.data.uv_layers.new(name="UVMap")
    flat = np.array(uvs, dtype=np.float32).ravel()
    if hasattr(layer, "uv"):  # Blender 3.5+
        layer.uv.foreach_set("vector", flat)
    else:
        layer.data.foreach_set("uv", flat)


def textured_floor():
    start("textured_floor")
    checker = checker_image("checker")
    floor = textured("checker floor", checker, "PRINCIPLED", "Closest", "REPEAT")
    wall = textured("checker wall", checker, "DIFFUSE", "Linear", "EXTEND")
    red = material("red box", (0.8, 0.12, 0.1))
    # The floor repeats the checker 3 times each way; the wall shows it once, stretched.
    set_uvs(plane("floor", (8, 8), (0, 0, 0), mats=[floor]), [(0, 0), (3, 0), (3, 3), (0, 3)])
    back = plane("back wall", (8, 4), (0, 3, 2), rotation=(math.pi / 2, 0, 0), mats=[wall])
    set_uvs(back, [(0, 0), (1, 0), (1, 1), (0, 1)])
    box("box", (1, 1, 1), (0.6, 0.4, 0.5), mats=[red], rotation=(0, 0, 0.4))
    camera((0.5, -6.5, 2.6), (0, 0.5, 0.8))
    room_lamps(900.0, 600.0)


def emission_material(name, color, strength):
    """A material whose Surface is an Emission shader alone (Cycles: a mesh light)."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes = mat.node_tree.nodes
    for node in [n for n in nodes if n.bl_idname != "ShaderNodeOutputMaterial"]:
        nodes.remove(node)
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    node = nodes.new("ShaderNodeEmission")
    node.inputs["Color"].default_value = (*color, 1.0)
    node.inputs["Strength"].default_value = strength
    mat.node_tree.links.new(node.outputs["Emission"], out.inputs["Surface"])
    mat.diffuse_color = (*color, 1.0)
    return mat


# The emissive Cornell box's ceiling panel: white, strength 8 (its radiance in W/(sr m^2)).
CORNELL_PANEL = ((1.0, 1.0, 1.0), 8.0)


def cornell_emissive():
    """The core's Cornell box (analysis/scenes.py cornell_box: the same 18 polygons and camera),
    lit by nothing but its emissive ceiling panel: RayTree's "Emission Lights" on, the
    calibrated shading, a black world (Cycles sees the same light)."""
    from raytree_core.analysis.scenes import cornell_box

    scene = start("cornell_emissive")
    data = cornell_box(*RESOLUTION)
    mats = [material(m["name"], tuple(m["color"])) for m in data["materials"]]
    mats.append(emission_material("panel light", *CORNELL_PANEL))
    for mesh in data["meshes"]:
        index = len(mats) - 1 if mesh["name"] == "panel" else mesh["material"]
        mesh_object(mesh["name"], mesh["vertices"], mesh["faces"], mats=[mats[index]])
    cam = data["camera"]
    obj = camera(tuple(cam["eye"]), tuple(cam["look_at"]))
    obj.data.sensor_fit, obj.data.angle = "HORIZONTAL", math.radians(cam["fov_deg"])
    sys.path.insert(0, os.path.join(REPO, "scripts"))  # blender --python adds nothing
    import make_cycles_scene

    make_cycles_scene.black_world(bpy, scene)
    scene.raytree.shading = "CALIBRATED"
    scene.raytree.emission_lights = True
    return scene


def glass_objects():
    """A glass cube and a glass slab (Principled, Transmission 1, IOR 1.5: F0 0.04 in Blender
    3.x and 4+ alike) over a striped floor: at the default tree depth 2 RayTree raises the depth
    to 3 (the panel's Depth for Glass), so that the stripes show through."""
    start("glass_objects")
    glass = material("glass", (0.95, 0.95, 0.95), roughness=0.0, transmission=1.0, ior=1.5)
    stripes = [material("stripe dark", (0.1, 0.1, 0.5)), material("stripe light", (0.9, 0.8, 0.3))]
    for k in range(8):
        plane(f"stripe {k}", (1.0, 8.0), (-3.5 + k, 0, 0), mats=[stripes[k % 2]])
    box("glass cube", (1.2, 1.2, 1.2), (-0.8, 0.3, 0.6), mats=[glass], rotation=(0, 0, 0.5))
    box("glass slab", (1.6, 0.3, 1.0), (1.2, -0.4, 0.5), mats=[glass], rotation=(0, 0, -0.3))
    camera((0.5, -6.0, 2.6), (0.2, 0.0, 0.5))
    lamp("POINT", "Lamp", (1.0, -3.0, 4.5), energy=900.0)


def smooth_sphere(name, radius, location, mats, segments=48, rings=24):
    """A UV sphere (bmesh, no operator) with every face smooth-shaded."""
    import bmesh

    me = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=radius)
    bm.to_mesh(me)
    bm.free()
    me.polygons.foreach_set("use_smooth", [True] * len(me.polygons))
    for m in mats:
        me.materials.append(m)
    return mesh_object(name, None, None, location, data=me)


def artist_sphere():
    """What an artist's first scene carries: a smooth-shaded sphere with the default
    Principled BSDF (roughness 0.5: a highlight), an image-textured floor, a diffuse box, a
    point and a spot lamp, and Blender's default grey world; calibrated shading."""
    scene = start("artist_sphere")
    default = bpy.data.materials.new("Default")  # the default Principled BSDF, untouched
    if bpy.app.version < (5, 0, 0):
        default.use_nodes = True
    smooth_sphere("Sphere", 1.0, (-0.6, 0.3, 1.0), [default])
    floor = plane("floor", (12, 12), (0, 0, 0))
    checker = checker_image("checker")
    floor.data.materials.append(
        textured("checker floor", checker, "PRINCIPLED", "Linear", "REPEAT")
    )
    set_uvs(floor, [(0, 0), (2, 0), (2, 2), (0, 2)])
    box("box", (1, 1, 0.9), (1.4, -0.7, 0.45), mats=[material("blue box", (0.2, 0.35, 0.7))])
    camera((1.0, -7.0, 3.2), (0, 0, 0.7), lens=50.0)
    lamp("POINT", "Lamp", (3.0, -3.0, 4.0), energy=500.0)
    spot = lamp("SPOT", "Spot", (-3.0, -2.5, 4.5), energy=800.0)
    spot.data.spot_size, spot.data.spot_blend = math.radians(50), 0.3
    aim(spot, (-0.5, 0.0, 0.5))
    world = bpy.data.worlds.new("World")  # the factory startup's grey (0.0509)
    world.color = (0.0509, 0.0509, 0.0509)
    if world.node_tree is not None:
        for node in world.node_tree.nodes:
            if node.bl_idname == "ShaderNodeBackground":
                node.inputs["Color"].default_value = (0.0509, 0.0509, 0.0509, 1.0)
    scene.world = world
    scene.raytree.shading = "CALIBRATED"
    return scene


SAMPLES = {
    f.__name__: f
    for f in (
        room_mirror,
        area_lamp,
        ngons_subsurf,
        instances,
        textured_floor,
        cornell_emissive,
        glass_objects,
        artist_sphere,
    )
}


def fail(message):
    from raytree_core.io.cliutil import error

    sys.exit(error("make_blend_samples", message))


def main():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    if len(argv) > 1 or any(a.startswith("-") for a in argv):
        fail(f"unexpected arguments {' '.join(argv)} (usage: ... --python {PROG} [-- OUT_DIR])")
    out_dir = os.path.abspath(argv[0] if argv else os.path.join(REPO, "blend_samples"))
    if not os.path.isdir(out_dir):
        fail(f"{out_dir}: no such folder")
    # The committed samples must open in both tested versions: a file saved by 4.x or 5.x does
    # not open in Blender 3.4.
    if out_dir == os.path.join(REPO, "blend_samples") and bpy.app.version >= (4, 0, 0):
        fail(
            f"Blender {bpy.app.version_string} would write blend_samples/ in a format Blender 3.4 "
            "cannot open: run it with Debian's Blender 3.4 (blender -b --factory-startup "
            "--python scripts/make_blend_samples.py), or give another OUT_DIR"
        )
    import addon

    addon.register()
    for name, build in SAMPLES.items():
        build()
        # No .blend1 backup beside a sample that is written again (start() reset preferences).
        bpy.context.preferences.filepaths.save_version = 0
        blend = os.path.join(out_dir, name + ".blend")
        bpy.ops.wm.save_as_mainfile(filepath=blend, compress=True)
        bpy.ops.raytree.export_scene(filepath=os.path.join(out_dir, name + ".json"))
        print(f"make_blend_samples: wrote {blend} and {name}.json", file=sys.stderr)


if __name__ == "__main__":
    main()
