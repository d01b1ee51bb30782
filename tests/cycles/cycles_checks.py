"""RayTree's calibrated mode against Cycles, written once and run in both Blender lanes.

Each ``check_*`` starts from Blender's empty factory scene, builds a tiny scene with bpy,
renders it with Cycles (addon/cycles_compare.py's comparable settings) and with RayTree, and
asserts. The bpy 5.0 lane (test_bpy.py) runs them in-process; the Debian Blender 3.4 lane
(test_cli.py) runs them inside ``blender -b --factory-startup --python cli_driver.py``. No
pytest here: this module must also run inside Debian's Blender.

The scene: a camera 4 m above a diffuse floor, looking straight down, horizontal field of view
with tan(fov / 2) = 0.75, 48 x 36 pixels. Pixel (row r from the top, column c) is seen at the
floor point x = ((c + 0.5) / 48 * 2 - 1) * 3, y = (1 - (r + 0.5) / 36 * 2) * 2.25 (Blender's
camera: the image's top is the camera's +Y, its width spans the sensor).
"""

from __future__ import annotations

import math
import os
import sys
import tempfile

import bpy
import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

sys.path.insert(0, os.path.join(REPO, "scripts"))
import make_cycles_scene  # noqa: E402  the reference scene's one-BSDF materials

from addon import cycles_compare as cc  # noqa: E402
from addon.core import core, metrics  # noqa: E402

W, H = 48, 36
CAMERA_HEIGHT = 4.0
TAN_HALF = 0.75
ALBEDO = 0.6
PIXELS = [(5, 5), (10, 30), (18, 24), (25, 40), (30, 8), (17, 12), (3, 44)]
NEW_SPOT = bpy.app.version >= (4, 0, 0)  # Cycles 4.0 dropped the spot's cos(angle) factor


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)


def floor_point(r, c):
    x = ((c + 0.5) / W * 2 - 1) * TAN_HALF * CAMERA_HEIGHT
    y = (1 - (r + 0.5) / H * 2) * TAN_HALF * CAMERA_HEIGHT * H / W
    return np.array([x, y, 0.0])


def plane_scene(kind, location, power, **lamp_settings):
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.render.resolution_percentage = 100
    make_cycles_scene.black_world(bpy, scene)
    mat = make_cycles_scene.material(bpy, "Floor", "diffuse", (ALBEDO, ALBEDO, ALBEDO))
    me = bpy.data.meshes.new("Floor")
    me.from_pydata([(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)], [], [(0, 1, 2, 3)])
    me.materials.append(mat)
    floor = bpy.data.objects.new("Floor", me)
    scene.collection.objects.link(floor)
    cam = bpy.data.cameras.new("Camera")
    cam.sensor_fit = "HORIZONTAL"
    cam.angle = 2 * math.atan(TAN_HALF)
    cam_obj = bpy.data.objects.new("Camera", cam)
    cam_obj.location = (0, 0, CAMERA_HEIGHT)  # no rotation: looks down -Z, image top is +Y
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    light = bpy.data.lights.new("Lamp", kind)
    light.energy = power
    light.shadow_soft_size = 0.0
    for key, value in lamp_settings.items():
        setattr(light, key, value)
    lamp = bpy.data.objects.new("Lamp", light)
    lamp.location = location  # no rotation: a spot points down -Z
    scene.collection.objects.link(lamp)
    return scene


def render_both(scene, samples=16):
    """(Cycles image, calibrated A image), both (H, W, 3) linear, row 0 at the top."""
    _, calibrated = cc.export_both(bpy.context, [])
    raytree = core.render(calibrated, "A").image
    with tempfile.TemporaryDirectory(prefix="raytree-test-") as folder:
        with cc.SettingsGuard() as guard:
            guard.apply(
                cc.comparable_settings(
                    scene, calibrated.max_depth, samples, os.path.join(folder, "x")
                )
            )
            cycles, _ = cc.render_cycles(scene, samples, folder)
    return cycles, raytree


