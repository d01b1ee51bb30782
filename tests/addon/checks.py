"""The add-on's checks, written once and run in both Blender lanes.

Each ``check_*`` function starts from Blender's empty factory scene (the caller resets it),
builds what it needs with bpy, and asserts. The bpy 5.0 lane (test_bpy_lane.py) runs them
in-process under pytest; the Debian Blender 3.4 lane (test_cli_lane.py) runs them all inside one
``blender -b --factory-startup --python cli_driver.py`` and pytest asserts on each outcome.
This module imports nothing from pytest: it must also run inside Debian's Blender.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time

import bpy
import numpy as np
from mathutils import Vector

from addon import engine, export, rendering
from addon.core import core
from addon.export import images

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if os.path.join(REPO, "tests") not in sys.path:
    sys.path.append(os.path.join(REPO, "tests"))  # scenekit: the bpy-free scene helpers
W, H = 48, 36  # small renders keep both lanes fast


class Skip(Exception):
    """A check that cannot run here (e.g. a core without Algorithm B yet)."""


# ---------------------------------------------------------------- building scenes


def add_mesh(name, verts, faces, location=(0, 0, 0), scale=(1, 1, 1), materials=()):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], [], [tuple(f) for f in faces])
    me.update()
    for mat in materials:
        me.materials.append(mat)
    obj = bpy.data.objects.new(name, me)
    obj.location, obj.scale = location, scale
    bpy.context.scene.collection.objects.link(obj)
    return obj


def cube_data(size=1.0):
    s = size / 2
    verts = [(x, y, z) for x in (-s, s) for y in (-s, s) for z in (-s, s)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return verts, faces


def quad(name, size, location, rotation=(0, 0, 0), materials=()):
    s = size / 2
    obj = add_mesh(
        name,
        [(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)],
        [(0, 1, 2, 3)],
        location,
        materials=materials,
    )
    obj.rotation_euler = rotation
    return obj


def add_camera(location=(0, -6, 2), target=(0, 0, 1), name="Camera", **data):
    cam = bpy.data.cameras.new(name)
    for key, value in data.items():
        setattr(cam, key, value)
    obj = bpy.data.objects.new(name, cam)
    obj.location = location
    look = Vector(target) - Vector(location)
    obj.rotation_euler = look.to_track_quat("-Z", "Y").to_euler()
    bpy.context.scene.collection.objects.link(obj)
    bpy.context.scene.camera = obj
    return obj


def add_light(kind, name=None, location=(0, 0, 4), rotation=(0, 0, 0), **data):
    light = bpy.data.lights.new(name or kind.title(), kind)
    for key, value in data.items():
        setattr(light, key, value)
    obj = bpy.data.objects.new(name or kind.title(), light)
    obj.location, obj.rotation_euler = location, rotation
    bpy.context.scene.collection.objects.link(obj)
    return obj


def principled(name, **inputs):
    """A node material whose Principled BSDF gets ``inputs`` (by socket name; the first name of
    a tuple key that exists is used, for the sockets renamed in Blender 4.0)."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    node = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    for names, value in inputs.items():
        for sock_name in names.split("|"):
            sock = node.inputs.get(sock_name)
            if sock is not None:
                sock.default_value = value
                break
        else:
            raise KeyError(names)
    return mat


def room(resolution=(W, H)):
    """Floor, back wall, a box, a mirror and a half-transparent sheet, a point and a spot."""
    white = principled("white", **{"Base Color": (0.8, 0.8, 0.8, 1), "Roughness": 1.0})
    red = principled("red", **{"Base Color": (0.8, 0.1, 0.1, 1), "Roughness": 0.4})
    mirror = principled(
        "mirror", **{"Base Color": (0.9, 0.9, 0.9, 1), "Metallic": 1.0, "Roughness": 0.0}
    )
    sheet = principled("sheet", **{"Base Color": (0.2, 0.4, 0.9, 1), "Alpha": 0.5})
    quad("floor", 8, (0, 0, 0), materials=[white])
    quad("back", 8, (0, 3, 2), rotation=(math.pi / 2, 0, 0), materials=[white])
    quad("mirror", 2.5, (2.2, 1.5, 1.3), rotation=(math.pi / 2, 0, -0.6), materials=[mirror])
    quad("sheet", 1.5, (-1.2, -0.5, 0.9), rotation=(math.pi / 2, 0, 0.3), materials=[sheet])
    v, f = cube_data(1.0)
    add_mesh("box", v, f, location=(0.3, 0.6, 0.5), materials=[red])
    add_camera()
    add_light("POINT", "Lamp", location=(1.5, -2.5, 4.0), energy=800.0)
    add_light(
        "SPOT",
        "Spot",
        location=(-1.0, -1.0, 4.0),
        rotation=(0.2, -0.2, 0),
        energy=600.0,
        spot_size=math.radians(50),
        spot_blend=0.2,
    )
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.raytree.max_depth = 2
    scene.raytree.ambient = (0.1, 0.1, 0.1)
    return scene


def exported(warnings=None):
    dg = bpy.context.evaluated_depsgraph_get()
    return export.export_scene(dg, [] if warnings is None else warnings)


def evaluated_face_count():
    """Faces of the rendered geometry, counted from Blender's own evaluated data."""
    dg = bpy.context.evaluated_depsgraph_get()
    total = 0
    for inst in dg.object_instances:
        if inst.object.type == "MESH" and not inst.object.hide_render and inst.show_self:
            total += len(inst.object.data.polygons)
    return total


def core_supports(algorithm):
    probe = {
        "format": "raytree-scene",
        "version": 1,
        "camera": {
            "eye": [0, -3, 0],
            "look_at": [0, 0, 0],
            "up": [0, 0, 1],
            "fov_deg": 40,
            "width": 4,
            "height": 4,
        },
        "meshes": [
            {"name": "q", "vertices": [[-1, 0, -1], [1, 0, -1], [1, 0, 1]], "faces": [[0, 1, 2]]}
        ],
    }
    try:
        core.render(core.load_scene(probe), algorithm, mesh=2)
    except (ValueError, ImportError, ModuleNotFoundError):
        return False
    return True


# ---------------------------------------------------------------- export


def check_export_counts_and_modifiers():
    sub_v, sub_f = cube_data(1.0)
    sub = add_mesh("subsurf", sub_v, sub_f, location=(-3, 0, 0))
    mod = sub.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = mod.render_levels = 1
    # A 7-gon stays one face of 7 vertices (no triangulation).
    ngon = [(math.cos(2 * math.pi * k / 7), math.sin(2 * math.pi * k / 7), 0) for k in range(7)]
    add_mesh("heptagon", ngon, [tuple(range(7))], location=(0, 0, 2))
    arr = add_mesh("array", sub_v, sub_f, location=(0, 2, 0))
    am = arr.modifiers.new("Array", "ARRAY")
    am.count, am.use_relative_offset = 3, True
    am.use_merge_vertices = False
    twin = bpy.data.objects.new("twin", arr.data)  # a linked duplicate: same mesh, no modifier
    twin.location = (0, -3, 0)
    bpy.context.scene.collection.objects.link(twin)
    hidden = add_mesh("hidden", sub_v, sub_f)
    hidden.hide_render = True
    add_camera()
    data = exported()
    by_name = {m["name"]: m for m in data["meshes"]}
    assert set(by_name) == {"subsurf", "heptagon", "array", "twin"}, sorted(by_name)
    assert len(by_name["subsurf"]["faces"]) == 24, "subdivision level 1 of a cube: 24 quads"
    assert all(len(f) == 4 for f in by_name["subsurf"]["faces"])
    assert len(by_name["heptagon"]["faces"]) == 1 and len(by_name["heptagon"]["faces"][0]) == 7
    assert len(by_name["array"]["faces"]) == 18, "array of 3 cubes"
    assert len(by_name["twin"]["faces"]) == 6
    total = sum(len(m["faces"]) for m in data["meshes"])
    assert total == evaluated_face_count() == 24 + 1 + 18 + 6, total
    # World space: the twin's vertices are the mesh's moved by its location.
    tv = np.array(by_name["twin"]["vertices"])
    assert np.allclose(tv.mean(axis=0), (0, -3, 0), atol=1e-6)
    av = np.array(by_name["array"]["vertices"])
    assert np.isclose(av[:, 0].max() - av[:, 0].min(), 3.0, atol=1e-6), "array spans 3 cubes"
    # The subdivided cube is smaller than the cube (Catmull-Clark shrinks it), centred at -3.
    sv = np.array(by_name["subsurf"]["vertices"])
    assert np.allclose(sv.mean(axis=0), (-3, 0, 0), atol=1e-6)
    assert sv[:, 0].max() < -2.5
    core.load_scene(data)  # the core accepts it


def check_instances_and_collection_instance():
    v, f = cube_data(0.5)
    src = add_mesh("leaf", v, f)
    coll = bpy.data.collections.new("Leaves")
    coll.objects.link(src)
    bpy.context.scene.collection.objects.unlink(src)
    for k in range(3):
        inst = bpy.data.objects.new(f"tree{k}", None)
        inst.instance_type = "COLLECTION"
        inst.instance_collection = coll
        inst.location = (2 * k, 0, 0)
        bpy.context.scene.collection.objects.link(inst)
    add_camera()
    data = exported()
    names = sorted(m["name"] for m in data["meshes"])
    assert names == ["tree0/leaf", "tree1/leaf", "tree2/leaf"], names
    centres = sorted(np.array(m["vertices"]).mean(axis=0)[0] for m in data["meshes"])
    assert np.allclose(centres, [0, 2, 4], atol=1e-6), centres


