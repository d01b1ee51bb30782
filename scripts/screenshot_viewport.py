"""Screenshots of the 3D viewport in Rendered shading with RayTree, coarse and refined.

    xvfb-run -a -s "-screen 0 1600x1000x24" blender --factory-startup \
        --python scripts/screenshot_viewport.py -- [--blend blend_samples/room_mirror.blend] \
        [--out docs/img/viewport] [--workers 1]

Opens the sample, selects RayTree, switches the largest 3D view to Rendered shading, looking
through the scene camera, and saves OUT_coarse.png as soon as the first image (B n=16) is
drawn and OUT_refined.png once A's is; then moves an object and checks that the render starts
again from the coarse image. It prints what it measured: the seconds to each image, and the
longest gap between two runs of a 20 ms timer on the interface's thread while the viewport
rendered (how long the interface was unresponsive). Exit status 1, and a line naming the step,
on an error.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import bpy

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)


def parse():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="screenshot_viewport")
    p.add_argument("--blend", default=os.path.join(REPO, "blend_samples", "room_mirror.blend"))
    p.add_argument("--out", default=os.path.join(REPO, "docs", "img", "viewport"))
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--timeout", type=float, default=240.0)
    p.add_argument("--view-transform", help="e.g. Standard: the scene's otherwise")
    return p.parse_args(argv)


ARGS = parse()
T = {"start": None, "ticks": [], "images": []}


def say(text):
    print(f"screenshot_viewport: {text}", file=sys.stderr)
    sys.stderr.flush()


def step(fn):
    def run():
        try:
            return fn()
        except Exception as exc:
            say(f"error in {fn.__name__}: {type(exc).__name__}: {exc}")
            os._exit(1)

    return run


def view3d():
    window = bpy.context.window_manager.windows[0]
    return max((a for a in window.screen.areas if a.type == "VIEW_3D"), key=lambda a: a.width)


def state():
    from addon import viewport

    views = [v for v in viewport._VIEWS if v.job is not None]
    return views[0] if views else None


def timed(owner, name):
    """Wraps owner.name to record how long each call takes on the interface's thread."""
    fn = getattr(owner, name)

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            T.setdefault(name, []).append((t0, time.perf_counter() - t0))

    setattr(owner, name, wrapper)


def setup():
    import addon
    from addon import viewport

    timed(viewport, "draw")
    timed(viewport.ViewportState, "scene_changed")
    timed(viewport, "ViewJob")
    addon.register()
    bpy.ops.wm.open_mainfile(filepath=ARGS.blend, load_ui=False)
    bpy.app.timers.register(step(arrange), first_interval=1.0)


def arrange():
    scene = bpy.context.window_manager.windows[0].scene
    scene.render.engine = "RAYTREE"
    scene.raytree.workers = ARGS.workers
    if ARGS.view_transform:
        scene.view_settings.view_transform = ARGS.view_transform
    area = view3d()
    space = area.spaces.active
    space.region_3d.view_perspective = "CAMERA"
    space.shading.type = "RENDERED"
    area.tag_redraw()
    T["start"] = time.perf_counter()
    bpy.app.timers.register(heartbeat, first_interval=0.02)
    bpy.app.timers.register(step(wait_coarse), first_interval=0.05)
    return None


def heartbeat():
    """A 20 ms timer on the interface's thread: the gaps between its runs are the stalls."""
    T["ticks"].append(time.perf_counter())
    return 0.02 if T.get("running", True) else None


def shot(name):
    path = os.path.abspath(f"{ARGS.out}_{name}.png")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    window = bpy.context.window_manager.windows[0]
    area = view3d()
    t0 = time.perf_counter()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area):
        bpy.ops.screen.screenshot(filepath=path)
    T.setdefault("shots", []).append((t0, time.perf_counter()))
    say(f"wrote {path}")


def waited():
    if time.perf_counter() - T["start"] > ARGS.timeout:
        raise RuntimeError(f"no image within {ARGS.timeout:.0f} s: {state() and state().status()}")


def wait_coarse():
    s = state()
    if s is None or s.drawn < 1:
        waited()
        return 0.05
    T["images"].append((s.job.label, time.perf_counter() - T["start"]))
    say(f"first image {s.job.label} drawn after {T['images'][-1][1]:.2f} s: {s.status()}")
    shot("coarse")
    bpy.app.timers.register(step(wait_refined), first_interval=0.05)
    return None