def lambert(point, lamp, power):
    """albedo / pi * P / (4 pi) * cos(theta) / r^2 for a lamp above the floor."""
    rel = np.asarray(lamp, float) - point
    r = float(np.linalg.norm(rel))
    return ALBEDO / math.pi * power / (4 * math.pi) * (rel[2] / r) / r**2


# ---------------------------------------------------------------- checks


def check_point_lamp_on_a_diffuse_plane():
    lamp, power = (0.7, -0.4, 2.0), 300.0
    scene = plane_scene("POINT", lamp, power)
    cycles, raytree = render_both(scene)
    for r, c in PIXELS:
        expect = lambert(floor_point(r, c), lamp, power)
        got_c, got_r = float(cycles[r, c, 1]), float(raytree[r, c, 1])
        assert abs(got_c - expect) <= 0.02 * expect, (r, c, got_c, expect, "Cycles vs analytic")
        assert abs(got_r - got_c) <= 0.02 * got_c, (r, c, got_r, got_c, "RayTree vs Cycles")


def check_spot_cone_edge_on_the_same_pixels():
    # A spot 2.5 m above the floor pointing down, 60 deg cone, hard edge: the floor is lit
    # within 2.5 tan(30 deg) of the point below it. Pixels whose centre lies within 1 cm of that
    # circle are left out (either answer is right there).
    lamp, power, size = (0.3, 0.2, 2.5), 500.0, math.radians(60.0)
    scene = plane_scene("SPOT", lamp, power, spot_size=size, spot_blend=0.0)
    cycles, raytree = render_both(scene)
    radius = lamp[2] * math.tan(size / 2)
    rows, cols = np.mgrid[0:H, 0:W]
    x = ((cols + 0.5) / W * 2 - 1) * TAN_HALF * CAMERA_HEIGHT
    y = (1 - (rows + 0.5) / H * 2) * TAN_HALF * CAMERA_HEIGHT * H / W
    dist = np.hypot(x - lamp[0], y - lamp[1])
    clear = np.abs(dist - radius) > 0.01
    inside = dist < radius
    lit_c = cycles[..., 0] > 1e-6
    lit_r = raytree[..., 0] > 1e-6
    assert inside.sum() > 100 and (~inside & clear).sum() > 100, "the edge must cross the image"
    assert np.array_equal(lit_c[clear], inside[clear]), "Cycles' cone is not the analytic one"
    assert np.array_equal(lit_r[clear], lit_c[clear]), "RayTree's cone edge differs from Cycles'"
    # Inside the cone: the point lamp's value, times cos(angle from the axis) before 4.0.
    for r, c in PIXELS:
        if not (inside[r, c] and clear[r, c]):
            continue
        p = floor_point(r, c)
        cos_a = lamp[2] / float(np.linalg.norm(np.asarray(lamp) - p))
        expect = lambert(p, lamp, power) * (1.0 if NEW_SPOT else cos_a)
        got_c, got_r = float(cycles[r, c, 0]), float(raytree[r, c, 0])
        assert abs(got_c - expect) <= 0.02 * expect, (r, c, got_c, expect, "Cycles spot")
        assert abs(got_r - got_c) <= 0.02 * got_c, (r, c, got_r, got_c, "RayTree spot")


def _snapshot(scene):
    owners = {
        "render": scene.render,
        "image_settings": scene.render.image_settings,
        "cycles": scene.cycles,
        "view_settings": scene.view_settings,
        "display_settings": scene.display_settings,
    }
    for obj in scene.objects:
        if obj.type == "LIGHT":
            owners[f"light {obj.data.name}"] = obj.data
    snap = {}
    for label, owner in owners.items():
        for prop in owner.bl_rna.properties:
            if prop.identifier == "rna_type" or prop.type in ("POINTER", "COLLECTION"):
                continue
            value = getattr(owner, prop.identifier)
            if hasattr(value, "__len__") and not isinstance(value, str):
                value = tuple(value)
            snap[f"{label}.{prop.identifier}"] = value
    return snap