def check_materials_per_face_and_mapping():
    mirror = principled("mirror", **{"Base Color": (1, 1, 1, 1), "Metallic": 1.0, "Roughness": 0.0})
    glass = principled(
        "glass", **{"Transmission Weight|Transmission": 1.0, "Roughness": 0.0, "IOR": 1.5}
    )
    plain = bpy.data.materials.new("viewport only")
    plain.diffuse_color = (0.2, 0.5, 0.7, 1.0)
    if bpy.app.version < (5, 0, 0):
        plain.use_nodes = False
    else:
        plain.node_tree.nodes.clear()  # no Principled BSDF: the viewport colour is used
    over = principled("override")
    s = over.raytree
    s.use_override = True
    s.ka, s.kd, s.ks, s.shininess, s.kt, s.ior = 0.3, 0.6, 0.25, 42.0, 0.1, 1.2
    v, f = cube_data(1.0)
    obj = add_mesh("cube", v, f, materials=[mirror, glass, plain, over])
    obj.data.polygons.foreach_set("material_index", [0, 1, 2, 3, 0, 1])
    add_mesh("bare", v, f, location=(3, 0, 0))  # no material: Blender's default surface
    add_camera()
    data = exported()
    mats = {m["name"]: m for m in data["materials"]}
    cube = next(m for m in data["meshes"] if m["name"] == "cube")
    order = [data["materials"][i]["name"] for i in cube["material"]]
    assert order == ["mirror", "glass", "viewport only", "override", "mirror", "glass"], order
    m = mats["mirror"]
    assert m["kd"] == 0 and m["kt"] == 0 and math.isclose(m["ks"], 1.0, rel_tol=1e-6)
    assert m["shininess"] == export.SHININESS_RANGE[1]
    g = mats["glass"]
    assert math.isclose(g["kt"], 1.0) and g["kd"] == 0 and math.isclose(g["ior"], 1.5)
    f0 = ((1.5 - 1) / (1.5 + 1)) ** 2
    assert math.isclose(g["ks"], f0, rel_tol=1e-6) or math.isclose(g["ks"], 0.04, rel_tol=1e-6)
    p = mats["viewport only"]
    assert np.allclose(p["color"], (0.2, 0.5, 0.7), atol=1e-6) and p["kd"] == 1.0
    o = mats["override"]
    got = [o[k] for k in ("ka", "kd", "ks", "shininess", "kt", "ior")]
    assert np.allclose(got, (0.3, 0.6, 0.25, 42.0, 0.1, 1.2), rtol=1e-6), got  # float32 props
    bare = next(m for m in data["meshes"] if m["name"] == "bare")
    assert data["materials"][bare["material"]]["name"] == export.DEFAULT_MATERIAL_NAME


def check_lamp_mapping():
    add_camera()
    add_light("POINT", "P", location=(1, 2, 3), energy=500.0, color=(1.0, 0.5, 0.25))
    add_light(
        "SPOT",
        "S",
        location=(0, 0, 5),
        rotation=(math.radians(30), 0, 0),
        energy=2000.0,
        spot_size=math.radians(60),
        spot_blend=0.25,
    )
    add_light(
        "AREA",
        "A",
        location=(0, 0, 4),
        rotation=(0, 0, math.pi / 2),
        energy=100.0,
        shape="RECTANGLE",
        size=2.0,
        size_y=0.5,
    )
    disk = add_light("AREA", "D", location=(3, 0, 4), energy=50.0, shape="DISK", size=1.5)
    disk.scale = (2.0, 1.0, 1.0)
    add_light("SUN", "Sun", rotation=(math.radians(45), 0, 0), energy=3.0)
    v, f = cube_data(2.0)
    add_mesh("cube", v, f)
    warnings = []
    data = exported(warnings)
    kinds = sorted(lt["type"] for lt in data["lights"])
    assert kinds == ["flap", "flap", "point", "point", "spot"], kinds
    pt = next(lt for lt in data["lights"] if lt["type"] == "point" and lt["position"][2] == 3)
    assert np.allclose(pt["position"], (1, 2, 3)) and math.isclose(pt["intensity"], 0.5)
    assert np.allclose(pt["color"], (1.0, 0.5, 0.25))
    sp = next(lt for lt in data["lights"] if lt["type"] == "spot")
    assert math.isclose(sp["angle_deg"], 60.0, rel_tol=1e-5) and math.isclose(sp["blend"], 0.25)
    assert math.isclose(sp["intensity"], 2.0)
    # Rotating -Z by +30 degrees about X tips it towards +Y.
    expect = (0, math.sin(math.radians(30)), -math.cos(math.radians(30)))
    assert np.allclose(sp["direction"], expect, atol=1e-6), sp["direction"]
    flaps = sorted(
        (lt for lt in data["lights"] if lt["type"] == "flap"), key=lambda lt: lt["position"][0]
    )
    a, d = flaps
    assert np.allclose(a["size"], (2.0, 0.5)) and np.allclose(a["direction"], (0, 0, -1))
    assert np.allclose(a["up"], (-1, 0, 0), atol=1e-6), a["up"]  # Y axis turned 90 deg about Z
    ratio = 4.0 if bpy.app.version >= (4, 0, 0) else math.pi  # on-axis area/point, see docs
    assert math.isclose(a["intensity"], ratio * 100.0 / 1000.0)
    assert np.allclose(d["size"], (3.0, 1.5)), d["size"]  # disc: its bounding square, scaled
    sun = next(lt for lt in data["lights"] if lt["type"] == "point" and lt is not pt)
    assert math.isclose(sun["intensity"], 3.0)
    far = np.array(sun["position"])
    assert np.linalg.norm(far) > 500, "a sun is a far point lamp"
    to_sun = far / np.linalg.norm(far)
    assert np.allclose(
        to_sun, (0, -math.sin(math.radians(45)), math.cos(math.radians(45))), atol=1e-3
    ), to_sun
    assert any("sun" in w for w in warnings), warnings


def _project(cam, point):
    """The contract's camera model, inverted: (column, row) in pixels of a world point."""
    eye, look, up = (np.array(cam[k], dtype=float) for k in ("eye", "look_at", "up"))
    fwd = (look - eye) / np.linalg.norm(look - eye)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, fwd)
    rel = np.asarray(point, dtype=float) - eye
    x, y = rel @ right / (rel @ fwd), rel @ true_up / (rel @ fwd)
    t = math.tan(math.radians(cam["fov_deg"]) / 2)
    w, h = cam["width"], cam["height"]
    sx, sy = cam.get("shift", [0, 0])
    col = ((x - 2 * sx * t) / t + 1) / 2 * w
    row = (1 - (y - 2 * sy * t) / (t * h / w)) / 2 * h
    return col, row


def check_camera_lens_sensor_fit_and_shift():
    from bpy_extras.object_utils import world_to_camera_view

    scene = bpy.context.scene
    points = [(0.3, 0.5, 1.2), (-1.0, 1.0, 0.2), (1.4, -0.5, 2.0)]
    cases = [
        ("AUTO", 64, 36, 35.0, 0.0, 0.0),
        ("AUTO", 36, 64, 35.0, 0.1, -0.05),  # taller than wide: fits the height
        ("HORIZONTAL", 36, 64, 50.0, 0.2, 0.1),
        ("VERTICAL", 64, 36, 28.0, -0.15, 0.2),
        ("VERTICAL", 36, 64, 60.0, 0.05, 0.3),
    ]
    for fit, w, h, lens, shx, shy in cases:
        for obj in list(bpy.data.objects):
            bpy.data.objects.remove(obj)
        cam = add_camera(
            location=(0.5, -6, 2.5),
            target=(0, 0, 1),
            lens=lens,
            sensor_fit=fit,
            sensor_width=36.0,
            sensor_height=20.0,
            shift_x=shx,
            shift_y=shy,
        )
        scene.render.resolution_x, scene.render.resolution_y = w * 2, h * 2
        scene.render.resolution_percentage = 50  # applied: the exported size is w x h
        bpy.context.view_layer.update()
        data = exported()
        c = data["camera"]
        assert (c["width"], c["height"]) == (w, h), (c["width"], c["height"])
        for p in points:
            ndc = world_to_camera_view(scene, cam, Vector(p))
            col, row = _project(c, p)
            assert math.isclose(col, ndc.x * w, abs_tol=1e-3), (fit, w, h, p, col, ndc.x * w)
            assert math.isclose(row, (1 - ndc.y) * h, abs_tol=1e-3), (fit, p, row, ndc.y)


def check_bad_cameras_give_one_clear_line(tmp):
    v, f = cube_data(1.0)
    add_mesh("cube", v, f)
    out = os.path.join(tmp, "scene.json")
    try:
        exported()
    except export.ExportError as exc:
        assert "no active camera" in str(exc), str(exc)
    else:
        raise AssertionError("a scene without a camera must not export")
    cam = add_camera()
    for kind, word in (("ORTHO", "orthographic"), ("PANO", "panoramic")):
        cam.data.type = kind
        try:
            bpy.ops.raytree.export_scene(filepath=out)
        except RuntimeError as exc:
            text = str(exc)
            assert word in text and "Camera" in text and "\n" not in text.strip(), text
        else:
            raise AssertionError(f"{kind} camera must not export")
        assert not os.path.exists(out), "no file after a failed export"
    cam.data.type = "PERSP"
    bpy.ops.raytree.export_scene(filepath=out)
    assert core.load_scene(out).camera.width == bpy.context.scene.render.resolution_x
    try:
        bpy.ops.raytree.export_scene(filepath=os.path.join(tmp, "no", "such", "dir", "s.json"))
    except RuntimeError as exc:
        assert "cannot write" in str(exc), str(exc)
    else:
        raise AssertionError("an unwritable path must fail")
    assert not [n for n in os.listdir(tmp) if n.startswith(".raytree-")], "no temporary left"


