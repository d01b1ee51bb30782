"""RayTree's operators: render into an image, cancel it, export the scene JSON.

"Compare mesh sizes" is in mesh_compare.py; "Compare with Cycles" (``raytree.compare_cycles``)
in cycles_compare.py.
"""

from __future__ import annotations

import json

import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from . import engine, jobs
from .core import core, imageio
from .export import ExportError, export_scene
from .export.images import with_files
from .props import ALGORITHMS, DEFAULT_ALGORITHM, image_name
from .registration import classes_factory
from .rendering import CANCEL, RenderFailed, total_rays, total_seconds, write_own_image


def scene_json_text(data):
    """The scene as JSON: one line per vertex/face/vector, so files stay readable and diffable."""

    def dump(value, indent):
        pad, inner = "  " * indent, "  " * (indent + 1)
        if isinstance(value, dict):
            items = [f"{inner}{json.dumps(k)}: {dump(v, indent + 1)}" for k, v in value.items()]
            return "{\n" + ",\n".join(items) + "\n" + pad + "}" if items else "{}"
        if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
            items = [inner + dump(v, indent + 1) for v in value]
            return "[\n" + ",\n".join(items) + "\n" + pad + "]"
        return json.dumps(value, allow_nan=False)

    return dump(data, 0) + "\n"


def write_text_atomic(path, text):
    """Write to a temporary file beside ``path`` and rename (the core's writer): never a
    half-written file."""
    imageio.write_text(path, text)


def _store_last(context, name, stats):
    settings = context.scene.raytree
    rays, seconds = total_rays(stats), total_seconds(stats)
    settings.last_image = name
    settings.last_rays = rays
    settings.last_seconds = seconds
    settings.last_summary = f"{name}: {rays:,} rays, {seconds:.2f} s"


class EngineSwitch:
    """The scene's render engine set to RayTree for one render and put back afterwards (a
    script may call the buttons' operators with another engine chosen)."""

    def __init__(self, scene):
        self.render, self.old = scene.render, scene.render.engine

    def __enter__(self):
        self.render.engine = "RAYTREE"
        return self

    def __exit__(self, *exc):
        if self.render.engine != self.old:
            self.render.engine = self.old
        return False


def render_blocking(context, req):
    """``bpy.ops.render.render()`` (blocking) through the RayTree engine with ``req``: the
    render depsgraph, as F12. Returns the engine's record of the render (engine.LAST)."""
    engine.LAST.clear()
    with EngineSwitch(context.scene):
        jobs.request(req)
        try:
            bpy.ops.render.render()
        except RuntimeError as exc:  # the engine's own error report, raised by bpy.ops
            engine.LAST.setdefault("status", "error")
            engine.LAST.setdefault("message", str(exc).strip().splitlines()[-1])
        finally:
            jobs.drop(req)
    return dict(engine.LAST)


def export_for_render(context, shadings=(None,)):
    """The scene contract as F12 would render it (the render depsgraph, through the engine with
    an export-only request): one dict per shading, and the warnings. RenderFailed on errors."""

    def export(depsgraph):
        warnings, out = [], []
        try:
            for shading in shadings:
                out.append(export_scene(depsgraph, warnings, shading=shading))
        except ExportError as exc:
            return {"error": str(exc)}
        return {"scenes": out, "warnings": warnings}

    req = jobs.EngineRequest(export=export)
    render_blocking(context, req)
    got = req.outcome.get("export")
    if got is None:
        raise RenderFailed("the RayTree engine did not run (is another render in progress?)")
    if "error" in got:
        raise RenderFailed(got["error"])
    return got["scenes"], got["warnings"]


def _outcome(op, context, last):
    """Report the engine's render and keep its image: the operator's return value."""
    status = last.get("status")
    if status == "cancelled":
        op.report({"WARNING"}, "RayTree render cancelled")
        return {"CANCELLED"}
    if status != "ok":
        op.report({"ERROR"}, f"RayTree: {last.get('message', 'the render did not run')}")
        return {"CANCELLED"}
    name = image_name(op.algorithm, op.mesh)
    img = write_own_image(name, last["result"].image)
    _store_last(context, img.name, last["result"].stats)
    op.report({"INFO"}, context.scene.raytree.last_summary)
    return {"FINISHED"}