def check_user_render_settings_are_restored():
    scene = plane_scene("POINT", (0.5, 0.0, 2.0), 200.0)
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.filepath = "//user_output_"
    scene.render.image_settings.file_format = "PNG"
    scene.render.film_transparent = True
    cy = scene.cycles
    cy.samples, cy.diffuse_bounces, cy.glossy_bounces, cy.max_bounces = 7, 3, 5, 9
    cy.sample_clamp_indirect, cy.filter_width = 10.0, 2.5
    cy.pixel_filter_type = "BLACKMAN_HARRIS"
    cy.use_denoising, cy.seed = True, 42
    # The factory view transform (Filmic in 3.4, AgX in 5.0) is left: it is not Standard.
    scene.view_settings.exposure, scene.view_settings.gamma = 0.3, 1.2
    light = scene.objects["Lamp"].data
    light.shadow_soft_size = 0.25
    if hasattr(light, "use_soft_falloff"):
        light.use_soft_falloff = True
    before = _snapshot(scene)
    images_before = {img.name for img in bpy.data.images}
    with tempfile.TemporaryDirectory(prefix="raytree-test-report-") as out:
        results = cc.compare_cycles(bpy.context, [1, 2], out, reference_samples=4)
        written = sorted(os.listdir(out))
    after = _snapshot(scene)
    changed = {k: (before[k], after.get(k)) for k in before if before[k] != after.get(k)}
    assert not changed, f"settings changed by the comparison: {changed}"
    # Only RayTree's two images are new (and Blender's own Render Result, which any render
    # makes): the EXRs read back are gone again.
    images_after = {img.name for img in bpy.data.images} - {"Render Result"}
    assert images_after - images_before == {cc.SIDE_BY_SIDE_IMAGE, cc.DIFFERENCE_IMAGE}, (
        images_after - images_before
    )
    side = bpy.data.images[cc.SIDE_BY_SIDE_IMAGE]
    # The three pictures and, above them, the band of their labels (cycles_report.label_band:
    # the font's 7 rows and 2 rows of margin above and below, at scale 1 for this width).
    from addon import cycles_report

    assert tuple(side.size) == (3 * W + 4, H + cycles_report.GLYPH_H + 4), tuple(side.size)
    for name in ("results.json", "report.md", "side_by_side.png", "difference.png"):
        assert name in written, (name, written)
    assert [r["samples"] for r in results["cycles"]] == [1, 2]


# Texels (8-bit sRGB, row 0 at the bottom) of the textured floor, a 4 x 4 pattern of 4 colours.
TEXEL_COLOURS = np.array([[230, 60, 60], [60, 200, 80], [70, 90, 220], [220, 200, 60]], float)
TEXEL_INDEX = np.array([[0, 1, 2, 3], [1, 2, 3, 0], [2, 3, 0, 1], [3, 0, 1, 2]])


