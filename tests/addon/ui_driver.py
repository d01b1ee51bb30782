"""Blender's real interface under Xvfb, driven as a user would, with real key presses.

    xvfb-run -a -s "-screen 0 1600x1000x24" blender --factory-startup \
        --python tests/addon/ui_driver.py -- OUT_DIR [--shots]

Esc is pressed with Blender's event simulation (``--enable-event-simulate``; XTest key events
did not reach Blender under Xvfb without a window manager), so what is tested is RayTree's
own Esc (its keymap item and modal handlers), not Blender's break flag, which simulated events
do not set. Steps, each from a timer so that the interface runs between them:

1. "Render A" pressed three times (the operator's invoke), Esc in the render window each time
   while it renders: every render must stop, with no crash, and the next one start;
2. "Compare Mesh Sizes" in the background: the timers keep firing (the interface is alive),
   a screenshot with its progress, then Esc: it must stop and join its thread;
3. "Compare with Cycles" the same way (Esc between two renders);
4. the confirm dialog with the estimate (a screenshot), closed with Esc.

Writes OUT_DIR/ui.json: what happened at each step (statuses and the seconds between Esc and
the end, measured, not asserted here) and, with --shots, OUT_DIR/*.png.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

ARGS = sys.argv[sys.argv.index("--") + 1 :]
OUT, SHOTS = ARGS[0], "--shots" in ARGS
REPORT = {"renders": [], "ticks": []}
RENDERS = 3  # button renders, each cancelled with Esc in the render window


class Keyboard:
    """Key presses as Blender's event simulation makes them (``--enable-event-simulate``)."""

    def esc(self, window):
        x, y = window.width // 2, window.height // 2  # window coordinates
        window.event_simulate(type="MOUSEMOVE", value="NOTHING", x=x, y=y)
        window.event_simulate(type="ESC", value="PRESS", x=x, y=y)
        window.event_simulate(type="ESC", value="RELEASE", x=x, y=y)


KEYS = Keyboard()


def fail(message):
    REPORT["error"] = message
    finish()


def finish():
    with open(os.path.join(OUT, "ui.json"), "w", encoding="utf-8") as fh:
        json.dump(REPORT, fh, indent=1)
    sys.stdout.flush()
    os._exit(0 if "error" not in REPORT else 1)


def guarded(fn):
    def run():
        try:
            return fn()
        except Exception as exc:  # quit with the step's name instead of hanging
            import traceback

            traceback.print_exc()
            fail(f"{fn.__name__}: {type(exc).__name__}: {exc}")
        return None

    return run


def later(fn, seconds):
    bpy.app.timers.register(guarded(fn), first_interval=seconds)


def main_window():
    return bpy.context.window_manager.windows[0]


def area(kind, window=None):
    window = window or main_window()
    return next(a for a in window.screen.areas if a.type == kind)


def call(op, *args, **kwargs):
    """An operator as pressed in Properties of the main window."""
    window = main_window()
    props = area("PROPERTIES")
    region = next(r for r in props.regions if r.type == "WINDOW")
    with bpy.context.temp_override(window=window, screen=window.screen, area=props, region=region):
        return op(*args, **kwargs)


def shot(name):
    if not SHOTS:
        return
    window = main_window()
    with bpy.context.temp_override(window=window, screen=window.screen, area=area("PROPERTIES")):
        bpy.ops.screen.screenshot(filepath=os.path.join(OUT, name))


def setup():
    import addon

    if os.environ.get("UI_SWITCH"):
        sys.setswitchinterval(float(os.environ["UI_SWITCH"]))
    if os.environ.get("UI_ONLY") == "compare":
        STATE["only_compare"] = True

    addon.register()
    bpy.ops.wm.open_mainfile(
        filepath=os.path.join(REPO, "blend_samples", "room_mirror.blend"), load_ui=False
    )
    later(arrange, 1.0)


def arrange():
    scene = main_window().scene
    scene.render.engine = "RAYTREE"
    scene.render.resolution_x, scene.render.resolution_y = 240, 180
    scene.render.resolution_percentage = 100
    scene.raytree.max_depth = 3
    scene.raytree.compare_dir = os.path.join(OUT, "report")
    area("PROPERTIES").spaces.active.context = "RENDER"
    later(start_mesh_compare if STATE.get("only_compare") else press_render, 0.5)


def press_render():
    from addon import engine

    engine.LAST.clear()
    started = call(bpy.ops.raytree.render, "INVOKE_DEFAULT", algorithm="A")
    assert started == {"RUNNING_MODAL"}, started
    STATE["t0"] = time.perf_counter()
    later(esc_render, 0.5)