# ---------------------------------------------------------------- rendering


def _read_f12_pixels(tmp, name="f12.exr"):
    """F12 through Blender's render pipeline, the Combined pass saved as 32-bit linear EXR and
    read back (Render Result has no readable pixels): (H, W, 4) rows bottom-up."""
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    settings = scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    settings.exr_codec = "ZIP"
    path = os.path.join(tmp, name)
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    assert engine.LAST.get("status") == "ok", engine.LAST
    img = bpy.data.images.load(path)
    try:
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
    finally:
        bpy.data.images.remove(img)
    return px.reshape(h, w, 4)


def check_f12_equals_core_render_of_exported_json(tmp):
    room()
    path = os.path.join(tmp, "room.json")
    bpy.ops.raytree.export_scene(filepath=path)
    pixels = _read_f12_pixels(tmp)
    expected = core.render(core.load_scene(path), "A").image  # a fresh render from the file
    assert pixels.shape == (H, W, 4), pixels.shape
    got = pixels[::-1, :, :3]  # Blender's rows run bottom-up
    assert np.allclose(pixels[..., 3], 1.0)
    # Float32 rounding only (the EXR stores float32 as it was written).
    assert np.allclose(got, expected, rtol=1e-6, atol=1e-7), float(np.abs(got - expected).max())
    assert expected.max() > 0.2 and (expected[..., 0] > expected[..., 2] + 0.1).any(), (
        "a real picture: bright, with the red box"
    )
    # The top and bottom halves differ (floor below, wall above): a flip would be caught.
    assert not np.allclose(got, got[::-1], atol=1e-3)
    with open(path, encoding="utf-8") as fh:
        assert json.load(fh) == engine.LAST["scene"], "F12 rendered the scene that was exported"


def check_f12_with_two_worker_processes_equals_one(tmp):
    """Workers are plain Python processes started from inside Blender (whose sys.executable is
    Blender itself, or a Python without numpy): the picture must not depend on their number."""
    room()
    scene = bpy.context.scene
    scene.raytree.algorithm = "B"
    one = _read_f12_pixels(tmp, "one.exr")
    from addon.core import parallel

    try:
        # Setting Workers starts the process at once, in the background (a standby worker),
        # and F12 takes it and keeps it for the next F12.
        scene.raytree.workers = 2
        assert parallel.standby_workers() == 1
        two = _read_f12_pixels(tmp, "two.exr")
        assert parallel.standby_workers() == 1
    finally:
        scene.raytree.workers = 1
        parallel.stop_standby()
    assert engine.LAST["result"].stats["workers"] == 2, engine.LAST["result"].stats.get("workers")
    assert np.array_equal(one, two), float(np.abs(one - two).max())
    assert one[..., :3].max() > 0.2, "a real picture"


def check_f12_on_a_dask_scheduler_equals_local(tmp):
    """The setting Dask Scheduler sends F12's tasks to that cluster, with the local image; where
    Blender's Python has no Dask (Debian's Blender 3.4), F12 fails in one line that says how to
    get it, and the image is not touched."""
    room()
    scene = bpy.context.scene
    scene.raytree.algorithm = "B_ADAPTIVE"
    one = _read_f12_pixels(tmp, "local.exr")
    try:
        import distributed
    except ImportError:
        distributed = None
    if distributed is None:
        scene.raytree.scheduler = "tcp://127.0.0.1:8786"
        try:
            try:
                bpy.ops.render.render()
            except RuntimeError:  # Blender 5 raises the engine's ERROR report
                pass
        finally:
            scene.raytree.scheduler = ""
        message = engine.LAST.get("message", "")
        assert engine.LAST.get("status") == "error", engine.LAST
        assert "dask.distributed" in message and "pip install" in message, message
        assert "\n" not in message, message
        return
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        scene.raytree.scheduler = f"  {cluster.scheduler_address} "  # (spaces are trimmed)
        two = _read_f12_pixels(tmp, "dask.exr")
    finally:
        scene.raytree.scheduler = ""
        cluster.close()
    stats = engine.LAST["result"].stats
    assert stats["scheduler"] == cluster.scheduler_address and stats["cluster_workers"] == 2
    assert np.array_equal(one, two), float(np.abs(one - two).max())
    assert one[..., :3].max() > 0.2, "a real picture"


def check_f12_says_a_long_brute_force_and_honours_the_octree_setting():
    """Before a brute-force F12 that will take long, the estimate and what C would take; the
    setting "Octree for A and B" renders A over the octree (which is C)."""
    from addon.core import limits

    room()
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, location=(0, 0, 1))
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    scene.raytree.algorithm = "A"
    saved = limits.LONG_PAIRS, limits.LONG_SECONDS
    limits.LONG_PAIRS, limits.LONG_SECONDS = 0, 0.0  # every brute force counts as long here
    try:
        bpy.ops.render.render()
        note = engine.LAST.get("estimate") or ""
        assert engine.LAST["status"] == "ok", engine.LAST.get("message")
        assert note.startswith("A on ") and "C (octree) would take about" in note, note
        assert engine.LAST["result"].stats["search"] == "brute force"
        scene.raytree.octree_search = True
        bpy.ops.render.render()
        assert engine.LAST["status"] == "ok", engine.LAST.get("message")
        assert engine.LAST["estimate"] is None  # over the octree: nothing to warn about
        assert engine.LAST["result"].stats["search"] == "octree"
    finally:
        limits.LONG_PAIRS, limits.LONG_SECONDS = saved