def _texture_floor(scene):
    """The floor's Diffuse BSDF Color from a generated 4 x 4 image (Closest, REPEAT) whose
    texels, through the floor's UVs u = x / 6 + 1/2, v = y / 4.5 + 1/2, are 12 x 9 pixels."""
    img = bpy.data.images.new("texels", 4, 4, alpha=False)
    rgba = np.concatenate([TEXEL_COLOURS[TEXEL_INDEX] / 255, np.ones((4, 4, 1))], axis=2)
    img.pixels.foreach_set(rgba.astype(np.float32).ravel())
    floor = scene.objects["Floor"]
    mat = floor.data.materials[0]
    diffuse = next(n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfDiffuse")
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = img, "Closest"
    mat.node_tree.links.new(tex.outputs["Color"], diffuse.inputs["Color"])
    corners = np.array([(-10, -10), (10, -10), (10, 10), (-10, 10)], dtype=np.float64)
    uv = np.column_stack([corners[:, 0] / 6 + 0.5, corners[:, 1] / 4.5 + 0.5])
    layer = floor.data.uv_layers.new(name="UVMap")
    flat = uv.astype(np.float32).ravel()
    (
        layer.uv.foreach_set("vector", flat)
        if hasattr(layer, "uv")
        else layer.data.foreach_set("uv", flat)
    )
    back = np.empty(64, dtype=np.float32)
    img.pixels.foreach_get(back)
    return back.reshape(4, 4, 4)[:, :, :3]


def check_textured_plane_under_a_point_lamp():
    """Calibrated A against Cycles on texel interiors (pixel centres 2 pixels or more from a
    texel's edge, where Cycles' pixel filter sees one texel): within 2% per pixel and channel,
    and both within 2% of texel / pi * P / (4 pi) cos / r^2 (the texel decoded from sRGB)."""
    lamp, power = (0.7, -0.4, 2.0), 300.0
    scene = plane_scene("POINT", lamp, power)
    texels = _texture_floor(scene)
    cycles, raytree = render_both(scene)
    decoded = np.where(texels < 0.04045, texels / 12.92, ((texels + 0.055) / 1.055) ** 2.4)
    checked = 0
    for r in range(H):
        for c in range(W):
            p = floor_point(r, c)
            u, v = p[0] / 6 + 0.5, p[1] / 4.5 + 0.5
            # distance to the nearest texel edge, in pixels (12 x 9 pixels per texel)
            du = min((u * 4) % 1, 1 - (u * 4) % 1) * 12
            dv = min((v * 4) % 1, 1 - (v * 4) % 1) * 9
            if min(du, dv) < 2.0:
                continue
            texel = decoded[int(np.floor(v * 4)) % 4, int(np.floor(u * 4)) % 4]
            expect = texel * lambert(p, lamp, power) / ALBEDO
            got_c, got_r = cycles[r, c], raytree[r, c]
            assert np.allclose(got_c, expect, rtol=0.02), (r, c, got_c, expect, "Cycles")
            assert np.allclose(got_r, got_c, rtol=0.02), (r, c, got_r, got_c, "RayTree")
            checked += 1
    assert checked > 200, checked


def check_emissive_cornell_box_lights_like_cycles():
    """The Cornell box lit only by its emissive ceiling panel (blend_samples/cornell_emissive):
    the panel glows with its radiance in both renderers; RayTree's flaps (Emission Lights)
    light the box as Cycles' mesh light does, to within the point-like shadow ray of
    one flap (soft shadows and the panel's near field are approximate); without them RayTree
    shows the panel and nothing else."""
    import make_blend_samples

    from raytree_core.analysis import metrics

    make_blend_samples.cornell_emissive()
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = W, H
    cycles, raytree = render_both(scene, samples=32)
    _, calibrated = cc.export_both(bpy.context, [])
    ids = core.render(calibrated, "A").polygon_ids
    panel = ids == next(i for i, m in enumerate(calibrated.polygons.material) if m == 3)
    strength = make_blend_samples.CORNELL_PANEL[1]
    assert panel.any() and np.allclose(raytree[panel], strength, rtol=1e-5)
    assert np.allclose(cycles[panel], strength, rtol=0.02), cycles[panel].mean()
    mask = ~metrics.silhouette_band(ids)
    lit = metrics.image_errors(raytree, cycles, mask)["rel_mse"]
    scene.raytree.emission_lights = False
    _, unlit_scene = cc.export_both(bpy.context, [])
    unlit = metrics.image_errors(core.render(unlit_scene, "A").image, cycles, mask)["rel_mse"]
    # Measured: 0.060 against Cycles 5.0, 0.108 against 3.4 (whose box is 6% brighter), 0.52
    # and 0.57 without the flaps.
    assert lit < 0.15 and lit < 0.25 * unlit, (lit, unlit)
    means = float(raytree.mean()), float(cycles.mean())
    assert abs(means[0] - means[1]) < 0.12 * means[1], means


# ---------------------------------------------------------------- Principled highlights

# Relative MSE (metrics.rel_mse, silhouettes masked) within which calibrated A must match
# converged Cycles on the scenes below; the Cycles noise floor (two seeds) is far below it.
HIGHLIGHT_REL_MSE = 0.01
DONE_WHEN_REL_MSE = 0.02


def default_principled(name):
    """A new material as Blender makes it: the default Principled BSDF (roughness 0.5)."""
    mat = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0):  # 5.0 gives every new material its node tree
        mat.use_nodes = True
    return mat