STATE = {}


def esc_render():
    windows = list(bpy.context.window_manager.windows)
    target = windows[-1]  # the render window Blender opened (or the main one)
    STATE["esc"] = time.perf_counter()
    STATE["windows"] = len(windows)
    STATE["running_at_esc"] = bpy.app.is_job_running("RENDER")
    KEYS.esc(target)
    later(wait_render, 0.1)


def wait_render():
    from addon import engine

    if bpy.app.is_job_running("RENDER") or engine.LAST.get("status") is None:
        if time.perf_counter() - STATE["esc"] > 60:
            raise RuntimeError("the render did not stop within 60 s of Esc")
        return 0.05
    REPORT["renders"].append(
        {
            "status": engine.LAST.get("status"),
            "windows": STATE["windows"],
            "running_at_esc": STATE["running_at_esc"],
            "esc_to_end_s": round(time.perf_counter() - STATE["esc"], 3),
        }
    )
    later(press_render if len(REPORT["renders"]) < RENDERS else start_mesh_compare, 0.5)
    return None


def tick():
    """Runs every 0.1 s while a comparison works: that it runs is the interface being alive."""
    REPORT["ticks"].append(round(time.perf_counter(), 3))
    return 0.1 if STATE.get("ticking") else None


def start_mesh_compare():
    scene = main_window().scene
    scene.render.resolution_x, scene.render.resolution_y = 240, 180
    started = call(bpy.ops.raytree.compare_mesh_sizes, "EXEC_DEFAULT", background=True, sizes="2,3")
    assert started == {"RUNNING_MODAL"}, started
    STATE["ticking"] = True
    REPORT["ticks"] = []
    bpy.app.timers.register(tick, first_interval=0.1)
    later(shoot_mesh_compare, 1.5)


def shoot_mesh_compare():
    shot("compare_in_progress.png")
    STATE["esc"] = time.perf_counter()
    KEYS.esc(main_window())
    later(wait_mesh_compare, 0.1)


def wait_mesh_compare():
    # The operator ends on Esc, its thread joined.
    from addon import jobs

    alive = any(t.name == "RayTree job" for t in threading.enumerate())
    if jobs.ACTIVE or alive:
        if time.perf_counter() - STATE["esc"] > 60:
            raise RuntimeError("the comparison did not stop within 60 s of Esc")
        return 0.05
    REPORT["mesh_compare"] = {
        "finished": bool(main_window().scene.raytree.last_compare),  # else cancelled
        "esc_to_end_s": round(time.perf_counter() - STATE["esc"], 3),
        "ticks": len(REPORT["ticks"]),
        "max_tick_gap_s": max_gap(REPORT["ticks"]),
    }
    STATE["ticking"] = False
    later(start_cycles_compare, 0.5)
    return None


def max_gap(ticks):
    return round(max((b - a for a, b in zip(ticks, ticks[1:], strict=False)), default=0.0), 3)


def start_cycles_compare():
    scene = main_window().scene
    scene.render.resolution_x, scene.render.resolution_y = 120, 90
    started = call(
        bpy.ops.raytree.compare_cycles,
        "EXEC_DEFAULT",
        background=True,
        samples="1,4,16",
        reference_samples=64,
    )
    assert started == {"RUNNING_MODAL"}, started
    STATE["ticking"] = True
    REPORT["ticks"] = []
    bpy.app.timers.register(tick, first_interval=0.1)
    later(shoot_cycles_compare, 1.0)


def shoot_cycles_compare():
    shot("compare_cycles_in_progress.png")
    STATE["esc"] = time.perf_counter()
    KEYS.esc(main_window())
    STATE["engine"] = main_window().scene.render.engine
    later(wait_cycles_compare, 0.1)


def wait_cycles_compare():
    from addon import jobs

    scene = main_window().scene
    if jobs.ACTIVE:
        if time.perf_counter() - STATE["esc"] > 120:
            raise RuntimeError("the Cycles comparison did not stop within 120 s of Esc")
        return 0.05
    REPORT["cycles_compare"] = {
        "esc_to_end_s": round(time.perf_counter() - STATE["esc"], 3),
        "ticks": len(REPORT["ticks"]),
        "engine_after": scene.render.engine,
    }
    STATE["ticking"] = False
    later(open_dialog, 0.5)
    return None


def open_dialog():
    scene = main_window().scene
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    call(bpy.ops.raytree.compare_mesh_sizes, "INVOKE_DEFAULT")
    later(shoot_dialog, 1.0)


def shoot_dialog():
    shot("compare_estimate.png")
    KEYS.esc(main_window())
    later(finish, 0.5)


setup()