def check_render_operators_create_named_images():
    room()
    scene = bpy.context.scene
    user = bpy.data.images.new("RayTree A", 4, 4)  # the user's own image with our name
    user.pixels.foreach_set(np.full(64, 0.25, dtype=np.float32))
    user_before = np.empty(64, dtype=np.float32)
    user.pixels.foreach_get(user_before)
    assert bpy.ops.raytree.render(algorithm="A") == {"FINISHED"}
    ours = rendering.find_own_image("RayTree A")
    assert ours is not None and ours.name != "RayTree A", [i.name for i in bpy.data.images]
    assert tuple(user.size) == (4, 4)
    upx = np.empty(64, dtype=np.float32)
    user.pixels.foreach_get(upx)
    assert np.array_equal(upx, user_before), "the user's image is untouched"
    assert tuple(ours.size) == (W, H) and ours.is_float
    px = np.empty(W * H * 4, dtype=np.float32)
    ours.pixels.foreach_get(px)
    expected = core.render(core.load_scene(exported()), "A").image
    assert np.allclose(px.reshape(H, W, 4)[::-1, :, :3], expected, rtol=1e-6, atol=1e-7)
    assert scene.raytree.last_image == ours.name and scene.raytree.last_rays > 0
    assert "rays" in scene.raytree.last_summary
    count = len(bpy.data.images)
    bpy.ops.raytree.render(algorithm="A")
    assert len(bpy.data.images) == count, "a second render reuses RayTree's image"
    if not core_supports("B"):
        raise Skip("this core has no Algorithm B: B images not checked")
    assert bpy.ops.raytree.render(algorithm="B", mesh=4) == {"FINISHED"}
    b4 = rendering.find_own_image("RayTree B n=4")
    assert b4 is not None and b4.name == "RayTree B n=4" and tuple(b4.size) == (W, H)
    if core_supports("B-adaptive"):
        bpy.ops.raytree.render(algorithm="B_ADAPTIVE", mesh=3)
        assert rendering.find_own_image("RayTree B-adaptive n=3") is not None
    # Every further algorithm the core lists (C and D, with the octree) is in the enum and
    # renders into its image: C (A with an octree) per pixel, "RayTree C"; D with n, "D n=3".
    core_scene = core.load_scene(exported())
    for name in core.ALGORITHMS:
        if name in ("A", "B", "B-adaptive"):
            continue
        enum = name.replace("-", "_").upper()
        assert bpy.ops.raytree.render(algorithm=enum, mesh=3) == {"FINISHED"}, name
        label = f"RayTree {name}" if name == "C" else f"RayTree {name} n=3"
        img = rendering.find_own_image(label)
        assert img is not None, (label, [i.name for i in bpy.data.images])
        px = np.empty(W * H * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
        want = core.render(core_scene, name, mesh=3).image
        assert np.allclose(px.reshape(H, W, 4)[::-1, :, :3], want, rtol=1e-6, atol=1e-7), name


def check_cancel_stops_a_render():
    # Big enough for many chunks of work: an uncancelled render reports progress many times.
    room(resolution=(160, 120))
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    calls = []

    def count(fraction, phase):
        calls.append((fraction, phase))

    def cancel_at_first_progress(fraction, phase):
        calls.append((fraction, phase))
        rendering.CANCEL.set()  # as Esc would, at the first report of progress

    rendering.PROGRESS_HOOKS.append(count)
    try:
        bpy.ops.render.render()
    finally:
        rendering.PROGRESS_HOOKS.remove(count)
    assert engine.LAST.get("status") == "ok"
    working = [c for c in calls if c[1] != "done"]
    assert len(working) >= 2, calls  # uncancelled, the render reports several chunks of work
    calls.clear()
    rendering.PROGRESS_HOOKS.append(cancel_at_first_progress)
    try:
        bpy.ops.render.render()
        assert engine.LAST.get("status") == "cancelled", engine.LAST
        # The next check between chunks stopped it: no further progress, never "done".
        assert len(calls) == 1 and calls[0][1] != "done", calls
        calls.clear()
        result = bpy.ops.raytree.render(algorithm="A")
        assert result == {"CANCELLED"}, result
        assert len(calls) == 1, calls
        assert rendering.find_own_image("RayTree A") is None, "a cancelled render writes no image"
    finally:
        rendering.PROGRESS_HOOKS.remove(cancel_at_first_progress)
    assert not rendering.CANCEL.is_set(), "a cancel does not leak into the next render"
    scene.render.resolution_x, scene.render.resolution_y = W, H
    bpy.ops.render.render()
    assert engine.LAST.get("status") == "ok", "the next render runs"


def check_compare_mesh_sizes(tmp):
    room()
    scene = bpy.context.scene
    folder = os.path.join(tmp, "report")
    scene.raytree.compare_dir = folder
    assert bpy.ops.raytree.compare_mesh_sizes(sizes="2,4") == {"FINISHED"}
    with open(os.path.join(folder, "results.json"), encoding="utf-8") as fh:
        results = json.load(fh)
    got = [(r["algorithm"], r["mesh"]) for r in results["records"]]
    assert got == [("A", 1), ("B", 2), ("B", 4), ("B-adaptive", 2), ("B-adaptive", 4)], got
    assert os.path.exists(os.path.join(folder, "report.md"))
    assert os.path.exists(os.path.join(folder, "diff_B_n4.png"))
    data = exported()
    core_scene = core.load_scene(data)
    ref = core.render(core_scene, "A").image
    for algorithm, n in (("A", 1), ("B", 4), ("B-adaptive", 2)):
        name = "RayTree A" if n == 1 else f"RayTree {algorithm} n={n}"
        img = rendering.find_own_image(name)
        assert img is not None and img.name == name, [i.name for i in bpy.data.images]
        px = np.empty(W * H * 4, dtype=np.float32)
        img.pixels.foreach_get(px)
        px = px.reshape(H, W, 4)[::-1, :, :3].astype(np.float64)
        expected = core.render(core_scene, algorithm, mesh=max(n, 2)).image
        assert np.allclose(px, expected, rtol=1e-6, atol=1e-7), name
        # The error in the report is the RMSE of this image against A's, computed here anew.
        rec = next(r for r in results["records"] if (r["algorithm"], r["mesh"]) == (algorithm, n))
        rmse = float(np.sqrt(np.mean((expected - ref) ** 2)))
        assert math.isclose(rec["errors"]["rmse"], rmse, rel_tol=1e-5, abs_tol=1e-7), (name, rmse)
    last = json.loads(scene.raytree.last_compare)
    assert len(last["lines"]) == 5 and last["lines"][2].startswith("B n=4")
    assert "RMSE" in last["lines"][2] and last["folder"] == os.path.abspath(folder)
    # Relative to an unsaved .blend, the folder means nothing: a clear error, nothing written.
    scene.raytree.compare_dir = "//raytree_compare/"
    try:
        bpy.ops.raytree.compare_mesh_sizes(sizes="2")
    except RuntimeError as exc:
        assert "not saved" in str(exc), str(exc)
    else:
        raise AssertionError("a '//' folder of an unsaved .blend must be refused")
    try:
        bpy.ops.raytree.compare_mesh_sizes(sizes="2,x")
    except RuntimeError as exc:
        assert "sizes" in str(exc), str(exc)
    else:
        raise AssertionError("bad sizes must be refused")


def check_compare_cycles_button():
    from addon import cycles_compare

    props = bpy.ops.raytree.compare_cycles.get_rna_type()
    assert props is not None, "the panel's Compare with Cycles button has an operator"
    # The add-on always ships the Cycles comparison: the operator registered is that module's
    # own (what it does is tested with it, tests/cycles).
    assert bpy.types.RAYTREE_OT_compare_cycles.__module__ == cycles_compare.__name__


# ---------------------------------------------------------------- the user's data


SKIP_PROPS = {
    "use_nodes",
    "rna_type",
    "users",
    "tag",
    "is_evaluated",
    "original",
    "session_uid",
    "is_runtime_data",
    "preview",
    "id_data",
    "raytree",
    "is_dirty",
    "bl_rna",
}


def rna_dump(value, depth=0, limit=3):
    """A comparable dump of an RNA struct's properties (IDs referenced by name)."""
    if depth > limit or value is None:
        return None
    out = {}
    for prop in value.bl_rna.properties:
        key = prop.identifier
        if key in SKIP_PROPS:
            continue
        try:
            v = getattr(value, key)
        except (AttributeError, RuntimeError):
            continue
        if prop.type == "POINTER":
            if isinstance(v, bpy.types.ID):
                out[key] = v.name_full
            elif v is not None:
                out[key] = rna_dump(v, depth + 1, limit)
        elif prop.type == "COLLECTION":
            items = list(v)[:64]
            out[key] = [
                it.name_full if isinstance(it, bpy.types.ID) else rna_dump(it, depth + 1, limit)
                for it in items
            ]
        else:
            if hasattr(v, "__len__") and not isinstance(v, str):
                v = [x if not hasattr(x, "__len__") else list(x) for x in v]
            out[key] = v
    return out


def snapshot():
    bpy.context.view_layer.update()  # derived data (matrix_world) up to date before comparing
    snap = {}
    for coll in (
        "objects",
        "meshes",
        "materials",
        "lights",
        "cameras",
        "worlds",
        "collections",
        "node_groups",
    ):
        for idb in getattr(bpy.data, coll):
            snap[f"{coll}/{idb.name_full}"] = rna_dump(idb)
    for mat in bpy.data.materials:
        if mat.node_tree is not None:
            for node in mat.node_tree.nodes:
                snap[f"nodes/{mat.name}/{node.name}"] = [
                    (
                        s.identifier,
                        tuple(s.default_value)
                        if hasattr(s.default_value, "__len__")
                        else s.default_value,
                    )
                    for s in node.inputs
                    if hasattr(s, "default_value")
                ]
    for me in bpy.data.meshes:
        co = np.empty(len(me.vertices) * 3, dtype=np.float32)
        me.vertices.foreach_get("co", co)
        snap[f"co/{me.name}"] = co.tobytes()
    for sc in bpy.data.scenes:
        snap[f"scene/{sc.name}"] = (
            rna_dump(sc, limit=1),
            rna_dump(sc.render, limit=1),
            rna_dump(sc.view_settings, limit=1),
            sc.frame_current,
        )
    snap["images"] = sorted(
        i.name
        for i in bpy.data.images
        if rendering.IMAGE_MARKER not in i and i.name != "Render Result"
    )
    return snap


def check_blend_unchanged_by_export_and_render(tmp):
    room()
    v, f = cube_data(1.0)
    sub = add_mesh("smooth", v, f, location=(-2, 1, 0.5))
    sub.modifiers.new("Subdivision", "SUBSURF").levels = 1
    add_light("SUN", "Sun", rotation=(0.5, 0.2, 0), energy=2.0)
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    before = snapshot()
    bpy.ops.raytree.export_scene(filepath=os.path.join(tmp, "x.json"))
    bpy.ops.render.render()
    bpy.ops.raytree.render(algorithm="A")
    after = snapshot()
    changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    assert not changed, f"changed by RayTree: {changed[:5]}"


def check_register_unregister_register():
    import addon

    addon.unregister()
    try:
        assert not hasattr(bpy.types.Scene, "raytree")
        assert not hasattr(bpy.types.Material, "raytree")
        assert not hasattr(bpy.types, "RAYTREE_OT_render")
        assert not hasattr(bpy.types, "RAYTREE_PT_render")
        assert not hasattr(bpy.types, "RAYTREE_OT_compare_mesh_sizes")
        assert not hasattr(bpy.types, "RAYTREE_OT_compare_cycles")
        engines = {
            getattr(cls, "bl_idname", None)
            for cls in bpy.types.RenderEngine.__subclasses__()
            if getattr(cls, "is_registered", False)
        }
        assert "RAYTREE" not in engines, engines
        for name in engine.COMPAT_PANELS:
            panel = getattr(bpy.types, name, None)
            assert "RAYTREE" not in getattr(panel, "COMPAT_ENGINES", set()), name
    finally:
        addon.register()
    assert hasattr(bpy.types.Scene, "raytree") and hasattr(bpy.types, "RAYTREE_OT_render")
    assert "RAYTREE" in bpy.types.RENDER_PT_format.COMPAT_ENGINES
    room()
    bpy.context.scene.render.engine = "RAYTREE"
    bpy.ops.render.render()
    assert engine.LAST.get("status") == "ok"


BLEND_SAMPLES = (
    "room_mirror",
    "area_lamp",
    "ngons_subsurf",
    "instances",
    "textured_floor",
    "cornell_emissive",
    "glass_objects",
    "artist_sphere",
)


def check_blend_samples_open_and_match_their_json():
    folder = os.path.join(REPO, "blend_samples")
    # The add-on's own samples (scripts/make_blend_samples.py); the paper's scenes are another's.
    names = [n for n in BLEND_SAMPLES if os.path.exists(os.path.join(folder, n + ".blend"))]
    if not names:
        raise Skip("no blend_samples yet (scripts/make_blend_samples.py)")
    for name in names:
        bpy.ops.wm.open_mainfile(filepath=os.path.join(folder, name + ".blend"))
        path = os.path.join(folder, name + ".json")
        data = images.with_files(exported(), path, None)  # (small images are written inline)
        with open(path, encoding="utf-8") as fh:
            saved = json.load(fh)
        if bpy.app.version >= (4, 0, 0):
            _drop_versioned(data, saved)
        assert _close(data, saved), f"{name}: this Blender exports differently from the JSON"
        core.load_scene(saved)


def _blender_corner_normals(obj):
    """Blender's own corner normals of an object's evaluated mesh, corner by corner in world
    space (mathutils; the exporter reads them with foreach_get and numpy)."""
    mesh = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    try:
        if hasattr(mesh, "corner_normals"):  # Blender 4.1+
            local = [c.vector.copy() for c in mesh.corner_normals]
        else:
            mesh.calc_normals_split()
            local = [loop.normal.copy() for loop in mesh.loops]
    finally:
        obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh_clear()
    to_world = obj.matrix_world.to_3x3().inverted_safe().transposed()
    return np.array([list((to_world @ n).normalized()) for n in local])


def check_smooth_sphere_exports_blenders_corner_normals_and_renders_smoothly():
    import bmesh
    import scenekit

    me = bpy.data.meshes.new("sphere")
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(
        bm,
        u_segments=16,
        v_segments=8,
        **{"radius" if bpy.app.version >= (3, 0, 0) else "diameter": 1.0},
    )
    bm.to_mesh(me)
    bm.free()
    obj = bpy.data.objects.new("sphere", me)
    obj.location, obj.rotation_euler, obj.scale = (0.2, 0.1, 1.0), (0.3, 0.2, 0.4), (1, 1.2, 1)
    bpy.context.scene.collection.objects.link(obj)
    add_camera(location=(0.2, -4.5, 1.5), target=(0.2, 0.1, 1.0))
    add_light("POINT", "Lamp", location=(3, -4, 4), energy=1000.0)
    flat = exported()
    assert "corner_normals" not in flat["meshes"][0]  # Blender shades it flat: so does RayTree
    me.polygons.foreach_set("use_smooth", [True] * len(me.polygons))
    me.update()
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = 64
    scene.render.resolution_percentage = 100
    data = exported()
    mesh = data["meshes"][0]
    assert "smooth" not in mesh and len(mesh["corner_normals"]) == len(me.loops)
    np.testing.assert_allclose(mesh["corner_normals"], _blender_corner_normals(obj), atol=1e-6)
    smooth = core.render(core.load_scene(data), "A")
    data["normals"] = "flat"
    faceted = core.render(core.load_scene(data), "A")
    jumps_flat = scenekit.facet_jumps(faceted.image, faceted.polygon_ids)
    jumps = scenekit.facet_jumps(smooth.image, smooth.polygon_ids)
    assert len(jumps_flat) > 20
    assert np.median(jumps) < 0.1 * np.median(jumps_flat), (np.median(jumps), np.median(jumps_flat))


def _drop_versioned(data, saved):
    """Drops, from both, what 3.4 (which made the samples) and 4.0+ export differently by
    design: the Principled BSDF, rebuilt in 4.0 (its lobes, docs/cycles.md, and the paper's ks
    of a glossy one, docs/addon.md "Materials"), and the spot's axis cosine, which only Cycles
    before 4.0 applies. Everything else must be the same."""
    for entry, old in zip(data["materials"], saved["materials"], strict=False):
        glossy = old.get("principled", {}).get("roughness", 1.0) < 1.0
        for key in ("principled",) + (("ks",) if glossy else ()):
            entry.pop(key, None)
            old.pop(key, None)
    for entry in data["lights"] + saved["lights"]:
        entry.pop("axis_cosine", None)


def _close(a, b, tol=1e-5):
    if isinstance(a, dict):
        return (
            isinstance(b, dict) and a.keys() == b.keys() and all(_close(a[k], b[k], tol) for k in a)
        )
    if isinstance(a, list):
        return (
            isinstance(b, list)
            and len(a) == len(b)
            and all(_close(x, y, tol) for x, y in zip(a, b, strict=True))
        )
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(a, b, rel_tol=tol, abs_tol=tol)
    return a == b


def needs_tmp(fn):
    import inspect

    return "tmp" in inspect.signature(fn).parameters


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rendering.CANCEL.clear()
    engine.LAST.clear()


# ---------------------------------------------------------------- the engine: render region


def _set_border(scene, crop, box=(0.213, 0.777, 0.3, 0.901)):
    """A Render Region whose edges fall between pixels and on no multiple of a mesh size."""
    r = scene.render
    r.use_border, r.use_crop_to_border = True, crop
    r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = box


def check_render_region_gives_the_full_renders_pixels(tmp):
    """F12 with a Render Region, cropped or not: the region's pixels are the full render's, bit
    for bit (both read back from Blender's 32-bit EXR), for A, B and B-adaptive; where the
    region is and how big is what Blender itself made of the border (its saved image)."""
    scene = room()
    runs = [("A", 4)] + [(a, 3) for a in ("B", "B_ADAPTIVE") if core_supports(a.replace("_", "-"))]
    for algorithm, mesh in runs:
        scene.raytree.algorithm, scene.raytree.mesh = algorithm, mesh
        scene.render.use_border = False
        full = _read_f12_pixels(tmp, f"full_{algorithm}.exr")  # (H, W, 4), bottom-up
        assert full.shape == (H, W, 4) and full[..., :3].max() > 0.2, "a real picture"
        _set_border(scene, crop=False)
        uncropped = _read_f12_pixels(tmp, f"uncropped_{algorithm}.exr")
        assert uncropped.shape == full.shape, uncropped.shape
        # Blender composes the region into the frame: alpha 1 there, 0 around it.
        ys, xs = np.nonzero(uncropped[..., 3] > 0)
        y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
        assert (y1 - y0, x1 - x0) != (H, W) and (uncropped[y0:y1, x0:x1, 3] == 1).all()
        got, want = uncropped[y0:y1, x0:x1], full[y0:y1, x0:x1]
        assert np.array_equal(got, want), (algorithm, float(np.abs(got - want).max()))
        # The engine rendered exactly that part (its region, rows top-down).
        assert engine.LAST["region"] == (H - y1, H - y0, x0, x1), (engine.LAST["region"], y0, x0)
        assert engine.LAST["result"].stats["rays"]["primary"] < (y1 - y0 + 2 * mesh) * W
        _set_border(scene, crop=True)
        cropped = _read_f12_pixels(tmp, f"cropped_{algorithm}.exr")
        assert cropped.shape == (y1 - y0, x1 - x0, 4), (cropped.shape, (y0, y1, x0, x1))
        assert np.array_equal(cropped, full[y0:y1, x0:x1]), algorithm
        assert np.array_equal(engine.LAST["image"][::-1], cropped[..., :3]), "LAST = the result"
    scene.render.use_border = False


# ---------------------------------------------------------------- the engine: viewport


def _fake_view(view, window, width=W, height=H):
    """What view_update/view_draw read of the context: the view's matrices and the region's
    size (a 3D viewport has them; background mode has no viewport to take them from)."""
    from types import SimpleNamespace

    return SimpleNamespace(
        region_data=SimpleNamespace(view_matrix=view, window_matrix=window),
        region=SimpleNamespace(width=width, height=height),
        scene=bpy.context.scene,
    )


def _camera_view(lens=50.0, width=W, height=H, near=0.1, far=100.0):
    """The scene camera's view matrix and Blender's viewport projection of ``lens`` (72 mm)."""
    view = [list(r) for r in bpy.context.scene.camera.matrix_world.inverted()]
    half = 36.0 / lens * near
    hx, hy = (half, half * height / width) if width >= height else (half * width / height, half)
    proj = [
        [near / hx, 0, 0, 0],
        [0, near / hy, 0, 0],
        [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
        [0, 0, -1, 0],
    ]
    return view, proj


def check_viewport_refines_from_coarse_b_to_a_and_restarts_on_changes():
    """Rendered shading's job: B n=16, 8, 4, then A, in a thread; the last image is the core's A
    of the view's camera, bit for bit; the same scene again keeps the job, a moved object or a
    new view cancels it and starts again; an orthographic view is refused in one line."""
    from addon import viewport

    room()
    dg = bpy.context.evaluated_depsgraph_get()
    view, proj = _camera_view()
    state = viewport.ViewportState()
    try:
        state.scene_changed(_fake_view(view, proj), dg)
        job = state.job
        assert job is not None and job.finished.wait(120), state.status()
        assert job.error is None and job.done, (job.error, job.version)
        assert job.label == "A" and state.status() == "RayTree: Algorithm A"
        want = core.render(core.load_scene(state.data), "A").image
        assert np.array_equal(job.image, want), "the refined image is A's"
        assert job.image.shape == (H, W, 3) and want.max() > 0.2
        state.scene_changed(_fake_view(view, proj), dg)
        assert state.job is job, "an unchanged scene keeps the finished render"
        bpy.data.objects["box"].location.x += 0.5
        dg = bpy.context.evaluated_depsgraph_get()
        state.scene_changed(_fake_view(view, proj), dg)
        moved = state.job
        assert moved is not job and state.data != job.data, "a moved object restarts"
        turned = [row[:] for row in view]
        turned[0][3] += 0.25
        state.view_changed(_fake_view(turned, proj))
        assert state.job is not moved and moved.cancelled.is_set(), "a new view restarts"
        assert moved.finished.wait(60) and state.job.finished.wait(120)
        assert state.data["camera"]["eye"] != job.data["camera"]["eye"]
        ortho = [[0.2, 0, 0, 0], [0, 0.25, 0, 0], [0, 0, -0.01, 0], [0, 0, 0, 1]]
        state.view_changed(_fake_view(view, ortho))
        assert state.job is None and "orthographic" in state.status(), state.status()
    finally:
        state.free()
    assert state not in viewport._VIEWS


def check_viewport_cancel_stops_the_job_at_once():
    """A restart's cancel reaches the core through its cancel callback: the job stops at the
    next check, with (almost) no work after it, and never reaches A."""
    from addon import viewport

    room(resolution=(160, 120))
    data = exported()
    job = viewport.ViewJob(data, stages=(("A", None),))
    job.cancel()
    assert job.finished.wait(60)
    assert job.version == 0 and job.image is None and job.error is None
    assert job.progress_after_cancel <= 1, job.progress_after_cancel


# ---------------------------------------------------------------- what comes in from a .blend


def check_missing_library_is_an_export_warning(tmp):
    """A mesh linked from a library that is then deleted: Blender opens the file with an
    empty placeholder; the export (and F12's report) names the library and the object."""
    lib, main = os.path.join(tmp, "lib.blend"), os.path.join(tmp, "main.blend")
    add_mesh("LibCube", *cube_data(1.0))
    bpy.ops.wm.save_as_mainfile(filepath=lib)
    reset()
    room()
    with bpy.data.libraries.load(lib, link=True, relative=True) as (_, into):
        into.objects = ["LibCube"]
    for obj in into.objects:
        bpy.context.scene.collection.objects.link(obj)
    bpy.ops.wm.save_as_mainfile(filepath=main)
    os.remove(lib)
    bpy.ops.wm.open_mainfile(filepath=main)
    warnings = []
    data = exported(warnings)
    assert not any(m["name"] == "LibCube" for m in data["meshes"]), "a placeholder has no mesh"
    found = [w for w in warnings if "library 'lib.blend'" in w and "is missing" in w]
    assert len(found) == 1 and "object 'LibCube'" in found[0], warnings
    bpy.context.scene.render.engine = "RAYTREE"
    bpy.ops.render.render()
    assert engine.LAST.get("status") == "ok", engine.LAST
    assert found[0] in engine.LAST["warnings"], engine.LAST["warnings"]


def check_nan_vertex_names_the_object_and_vertex():
    room()
    box = bpy.data.objects["box"]
    box.data.vertices[6].co = (0.5, float("nan"), 0.5)  # 3.4 clamps an infinity to FLT_MAX
    box.data.update()  # Blender 3.4 does not tag the mesh for a new evaluation by itself
    try:
        exported()
    except export.ExportError as exc:
        assert str(exc).startswith("object 'box', vertex 6: not a finite number"), str(exc)
    else:
        raise AssertionError("a NaN vertex was exported")


def _render_blend_module():
    import sys

    scripts = os.path.join(REPO, "scripts")
    if scripts not in sys.path:
        sys.path.insert(0, scripts)
    import render_blend

    return render_blend


def _png_size_and_pixels(path):
    img = bpy.data.images.load(path)
    try:
        w, h = img.size
        px = np.empty(w * h * 4, dtype=np.float32)
        img.pixels.foreach_get(px)  # a byte image: the stored bytes / 255
    finally:
        bpy.data.images.remove(img)
    return (w, h), px.reshape(h, w, 4)[::-1, :, :3]


def check_render_blend_writes_the_engine_result_at_its_size(tmp):
    """scripts/render_blend.py's PNG writer keeps the size of the image it is given (the
    engine's result, e.g. a cropped render region), never the scene's frame, and changes no
    setting of the scene."""
    room()
    scene = bpy.context.scene
    scene.view_settings.view_transform = "Standard"
    before = (scene.render.image_settings.file_format, len(bpy.data.images))
    scene.render.image_settings.file_format = "JPEG"
    image = np.linspace(0.0, 1.0, 11 * 17 * 3).reshape(11, 17, 3)
    path = os.path.join(tmp, "odd.png")
    _render_blend_module().write_png(path, image)
    assert scene.render.image_settings.file_format == "JPEG"
    assert len(bpy.data.images) == before[1], "the writer's image is removed"
    size, pixels = _png_size_and_pixels(path)
    assert size == (17, 11), size
    from addon.core import imageio

    expected = imageio.to_8bit(image) / 255.0  # the Standard view transform: plain sRGB
    assert np.abs(pixels - expected).max() <= 1.01 / 255, np.abs(pixels - expected).max()
    assert not [n for n in os.listdir(tmp) if n != "odd.png"], os.listdir(tmp)


def check_render_blend_writes_a_cropped_region_as_the_engine_renders_it(tmp):
    room()
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    scene.render.use_border, scene.render.use_crop_to_border = True, True
    scene.render.border_min_x, scene.render.border_max_x = 0.25, 0.75
    scene.render.border_min_y, scene.render.border_max_y = 0.5, 1.0
    try:
        bpy.ops.render.render()
    except RuntimeError:
        pass
    # What Blender's Render Result holds with "Crop to Render Region": the region alone.
    assert engine.LAST.get("status") == "ok", engine.LAST.get("message")
    image = engine.LAST["image"]
    path = os.path.join(tmp, "crop.png")
    _render_blend_module().write_png(path, image)
    size, _ = _png_size_and_pixels(path)
    assert size == (image.shape[1], image.shape[0]), (size, image.shape)
    assert size == (W // 2, H // 2), size


# ---------------------------------------------------------------- the buttons as F12


def _f12_like_scene():
    """The room, plus what the viewport and F12 see differently: an object hidden in the
    viewport only (hide_viewport), one hidden with the eye icon (hide_set), one hidden from
    renders (hide_render), and a subdivision with more render levels than viewport levels."""
    room()
    v, f = cube_data(0.6)
    add_mesh("viewport_off", v, f, location=(-1.5, 0.5, 0.3)).hide_viewport = True
    add_mesh("eye_off", v, f, location=(1.0, -0.5, 0.3)).hide_set(True)
    add_mesh("render_off", v, f, location=(0, -1.0, 0.3)).hide_render = True
    smooth = add_mesh("smooth", v, f, location=(-0.5, -1.5, 0.3))
    mod = smooth.modifiers.new("Subdivision", "SUBSURF")
    mod.levels, mod.render_levels = 0, 1
    return bpy.context.scene


def check_buttons_render_what_f12_renders():
    from addon import operators

    scene = _f12_like_scene()
    scene.render.engine = "RAYTREE"
    scene.raytree.algorithm = "B"  # F12's setting: the button's own algorithm must win
    bpy.ops.render.render()
    f12 = engine.LAST["scene"]
    assert bpy.ops.raytree.render(algorithm="A") == {"FINISHED"}
    button = engine.LAST["scene"]
    assert engine.LAST["label"] == "A", engine.LAST["label"]
    names = {m["name"]: len(m["faces"]) for m in button["meshes"]}
    assert names == {m["name"]: len(m["faces"]) for m in f12["meshes"]}
    # What F12 renders: hidden in the viewport is still rendered, hide_render is not, and a
    # modifier gives its render levels (a cube subdivided once: 24 faces).
    assert "viewport_off" in names and "eye_off" in names and "render_off" not in names, names
    assert names["smooth"] == 24, names["smooth"]
    img = rendering.find_own_image("RayTree A")
    px = np.empty(W * H * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    want = core.render(core.load_scene(f12), "A").image
    assert np.allclose(px.reshape(H, W, 4)[::-1, :, :3], want, rtol=1e-6, atol=1e-7)
    # The comparisons export the same scene (the render depsgraph, through the engine).
    (data,), _ = operators.export_for_render(bpy.context)
    assert {m["name"] for m in data["meshes"]} == set(names)
    assert scene.raytree.algorithm == "B", "the F12 setting is left as it was"


def check_button_render_with_another_engine_puts_it_back():
    room()
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    assert bpy.ops.raytree.render(algorithm="A") == {"FINISHED"}
    assert scene.render.engine == "BLENDER_WORKBENCH"
    assert rendering.find_own_image("RayTree A") is not None


def check_override_starts_from_the_mapped_values():
    mat = principled("shiny", **{"Base Color": (0.5, 0.6, 0.7, 1), "Roughness": 0.5})
    mapped = export.material_to_paper(mat, [])
    mat.raytree.use_override = True
    got = export.material_to_paper(mat, [])
    for key in ("ka", "kd", "ks", "shininess", "kt", "ior"):
        assert math.isclose(got[key], mapped[key], rel_tol=1e-6, abs_tol=1e-7), key
    assert not math.isclose(mapped["shininess"], 10.0), "not the property's default"
    mat.raytree.kd = 0.25  # then the user's own value is used
    assert math.isclose(export.material_to_paper(mat, [])["kd"], 0.25)


def check_report_folder_stays_the_blend_folder_and_ours(tmp):
    room()
    scene = bpy.context.scene
    blend_dir = os.path.join(tmp, "project", "shots")
    os.makedirs(blend_dir)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(blend_dir, "shot.blend"))
    scene = bpy.context.scene
    elsewhere = os.path.join(tmp, "elsewhere")
    os.makedirs(elsewhere)
    theirs = os.path.join(elsewhere, "report.md")
    with open(theirs, "w", encoding="utf-8") as fh:
        fh.write("not RayTree's\n")
    scene.raytree.compare_dir = "//../../elsewhere/"
    try:
        bpy.ops.raytree.compare_mesh_sizes(sizes="2")
    except RuntimeError as exc:
        assert "leads out of the .blend's folder" in str(exc), str(exc)
    else:
        raise AssertionError("a report folder that climbs out of the .blend's folder is refused")
    assert os.listdir(elsewhere) == ["report.md"]
    # A folder the user picked (absolute) that holds other files: the report goes into a
    # RayTree subfolder there, and the user's report.md is left as it was.
    scene.raytree.compare_dir = elsewhere
    assert bpy.ops.raytree.compare_mesh_sizes(sizes="2") == {"FINISHED"}
    with open(theirs, encoding="utf-8") as fh:
        assert fh.read() == "not RayTree's\n"
    sub = os.path.join(elsewhere, "raytree_report")
    assert os.path.exists(os.path.join(sub, "report.md")), os.listdir(elsewhere)
    assert os.path.exists(os.path.join(sub, ".raytree-report"))
    # Inside the .blend's folder, '//' works, and a second run rewrites its own report.
    scene.raytree.compare_dir = "//raytree_compare/"
    for _ in range(2):
        assert bpy.ops.raytree.compare_mesh_sizes(sizes="2") == {"FINISHED"}
    assert os.path.exists(os.path.join(blend_dir, "raytree_compare", "results.json"))


def check_comparison_jobs_cancel_repeatedly():
    """The comparison's thread, started and cancelled again and again (as Esc does): each
    cancel returns with the thread gone, an error that says cancelled, and no image kept
    beyond the renders finished before it."""
    from addon import jobs, mesh_compare, operators

    room(resolution=(120, 90))
    (data,), _ = operators.export_for_render(bpy.context)
    scene = core.load_scene(data)
    for k in range(6):
        done = []
        job = jobs.Job(mesh_compare.comparison_work(scene, [2, 3], None, done)).start()
        if k % 2:
            while job.running and not done:
                pass  # cancel after the first render came back
        assert job.cancel(wait=True, timeout=30), "the thread ended"
        assert not job.running
        if job.error is None:
            continue  # it finished before the cancel arrived: a whole result
        assert isinstance(job.error, (core.RenderCancelled, jobs.JobCancelled)), job.error
        assert len(done) < 7
    # And the engine's request is never left behind for the next F12.
    jobs.request(jobs.EngineRequest(algorithm="C"))
    jobs.drop()
    assert jobs.take() is None


def check_comparison_estimate():
    from addon import mesh_compare, operators

    room(resolution=(320, 240))
    (data,), _ = operators.export_for_render(bpy.context)
    seconds, how = mesh_compare.estimate(data, [2, 4])
    assert seconds > 0 and "trial" in how, (seconds, how)
    small, factor = mesh_compare._shrunk(data)
    cam = small["camera"]
    assert cam["width"] * cam["height"] <= mesh_compare.TRIAL_PIXELS * 1.1
    assert math.isclose(cam["width"] / cam["height"], 320 / 240, rel_tol=0.05)
    assert math.isclose(factor, 320 * 240 / (cam["width"] * cam["height"]))


def check_button_renders_cancel_again_and_again():
    """A button render cancelled at its first, second, ... progress report, again and again
    (as Esc does, through raytree.cancel's flag): each stops with no image, leaves no request
    for the next F12, and the render after the last cancel runs whole."""
    from addon import jobs

    room(resolution=(160, 120))
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    seen = []
    count = []
    rendering.PROGRESS_HOOKS.append(lambda f, p: count.append(p))
    try:
        bpy.ops.raytree.render(algorithm="A")
    finally:
        rendering.PROGRESS_HOOKS.pop()
    working = len([p for p in count if p != "done"])  # reports before the last chunk's end
    bpy.data.images.remove(rendering.find_own_image("RayTree A"))

    def cancel_at(k):
        def hook(fraction, phase):
            seen.append(phase)
            if len(seen) >= k:
                rendering.CANCEL.set()

        return hook

    for k in [1, working - 1, 1, max(1, working // 2), 1]:
        seen.clear()
        hook = cancel_at(k)
        rendering.PROGRESS_HOOKS.append(hook)
        try:
            assert bpy.ops.raytree.render(algorithm="A") == {"CANCELLED"}, k
        finally:
            rendering.PROGRESS_HOOKS.remove(hook)
        assert engine.LAST.get("status") == "cancelled" and "done" not in seen, (k, seen)
        assert rendering.find_own_image("RayTree A") is None
        assert not rendering.CANCEL.is_set() and jobs.take() is None
    assert bpy.ops.raytree.render(algorithm="A") == {"FINISHED"}
    assert rendering.find_own_image("RayTree A") is not None


def check_comparison_process_cancels_again_and_again():
    """The modal comparison's process (addon/jobs.py), started and cancelled repeatedly: the
    process is terminated and joined every time; uncancelled, it gives the report's records."""
    from addon import jobs, operators

    room(resolution=(64, 48))
    (data,), _ = operators.export_for_render(bpy.context)
    for _ in range(3):
        images = []
        job = jobs.Job(
            jobs.in_process(
                jobs.compare_mesh_sizes_child, data, [2, 3], None, on_message=images.append
            )
        ).start()
        assert job.cancel(wait=True, timeout=30) and not job.running
        assert job.error is None or isinstance(job.error, jobs.JobCancelled), job.error
    images = []
    job = jobs.Job(
        jobs.in_process(jobs.compare_mesh_sizes_child, data, [2], None, on_message=images.append)
    ).start()
    while job.running:
        time.sleep(0.05)
    assert job.error is None, job.error
    got = [(r["algorithm"], r["mesh"]) for r in job.result["records"]]
    assert got == [("A", 1), ("B", 2), ("B-adaptive", 2)], got
    assert [m[0] for m in images] == ["image"] * 3 and images[0][3].shape == (48, 64, 3)


# ---------------------------------------------------------------- world, glass, emission


def _emission_material(name, color, strength):
    """A node material whose Surface is an Emission shader alone."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    node = nodes.new("ShaderNodeEmission")
    node.inputs["Color"].default_value = (*color, 1.0)
    node.inputs["Strength"].default_value = strength
    links.new(node.outputs["Emission"], out.inputs["Surface"])
    return mat


def _grey_world(value, strength):
    world = bpy.data.worlds.new("Grey")
    world.color = (value, value, value)
    if bpy.app.version < (5, 0, 0):
        world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    bg.inputs["Color"].default_value = (value, value, value, 1.0)
    bg.inputs["Strength"].default_value = strength
    bpy.context.scene.world = world
    return value * strength


def _near(values, expected, tol=1e-6):
    return len(values) == len(expected) and all(
        abs(a - b) <= tol for a, b in zip(values, expected, strict=True)
    )


def check_world_is_background_and_ambient_unless_custom():
    room()
    bpy.data.objects.remove(bpy.data.objects["back"])  # the sky is seen behind the room
    scene = bpy.context.scene
    scene.raytree.background = (0.3, 0.0, 0.0)
    # no world: the panel's colours, as before
    data = exported()
    assert _near(data["background"], [0.3, 0.0, 0.0]) and data["ambient"][0] > 0.09, data
    radiance = _grey_world(0.2, 1.5)
    data = exported()
    assert _near(data["background"], [radiance] * 3), data["background"]
    assert _near(data["ambient"], [radiance] * 3), data["ambient"]
    # where no polygon is seen the image is the world's colour (the sky above the room)
    result = core.render(core.load_scene(data), "A")
    assert (result.polygon_ids < 0).any()
    assert np.allclose(result.image[result.polygon_ids < 0], radiance, rtol=1e-6)
    scene.raytree.world_source = "CUSTOM"
    assert _near(exported()["background"], [0.3, 0.0, 0.0])
    scene.raytree.shading = "CALIBRATED"
    # the calibrated model takes Cycles' world whatever the choice
    assert _near(exported()["background"], [radiance] * 3)


def check_glass_gets_the_depth_it_needs_to_be_seen_through():
    glass = principled("glass", **{"Transmission Weight|Transmission": 1.0, "IOR": 1.5})
    v, f = cube_data(1.0)
    add_mesh("glass cube", v, f, location=(0, 0, 1), materials=[glass])
    quad("floor", 8, (0, 0, 0), materials=[principled("white")])
    add_camera()
    add_light("POINT", "Lamp", location=(1.5, -2.5, 4.0), energy=800.0)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.raytree.max_depth = 2
    warnings = []
    data = exported(warnings)
    assert data["max_depth"] == 3 and any("raised to 3" in w for w in warnings), warnings
    # seen through the cube (entering and leaving it), the lit floor: not black
    result = core.render(core.load_scene(data), "A")
    cube = np.isin(result.polygon_ids, np.arange(6))
    assert cube.any() and result.image[cube].max() > 0.05
    scene.raytree.glass_depth = False
    warnings = []
    assert exported(warnings)["max_depth"] == 2
    assert any("glass renders black" in w for w in warnings), warnings
    scene.raytree.max_depth = 4
    assert exported()["max_depth"] == 4


def check_emission_is_exported_seen_and_lights_on_request():
    panel_mat = _emission_material("panel", (1.0, 0.5, 0.25), 4.0)
    glow = principled("glow", **{"Emission Color|Emission": (0.2, 0.4, 0.6, 1.0)})
    glow.node_tree.nodes["Principled BSDF"].inputs["Emission Strength"].default_value = 2.0
    quad("floor", 8, (0, 0, 0), materials=[principled("white")])
    quad("panel", 1.0, (0, 0, 2.2), rotation=(math.pi, 0, 0), materials=[panel_mat])
    quad("glow", 1.0, (0, 2.0, 1.0), rotation=(math.pi / 2, 0, 0), materials=[glow])
    add_camera(location=(0, -6, 1.2), target=(0, 0, 1.0))
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.raytree.ambient = (0.0, 0.0, 0.0)  # no world: the panel's ambient
    warnings = []
    data = exported(warnings)
    mats = {m["name"]: m for m in data["materials"]}
    assert _near(mats["panel"]["emission"], [4.0, 2.0, 1.0])
    assert mats["panel"]["kd"] == 0 and mats["panel"]["ka"] == 0  # an Emission shader alone
    assert _near(mats["glow"]["emission"], [0.4, 0.8, 1.2], 1e-5)
    assert "emission" not in mats["white"]
    s = core.load_scene(data)
    assert s.lights == [] and sum("lights nothing" in w for w in s.warnings) == 2
    result = core.render(s, "A")
    panel = result.polygon_ids == 1
    assert panel.any() and np.allclose(result.image[panel], [4.0, 2.0, 1.0], rtol=1e-5)
    scene.raytree.emission_lights = True
    data = exported()
    assert data["emission_lights"] is True
    s = core.load_scene(data)
    assert len(s.lights) == 4  # two emissive quads, a flap per side each
    lit = core.render(s, "A")
    floor = lit.polygon_ids == 0
    # (without the option the floor shows the emitters only in its faint mirror term, ks 0.02)
    assert floor.any() and lit.image[floor].mean() > 2 * result.image[floor].mean()


# Every check_ function of this module, by name (the lanes run them one by one).


# ---------------------------------------------------------------- image textures

# The 2 x 2 texels of the test image, row 0 at the bottom (Blender's order), as 8-bit values.
TEXELS = np.array([[[255, 0, 0], [0, 255, 0]], [[0, 0, 255], [255, 128, 0]]], dtype=np.float64)


def _texel_image(name="texels"):
    """A generated 2 x 2 byte image (sRGB) holding TEXELS, and its texels read back."""
    img = bpy.data.images.new(name, 2, 2, alpha=False)
    rgba = np.concatenate([TEXELS / 255, np.ones((2, 2, 1))], axis=2).astype(np.float32)
    img.pixels.foreach_set(rgba.ravel())
    back = np.empty(16, dtype=np.float32)
    img.pixels.foreach_get(back)
    return img, back.reshape(2, 2, 4)[:, :, :3]


def _textured_plane(img, bsdf="ShaderNodeBsdfPrincipled"):
    """A 2 x 2 plane at z = 0 with UV (0, 0) at (-1, -1), its material's colour from ``img``
    (Closest), seen from above by a camera whose view it fills."""
    mat = bpy.data.materials.new("textured")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    out = next(n for n in nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    shader = nodes.new(bsdf) if bsdf != "ShaderNodeBsdfPrincipled" else None
    if shader is None:
        shader = next(n for n in nodes if n.bl_idname == bsdf)
    links.new(shader.outputs[0], out.inputs["Surface"])
    tex = nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = img, "Closest"
    links.new(tex.outputs["Color"], (shader.inputs.get("Base Color") or shader.inputs["Color"]))
    obj = quad("plane", 2.0, (0, 0, 0), materials=[mat])
    layer = obj.data.uv_layers.new(name="UVMap")
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float32).ravel()
    (
        layer.uv.foreach_set("vector", uv)
        if hasattr(layer, "uv")
        else layer.data.foreach_set("uv", uv)
    )
    add_camera(location=(0, 0, 3), target=(0, 0, 0))
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = 20
    scene.render.resolution_percentage = 100
    scene.raytree.ambient = (0.5, 0.5, 0.5)
    return obj, mat


def _srgb_decode(c):
    c = np.asarray(c, dtype=np.float64)
    return np.where(c < 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _quarters_match_texels(image, texels):
    """Pixel rows run top-down: the top-left quarter is u < 0.5, v > 0.5 (texel row 1)."""
    h, w = image.shape[:2]
    corners = [((0.25, 0.25), (1, 0)), ((0.25, 0.75), (1, 1)), ((0.75, 0.25), (0, 0))]
    for (row, col), (tr, tc) in [*corners, ((0.75, 0.75), (0, 1))]:
        got = image[int(row * h), int(col * w)]
        want = 0.5 * _srgb_decode(texels[tr, tc])  # ambient 0.5 x ka 1 x the decoded texel
        assert np.allclose(got, want, rtol=1e-5, atol=1e-6), (row, col, got, want)


def check_image_texture_exports_texels_uvs_and_renders_them(tmp):
    img, texels = _texel_image()
    obj, mat = _textured_plane(img)
    _read_f12_pixels(tmp)  # the test's own F12 output settings (file path too), set before
    before = (snapshot(), _image_state(img))
    warnings = []
    data = exported(warnings)
    (entry,) = data["images"]
    assert entry["colorspace"] == "sRGB" and entry["name"] == img.name
    assert np.array_equal(np.asarray(entry["pixels"])[:, :, :3], texels)
    texture = data["materials"][0]["base_color_texture"]
    assert texture["image"] == img.name and texture["interpolation"] == "Closest"
    assert texture["extension"] == "REPEAT"
    assert data["materials"][0]["color"] == [1.0, 1.0, 1.0]
    assert not any("Base Color" in w for w in warnings), warnings
    assert len(data["meshes"][0]["corner_uvs"]) == 4
    _quarters_match_texels(core.render(core.load_scene(data), "A").image, texels)
    # Written as a file: a small image inline, a larger one in a .npy beside the JSON (here
    # forced); both render the texels.
    for inline in (images.INLINE_TEXELS, 0):
        path = os.path.join(tmp, f"plane{inline}.json")
        images.INLINE_TEXELS, saved = inline, images.INLINE_TEXELS
        try:
            bpy.ops.raytree.export_scene(filepath=path)
        finally:
            images.INLINE_TEXELS = saved
        with open(path, encoding="utf-8") as fh:
            written = json.load(fh)["images"][0]
        assert ("pixels" in written) == bool(inline), written.keys()
        if not inline:
            assert os.path.exists(os.path.join(tmp, written["file"]))
        _quarters_match_texels(core.render(core.load_scene(path), "A").image, texels)
    # The calibrated model: albedo of a white base colour, times the texel.
    calibrated = export.export_scene(bpy.context.evaluated_depsgraph_get(), [], "calibrated")
    assert calibrated["materials"][0]["albedo"] == [1.0, 1.0, 1.0]
    # F12 renders the texels (in memory), and nothing of the user's data changed.
    f12 = _read_f12_pixels(tmp)[::-1, :, :3]  # Blender's rows run bottom-up
    _quarters_match_texels(f12, texels)
    after = (snapshot(), _image_state(img))
    changed = sorted(
        k for k in set(before[0]) | set(after[0]) if before[0].get(k) != after[0].get(k)
    )
    assert not changed, f"changed by RayTree: {changed[:5]}"
    assert after[1] == before[1], [a == b for a, b in zip(after[1], before[1], strict=True)]


def _image_state(img):
    px = np.empty(len(img.pixels), dtype=np.float32)
    img.pixels.foreach_get(px)
    return img.packed_file is None, img.filepath, img.source, img.is_dirty, px.tobytes()


def check_texture_times_a_constant_through_a_multiply_mix():
    """glTF's baseColorFactor: Image Texture x constant C in a Multiply Mix node (the 3.4+ Mix
    node and the older MixRGB): the exported colour is C and the render C x the texel."""
    factor = (0.5, 1.0, 0.25, 1.0)
    tried = []
    for kind in ("ShaderNodeMix", "ShaderNodeMixRGB"):
        reset()
        img, texels = _texel_image()
        obj, mat = _textured_plane(img)
        tree = mat.node_tree
        try:
            mix = tree.nodes.new(kind)
        except RuntimeError:  # a Blender without this node type
            continue
        if kind == "ShaderNodeMix":
            mix.data_type = "RGBA"
        mix.blend_type = "MULTIPLY"
        sockets = [s for s in mix.inputs if s.enabled and s.type in ("RGBA", "VALUE")]
        fac, first, second = sockets
        fac.default_value, second.default_value = 1.0, factor
        tex = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeTexImage")
        principled = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
        tree.links.new(tex.outputs["Color"], first)
        out = next(s for s in mix.outputs if s.enabled and s.type == "RGBA")
        tree.links.new(out, principled.inputs["Base Color"])
        data = exported()
        assert data["materials"][0]["base_color_texture"]["image"] == img.name, kind
        assert np.allclose(data["materials"][0]["color"], factor[:3]), data["materials"][0]
        image = core.render(core.load_scene(data), "A").image
        _quarters_match_texels(image / np.array(factor[:3]), texels)
        tried.append(kind)
    assert len(tried) == 2, tried  # both node types exist in 3.4 and 5.0


def check_diffuse_bsdf_texture_from_a_png_file_and_other_links_warn_once(tmp):
    """A file image (a PNG written here, top row first as PNG stores it) feeds a Diffuse BSDF;
    its texels are the file's bytes / 255, Blender's bottom row first."""
    from addon.core import imageio

    path = os.path.join(tmp, "texels.png")
    imageio.write_bytes(path, imageio.png_bytes(TEXELS[::-1].astype(np.uint8)))
    img = bpy.data.images.load(path)
    texels = TEXELS / 255
    obj, mat = _textured_plane(img, "ShaderNodeBsdfDiffuse")
    nodes = mat.node_tree.nodes
    diffuse = next(n for n in nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    noise = nodes.new("ShaderNodeTexNoise")
    mat.node_tree.links.new(noise.outputs["Fac"], diffuse.inputs["Roughness"])
    warnings = []
    data = exported(warnings)
    assert data["materials"][0]["base_color_texture"]["image"] == img.name
    exported_texels = np.asarray(data["images"][0]["pixels"], dtype=np.float64)[:, :, :3]
    assert np.allclose(exported_texels, texels, atol=1e-7), exported_texels
    linked = [w for w in warnings if noise.name in w]
    assert len(linked) == 1 and "Roughness" in linked[0] and diffuse.name in linked[0], warnings
    _quarters_match_texels(core.render(core.load_scene(data), "A").image, texels)


CHECKS = {name: fn for name, fn in sorted(globals().items()) if name.startswith("check_")}