def smooth_sphere(scene, name, centre, radius, mat, rings=24, segments=48):
    """A UV sphere (poles as triangle fans), smooth-shaded."""
    theta = np.linspace(0, math.pi, rings + 1)[1:-1]
    phi = np.linspace(0, 2 * math.pi, segments, endpoint=False)
    t, p = np.meshgrid(theta, phi, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    verts = [(0, 0, 1), *ring.tolist(), (0, 0, -1)]
    top, bottom = 0, len(verts) - 1
    faces = [(top, 1 + j, 1 + (j + 1) % segments) for j in range(segments)]
    for i in range(rings - 2):
        a, b = 1 + i * segments, 1 + (i + 1) * segments
        faces += [
            (a + j, b + j, b + (j + 1) % segments, a + (j + 1) % segments) for j in range(segments)
        ]
    last = 1 + (rings - 2) * segments
    faces += [(last + (j + 1) % segments, last + j, bottom) for j in range(segments)]
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(radius * np.asarray(v) + centre) for v in verts], [], faces)
    me.polygons.foreach_set("use_smooth", [True] * len(me.polygons))
    me.materials.append(mat)
    obj = bpy.data.objects.new(name, me)
    scene.collection.objects.link(obj)
    return obj


def look_camera(scene, location, target, width, height, lens=50.0):
    cam = bpy.data.cameras.new("Camera")
    cam.lens = lens
    cam_obj = bpy.data.objects.new("Camera", cam)
    cam_obj.location = location
    forward = np.asarray(target, float) - np.asarray(location, float)
    # Blender's camera looks down its -Z with +Y up: track -Z to the target, Y up the world Z.
    from mathutils import Vector

    cam_obj.rotation_euler = Vector(forward.tolist()).to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(cam_obj)
    scene.camera = cam_obj
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100


def add_lamp(scene, kind, location, power, target=None, **settings):
    light = bpy.data.lights.new(f"{kind.title()} lamp", kind)
    light.energy = power
    light.shadow_soft_size = 0.0
    for key, value in settings.items():
        setattr(light, key, value)
    obj = bpy.data.objects.new(light.name, light)
    obj.location = location
    if target is not None:
        from mathutils import Vector

        d = Vector(target) - Vector(location)
        obj.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()
    scene.collection.objects.link(obj)
    return obj


def render_compare(scene, samples, seed=0):
    """(Cycles image, calibrated A's render result) of the scene as it stands."""
    _, calibrated = cc.export_both(bpy.context, [])
    result = core.render(calibrated, "A")
    with tempfile.TemporaryDirectory(prefix="raytree-test-") as folder:
        with cc.SettingsGuard() as guard:
            guard.apply(
                cc.comparable_settings(
                    scene, calibrated.max_depth, samples, os.path.join(folder, "x")
                )
            )
            scene.cycles.seed = seed
            cycles, _ = cc.render_cycles(scene, samples, folder)
    return cycles, result


def masked_rel_mse(image, reference, ids):
    """metrics.image_errors' rel_mse over the pixels off the silhouettes (as the comparison's
    report masks them, cycles_report.fill_errors)."""
    return metrics.image_errors(image, reference, ~metrics.silhouette_band(ids))["rel_mse"]


