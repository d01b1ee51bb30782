"""Builds the .blend files of test_blend_input.py, in either Blender:

    blender -b --factory-startup --python tests/addon/make_input_blends.py -- OUT_DIR
    python tests/addon/make_input_blends.py OUT_DIR                       # the bpy module

scene.blend (checks.room() at 48 x 36, dither off so that two saved PNGs compare exactly),
standard.blend (the same with the Standard view transform), nan.blend (vertex 3 of 'box' is
NaN), missing_lib.blend (object 'LibCube' linked from lib.blend, which is then deleted),
huge.blend (65536 x 65536 pixels), raw.blend (scene.blend saved uncompressed) and, saved
compressed, zstd.blend.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.dirname(os.path.dirname(HERE)), HERE]

import bpy  # noqa: E402
import checks  # noqa: E402

import addon  # noqa: E402


def save(out, name, **options):
    bpy.ops.wm.save_as_mainfile(filepath=os.path.join(out, name), copy=True, **options)


def room_scene():
    checks.reset()
    scene = checks.room()
    scene.render.engine = "RAYTREE"
    scene.render.dither_intensity = 0.0  # F12's save adds dither noise; RayTree's does not
    return scene


def missing_library(out):
    """A mesh object linked from lib.blend, saved, then lib.blend deleted."""
    lib = os.path.join(out, "lib.blend")
    checks.reset()
    checks.add_mesh("LibCube", *checks.cube_data(1.0))
    bpy.ops.wm.save_as_mainfile(filepath=lib)
    room_scene()
    with bpy.data.libraries.load(lib, link=True, relative=True) as (_, into):
        into.objects = ["LibCube"]
    for obj in into.objects:
        bpy.context.scene.collection.objects.link(obj)
    save(out, "missing_lib.blend", compress=False)
    os.remove(lib)


def main(out):
    addon.register()
    scene = room_scene()
    save(out, "scene.blend", compress=False)
    save(out, "raw.blend", compress=False)
    save(out, "zstd.blend", compress=True)
    scene.view_settings.view_transform = "Standard"
    save(out, "standard.blend", compress=False)
    scene = room_scene()
    bpy.data.objects["box"].data.vertices[3].co = (float("nan"), 0.0, 0.0)
    save(out, "nan.blend", compress=False)
    scene = room_scene()
    scene.render.resolution_x = scene.render.resolution_y = 65536
    save(out, "huge.blend", compress=False)
    missing_library(out)


main(sys.argv[-1])
