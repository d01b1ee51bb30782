"""Screenshot of Blender's real interface with RayTree: Render properties, after a RayTree render.

    xvfb-run -a -s "-screen 0 1600x1200x24" blender --factory-startup \
        --python scripts/screenshot_ui.py -- [--blend blend_samples/room_mirror.blend] \
        [--out docs/img/render_panel.png]

Opens the sample, selects RayTree as the render engine, opens Properties > Render, renders
"RayTree A" as the panel's button does (the operator's invoke: modal, the core in a thread),
shows that image in the big editor and saves a screenshot of the whole window
(bpy.ops.screen.screenshot); then shows Properties > Material of a mesh with a material (the
RayTree material panel) and saves OUT_material.png; then quits. Exit status 1, and a line
naming the step, on an error (a panel that fails to draw prints its traceback on stderr).
"""

from __future__ import annotations

import argparse
import os
import sys

import bpy

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)


def parse():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="screenshot_ui")
    p.add_argument("--blend", default=os.path.join(REPO, "blend_samples", "room_mirror.blend"))
    p.add_argument("--out", default=os.path.join(REPO, "docs", "img", "render_panel.png"))
    return p.parse_args(argv)


ARGS = parse()


def areas(kind):
    window = bpy.context.window_manager.windows[0]
    return [a for a in window.screen.areas if a.type == kind]


def step(fn):
    """A timer callback that quits Blender on an error instead of leaving it running."""

    def run():
        try:
            return fn()
        except Exception as exc:
            print(f"screenshot_ui: error in {fn.__name__}: {type(exc).__name__}: {exc}")
            sys.stderr.flush()
            os._exit(1)

    return run


def setup():
    import addon

    addon.register()
    bpy.ops.wm.open_mainfile(filepath=ARGS.blend, load_ui=False)
    bpy.app.timers.register(step(arrange), first_interval=1.0)


def arrange():
    scene = bpy.context.window_manager.windows[0].scene
    scene.render.engine = "RAYTREE"
    scene.raytree.algorithm = "B"
    for area in areas("PROPERTIES"):
        area.spaces.active.context = "RENDER"
    # The big editor shows the render; Properties keeps the factory layout's width (what a user
    # sees first; bpy.ops.screen.area_move refuses to run from a script in Blender 3.4).
    view = max(areas("VIEW_3D"), key=lambda a: a.width * a.height)
    view.type = "IMAGE_EDITOR"
    bpy.app.timers.register(step(render_and_show), first_interval=0.5)
    return None


def render_and_show():
    """Press "Render A" as a user does: the operator's invoke (a modal operator whose core runs
    in a thread, Esc cancels), then wait for its image."""
    window = bpy.context.window_manager.windows[0]
    props = next(a for a in window.screen.areas if a.type == "PROPERTIES")
    region = next(r for r in props.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window, screen=window.screen, area=props, region=region):
        started = bpy.ops.raytree.render("INVOKE_DEFAULT", algorithm="A")
    assert started == {"RUNNING_MODAL"}, started
    bpy.app.timers.register(step(show_when_done), first_interval=0.5)
    return None


WAITED = [0]


def show_when_done():
    scene = bpy.context.window_manager.windows[0].scene
    image = bpy.data.images.get(scene.raytree.last_image) if scene.raytree.last_image else None
    if image is None:
        WAITED[0] += 1
        if WAITED[0] > 120:
            raise RuntimeError("the modal RayTree render did not finish within 60 s")
        return 0.5  # poll again
    window = bpy.context.window_manager.windows[0]
    for area in areas("IMAGE_EDITOR"):
        area.spaces.active.image = image
        region = next(r for r in area.regions if r.type == "WINDOW")
        with bpy.context.temp_override(window=window, area=area, region=region):
            bpy.ops.image.view_zoom_ratio(ratio=4.0)  # the tiny render, large enough to see
    print(f"screenshot_ui: {scene.raytree.last_summary}", file=sys.stderr)
    bpy.app.timers.register(step(shoot), first_interval=1.0)
    return None


def quit_blender():
    bpy.ops.wm.quit_blender()
    return None


def screenshot(path):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "PROPERTIES")
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.screen.screenshot(filepath=os.path.abspath(path))
    print(f"screenshot_ui: wrote {path}", file=sys.stderr)


def shoot():
    screenshot(ARGS.out)
    # Then the material's RayTree panel (the mapped coefficients) of the red box.
    window = bpy.context.window_manager.windows[0]
    layer = window.view_layer
    obj = next(o for o in layer.objects if o.type == "MESH" and o.active_material is not None)
    obj.select_set(True)
    layer.objects.active = obj
    for area in areas("PROPERTIES"):
        area.tag_redraw()  # its tabs follow the active object once it has redrawn
    bpy.app.timers.register(step(show_material), first_interval=0.5)
    return None


def show_material():
    for area in areas("PROPERTIES"):
        area.spaces.active.context = "MATERIAL"
        area.tag_redraw()
    bpy.app.timers.register(step(shoot_material), first_interval=1.0)
    return None


def scroll_to_bottom():
    """The RayTree material panel comes after Blender's Surface panel: scroll down to it."""
    window = bpy.context.window_manager.windows[0]
    for area in areas("PROPERTIES"):
        region = next(r for r in area.regions if r.type == "WINDOW")
        with bpy.context.temp_override(window=window, area=area, region=region):
            for _ in range(20):
                bpy.ops.view2d.scroll_down(page=True)


def shoot_material():
    scroll_to_bottom()
    screenshot(material_path())
    bpy.app.timers.register(quit_blender, first_interval=0.5)
    return None


def material_path():
    stem, ext = os.path.splitext(ARGS.out)
    return stem + "_material" + (ext or ".png")


setup()