def check_principled_highlight_on_a_sphere():
    # The default Principled BSDF (roughness 0.5) on a smooth sphere under a point lamp, black
    # world: the highlight's peak and the whole image match converged Cycles.
    reset()
    scene = bpy.context.scene
    make_cycles_scene.black_world(bpy, scene)
    smooth_sphere(scene, "Sphere", (0, 0, 0), 1.0, default_principled("Default"))
    look_camera(scene, (0, -5, 1.0), (0, 0, 0), 64, 48)
    add_lamp(scene, "POINT", (2.5, -3.0, 3.0), 1000.0)
    cycles, result = render_compare(scene, samples=8)
    raytree = result.image
    peak_c = np.unravel_index(np.argmax(cycles[..., 1]), cycles.shape[:2])
    peak_r = np.unravel_index(np.argmax(raytree[..., 1]), raytree.shape[:2])
    assert max(abs(a - b) for a, b in zip(peak_c, peak_r, strict=True)) <= 1, (peak_c, peak_r)
    top_c, top_r = float(cycles[peak_c][1]), float(raytree[peak_r][1])
    assert abs(top_r - top_c) <= 0.03 * top_c, (top_r, top_c, "highlight peak")
    err = masked_rel_mse(raytree, cycles, result.polygon_ids)
    assert err < HIGHLIGHT_REL_MSE, err


def textured_floor_material(floor):
    """The floor's Principled BSDF (roughness 1) takes its Base Color from an Image Texture:
    make_blend_samples' packed 8 x 8 sRGB checker, Linear, REPEAT, twice each way by the UVs."""
    import make_blend_samples

    img = make_blend_samples.checker_image("checker")
    mat = make_blend_samples.textured("Floor", img, "PRINCIPLED", "Linear", "REPEAT")
    make_blend_samples.set_uvs(floor, [(0, 0), (2, 0), (2, 2), (0, 2)])
    floor.data.materials[0] = mat


def build_done_when_scene():
    """The issue's scene: a smooth-shaded sphere with the default Principled BSDF, an
    image-textured floor and a diffuse box under a point lamp and a spot (radius 0), black
    world."""
    reset()
    scene = bpy.context.scene
    make_cycles_scene.black_world(bpy, scene)
    smooth_sphere(scene, "Sphere", (-0.6, 0.3, 1.0), 1.0, default_principled("Default"))
    floor = [(-6, -6, 0), (6, -6, 0), (6, 6, 0), (-6, 6, 0)]
    plain = make_cycles_scene.material(bpy, "Plain", "diffuse", (0.5, 0.45, 0.4))
    obj = make_cycles_scene.mesh_object(bpy, scene, "Floor", floor, [(0, 1, 2, 3)], plain)
    textured_floor_material(obj)
    box = make_cycles_scene.material(bpy, "Box", "diffuse", (0.2, 0.35, 0.7))
    x0, x1, y0, y1, h = 0.9, 1.9, -1.2, -0.2, 0.9
    corners = [(x0, y0, 0), (x1, y0, 0), (x1, y1, 0), (x0, y1, 0)]
    verts = corners + [(x, y, h) for x, y, _ in corners]
    faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
    make_cycles_scene.mesh_object(bpy, scene, "Box", verts, faces, box)
    look_camera(scene, (1.0, -7.0, 3.2), (0, 0, 0.7), 80, 60)
    add_lamp(scene, "POINT", (3.0, -3.0, 4.0), 500.0)
    spot = {"spot_size": math.radians(50), "spot_blend": 0.3}
    add_lamp(scene, "SPOT", (-3.0, -2.5, 4.5), 800.0, target=(-0.5, 0.0, 0.5), **spot)
    return scene


DONE_WHEN_SAMPLES = 32


def check_done_when_scene_within_two_percent():
    scene = build_done_when_scene()
    cycles, result = render_compare(scene, samples=DONE_WHEN_SAMPLES)
    # The floor really is textured: the exported scene samples the checker.
    assert cc.export_both(bpy.context, [])[1].textures is not None, "the floor lost its texture"
    err = masked_rel_mse(result.image, cycles, result.polygon_ids)
    assert err < DONE_WHEN_REL_MSE, err


CHECKS = {
    name: fn for name, fn in sorted(globals().items()) if name.startswith("check_") and callable(fn)
}
