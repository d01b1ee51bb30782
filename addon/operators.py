"""RayTree's operators: render into an image, cancel it, export the scene JSON.

"Compare mesh sizes" is in mesh_compare.py; "Compare with Cycles" (``raytree.compare_cycles``)
in cycles_compare.py.
"""

from __future__ import annotations

import json
import threading

import bpy
from bpy.props import EnumProperty, IntProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from .core import core, imageio
from .export import ExportError, export_scene
from .props import ALGORITHMS, DEFAULT_ALGORITHM, image_name
from .rendering import (
    CANCEL,
    RenderFailed,
    prepare,
    run_core,
    total_rays,
    total_seconds,
    write_own_image,
)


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


class RAYTREE_OT_render(bpy.types.Operator):
    """Render the scene with RayTree into the image "RayTree A" / "RayTree B n=4" (Esc cancels)"""

    bl_idname = "raytree.render"
    bl_label = "Render with RayTree"
    bl_options = {"REGISTER"}

    algorithm: EnumProperty(name="Algorithm", items=ALGORITHMS, default=DEFAULT_ALGORITHM)
    mesh: IntProperty(name="Mesh Size", default=4, min=2, max=64)

    _thread = None
    _timer = None

    def _prepare(self, context):
        warnings = []
        data, scene = prepare(context.evaluated_depsgraph_get(), warnings)
        for text in warnings:
            self.report({"WARNING"}, text)
        return data, scene

    def _finish(self, context, result):
        name = image_name(self.algorithm, self.mesh)
        img = write_own_image(name, result.image)
        _store_last(context, img.name, result.stats)
        self.report({"INFO"}, context.scene.raytree.last_summary)

    def execute(self, context):
        # Blocking: scripts, background mode and the Python console.
        try:
            _, scene = self._prepare(context)
            wm = context.window_manager
            wm.progress_begin(0.0, 1.0)
            try:
                result = run_core(
                    scene,
                    self.algorithm,
                    self.mesh,
                    lambda f, _p: wm.progress_update(f),
                    workers=context.scene.raytree.workers,
                )
            finally:
                wm.progress_end()
        except RenderFailed as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except core.RenderCancelled:
            self.report({"WARNING"}, "RayTree render cancelled")
            return {"CANCELLED"}
        except (ValueError, core.WorkerError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self._finish(context, result)
        return {"FINISHED"}

    def invoke(self, context, event):
        # From a button: the core runs in a thread (it only sees the exported dict, never bpy)
        # so that the interface stays alive and Esc cancels between chunks.
        try:
            _, scene = self._prepare(context)
        except RenderFailed as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        workers = context.scene.raytree.workers  # read here: the thread must not touch bpy
        self._cancel = threading.Event()
        self._outcome = {}
        self._progress = [0.0, ""]

        def work():
            try:
                self._outcome["result"] = run_core(
                    scene,
                    self.algorithm,
                    self.mesh,
                    lambda f, p: self._progress.__setitem__(slice(0, 2), [f, p]),
                    self._cancel.is_set,
                    workers,
                )
            except BaseException as exc:  # handed to the main thread, reported there
                self._outcome["error"] = exc

        self._thread = threading.Thread(target=work, daemon=True)
        self._thread.start()
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0.0, 1.0)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._cancel.set()
        if event.type != "TIMER":
            return {"PASS_THROUGH"} if event.type != "ESC" else {"RUNNING_MODAL"}
        wm = context.window_manager
        wm.progress_update(self._progress[0])
        context.workspace.status_text_set(
            f"RayTree {image_name(self.algorithm, self.mesh)}: {self._progress[1]} "
            f"{self._progress[0]:.0%} (Esc to cancel)"
        )
        if self._thread.is_alive():
            return {"RUNNING_MODAL"}
        wm.event_timer_remove(self._timer)
        wm.progress_end()
        context.workspace.status_text_set(None)
        error = self._outcome.get("error")
        if isinstance(error, core.RenderCancelled):
            self.report({"WARNING"}, "RayTree render cancelled")
            return {"CANCELLED"}
        if error is not None:
            self.report({"ERROR"}, f"RayTree: {error}")
            return {"CANCELLED"}
        self._finish(context, self._outcome["result"])
        for area in context.screen.areas:
            area.tag_redraw()
        return {"FINISHED"}


class RAYTREE_OT_cancel(bpy.types.Operator):
    """Cancel the RayTree render in progress"""

    bl_idname = "raytree.cancel"
    bl_label = "Cancel RayTree Render"

    def execute(self, context):
        CANCEL.set()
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
register, unregister = bpy.utils.register_classes_factory(classes)