class RAYTREE_OT_render(bpy.types.Operator):
    """Render the scene with RayTree's algorithm into Render Result (as F12, Esc cancels) and
    into the image "RayTree A" / "RayTree B n=4" """

    bl_idname = "raytree.render"
    bl_label = "Render with RayTree"
    bl_options = {"REGISTER"}

    algorithm: EnumProperty(name="Algorithm", items=ALGORITHMS, default=DEFAULT_ALGORITHM)
    mesh: IntProperty(name="Mesh Size", default=4, min=2, max=64)

    _timer = None
    _req = None

    def execute(self, context):
        # Blocking: scripts, background mode and the Python console.
        return _outcome(self, context, render_blocking(context, self._request()))

    def _request(self):
        return jobs.EngineRequest(algorithm=self.algorithm, mesh=self.mesh)

    def invoke(self, context, event):
        # From a button: Blender's own render job (bpy.ops.render.render INVOKE), so the
        # render window shows it, Esc there or in the main window stops it, and the interface
        # stays alive; this operator only waits for the job and keeps the image.
        if context.window is None or context.scene.render.engine != "RAYTREE":
            return self.execute(context)
        engine.LAST.clear()
        self._req = jobs.request(self._request())
        started = bpy.ops.render.render("INVOKE_DEFAULT")
        if "RUNNING_MODAL" not in started:
            jobs.drop(self._req)
            return _outcome(self, context, dict(engine.LAST))
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        self._seen_running = False
        wm.modal_handler_add(self)
        jobs.ACTIVE.add("raytree.render")  # raytree.cancel's poll: Esc in any window
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        # Every event passes through: Esc belongs to Blender's render job (and raytree.cancel).
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        running = bpy.app.is_job_running("RENDER")
        self._seen_running = self._seen_running or running
        # Done once the engine has said how it ended (engine.LAST), or the job ran and is gone;
        # the job may start a moment after invoke, so "not running" alone is not the end.
        ended = engine.LAST.get("status") is not None or self._seen_running
        if running or not ended:
            return {"PASS_THROUGH"}
        self.cancel(context)
        result = _outcome(self, context, dict(engine.LAST))
        for area in context.screen.areas:
            area.tag_redraw()
        return result

    def cancel(self, context):
        jobs.drop(getattr(self, "_req", None))
        jobs.ACTIVE.discard("raytree.render")
        CANCEL.clear()  # an Esc that came after the render's end must not stop the next one
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            self._timer = None


class RAYTREE_OT_cancel(bpy.types.Operator):
    """Cancel the RayTree render or comparison in progress (Esc, in any window)"""

    bl_idname = "raytree.cancel"
    bl_label = "Cancel RayTree Render"

    @classmethod
    def poll(cls, context):
        # Only while RayTree works, so that Esc keeps its usual meaning otherwise (closing the
        # render window, leaving full screen): the keymap item then passes the key on.
        rendering_now = bpy.app.is_job_running("RENDER") and context.scene is not None
        ours = rendering_now and context.scene.render.engine == "RAYTREE"
        return ours or bool(jobs.ACTIVE)

    def execute(self, context):
        CANCEL.set()  # polled by the core between chunks (rendering.run_core)
        jobs.STOP.set()  # polled by the comparisons' modal steps
        return {"FINISHED"}


class RAYTREE_OT_export_scene(bpy.types.Operator, ExportHelper):
    """Write the scene as RayTree scene JSON (render it without Blender: python -m raytree_core)"""

    bl_idname = "raytree.export_scene"
    bl_label = "Export RayTree Scene"
    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json", options={"HIDDEN"})

    def execute(self, context):
        path = bpy.path.abspath(self.filepath)
        warnings = []
        try:
            data = export_scene(context.evaluated_depsgraph_get(), warnings)
            core.load_scene(data)  # never write a file the core would refuse
            data = with_files(data, path, imageio.write_array)  # texture images beside it
            write_text_atomic(path, scene_json_text(data))
        except (ExportError, core.SceneError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except OSError as exc:
            self.report({"ERROR"}, f"cannot write '{path}': {exc.strerror or exc}")
            return {"CANCELLED"}
        for text in warnings:
            self.report({"WARNING"}, text)
        faces = sum(len(m["faces"]) for m in data["meshes"])
        self.report({"INFO"}, f"RayTree: wrote {path} ({faces} faces, {len(data['lights'])} lamps)")
        return {"FINISHED"}


classes = (
    RAYTREE_OT_render,
    RAYTREE_OT_cancel,
    RAYTREE_OT_export_scene,
)
_register_classes, _unregister_classes = classes_factory(classes)
# Esc -> raytree.cancel in the editors a render is watched from: the render window (an Image
# Editor), Properties (the buttons) and any window (Blender's "Window" keymap). Blender's own
# Esc (its render job's break flag) reaches only F12's job; this reaches RayTree's wherever
# the pointer is. Added to the add-on keyconfig, which Blender puts before its defaults.
KEYMAPS = (("Window", "EMPTY", "WINDOW"), ("Image", "IMAGE_EDITOR", "WINDOW"))
_keymap_items = []


def register():
    _register_classes()
    kc = bpy.context.window_manager.keyconfigs.addon
    if kc is None:  # background mode: no keyboard
        return
    for name, space, region in KEYMAPS:
        km = kc.keymaps.new(name=name, space_type=space, region_type=region)
        _keymap_items.append((km, km.keymap_items.new("raytree.cancel", "ESC", "PRESS")))


def unregister():
    while _keymap_items:
        km, kmi = _keymap_items.pop()
        try:
            km.keymap_items.remove(kmi)
        except (ReferenceError, RuntimeError):
            pass  # Blender freed the add-on keyconfig first (at exit)
    _unregister_classes()