def wait_refined():
    s = state()
    if s.job.version > len(T["images"]):
        T["images"].append((s.job.label, time.perf_counter() - T["start"]))
        say(f"image {s.job.label} ready after {T['images'][-1][1]:.2f} s")
    if not (s.job.done and s.drawn == s.job.version):
        waited()
        return 0.05
    # (the screenshots themselves stall the interface: their gaps are left out)
    shots = T.get("shots", [])
    gaps = [
        b - a if not any(a <= s1 and b >= s0 for s0, s1 in shots) else 0.0
        for a, b in zip(T["ticks"], T["ticks"][1:], strict=False)
    ]
    say(f"longest gap of the 20 ms interface timer while rendering: {max(gaps) * 1000:.0f} ms")
    for name in ("draw", "scene_changed", "ViewJob"):
        calls = T.get(name, [])
        longest = max((d for _, d in calls), default=0.0)
        say(f"{name}: {len(calls)} calls, the longest {longest * 1000:.0f} ms")
    worst = max(range(len(gaps)), key=gaps.__getitem__)
    say(f"the longest gap began {T['ticks'][worst] - T['start']:.2f} s after the start")
    for name in ("draw", "scene_changed", "ViewJob"):
        for t0, d in T.get(name, []):
            if d > 0.1:
                say(f"  {name} at {t0 - T['start']:.2f} s took {d * 1000:.0f} ms")
    say(f"status line: {s.status()}")
    shot("refined")
    bpy.app.timers.register(step(redraw_only), first_interval=0.1)
    return None


def redraw_only():
    """Two seconds of redraws with nothing rendering: the gaps that drawing alone makes."""
    T.setdefault("redraw_start", time.perf_counter())
    view3d().tag_redraw()
    if time.perf_counter() - T["redraw_start"] < 2.0:
        return 0.05
    ticks = [t for t in T["ticks"] if t >= T["redraw_start"]]
    stamps = [T["redraw_start"], *ticks, time.perf_counter()]
    gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
    say(f"longest gap of the 20 ms timer while only redrawing: {max(gaps) * 1000:.0f} ms")
    T["running"] = False
    # For the colour check: the bare image, without overlays or the camera's passepartout.
    view3d().spaces.active.overlay.show_overlays = False
    bpy.context.window_manager.windows[0].scene.camera.data.show_passepartout = False
    view3d().tag_redraw()
    bpy.app.timers.register(step(check_colours), first_interval=0.5)
    return None


def check_colours():
    shot("bare")
    colour_check(state())
    view3d().spaces.active.overlay.show_overlays = True
    bpy.app.timers.register(step(change_scene), first_interval=0.3)
    return None


def srgb(linear):
    import numpy as np

    c = np.clip(linear, 0, 1)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def colour_check(s):
    """What was drawn against the job's linear image: the screenshot's pixels, and the
    linear values through the plain sRGB curve (the "Standard" view transform)."""
    import numpy as np

    window = bpy.context.window_manager.windows[0]
    region = next(r for r in view3d().regions if r.type == "WINDOW")
    path = os.path.abspath(f"{ARGS.out}_bare.png")
    img = bpy.data.images.load(path)
    w, h = img.size
    px = np.array(img.pixels[:], dtype=np.float32).reshape(h, w, -1)  # rows bottom-up
    bpy.data.images.remove(img)
    os.remove(path)
    image = s.job.image
    rh, rw = image.shape[:2]
    rng = np.random.default_rng(1)
    rows, cols = rng.integers(0, rh, 400), rng.integers(0, rw, 400)
    shown = px[region.y + (rh - 1 - rows), region.x + cols, :3]
    lin = image[rows, cols]
    view = window.scene.view_settings.view_transform
    flat = np.median(np.abs(shown - srgb(lin)))
    raw = np.median(np.abs(shown - np.clip(lin, 0, 1)))
    say(f"view transform {view}: median |shown - sRGB(linear)| {flat:.3f}")
    say(f"median |shown - linear| {raw:.3f}")


def change_scene():
    s = state()
    T["old_job"] = s.job
    obj = next(
        o for o in bpy.context.window_manager.windows[0].view_layer.objects if o.type == "MESH"
    )
    obj.location.z += 0.3
    bpy.app.timers.register(step(check_restart), first_interval=0.5)
    return None


def check_restart():
    s = state()
    if s.job is T["old_job"]:
        waited()
        return 0.1
    say(f"moving an object restarted the render: new job at image {s.job.version}")
    bpy.app.timers.register(quit_blender, first_interval=0.2)
    return None


def quit_blender():
    bpy.ops.wm.quit_blender()
    return None


setup()
