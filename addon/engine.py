"""The RayTree render engine: F12 and ``bpy.ops.render.render()`` with the scene's settings."""

from __future__ import annotations

import bpy

from . import jobs
from .core import core
from .props import label as algorithm_label
from .registration import classes_factory
from .rendering import RenderFailed, prepare, run_core, to_rgba_bottom_up, total_rays, total_seconds

# The last F12 render, for the headless script and the panel: status is "ok", "error" or
# "cancelled"; on "ok" also the scene dict that was rendered and the core's result.
LAST = {"status": None}


class RayTreeRenderEngine(bpy.types.RenderEngine):
    bl_idname = "RAYTREE"
    bl_label = "RayTree"
    bl_use_preview = False
    # Blender's own shader nodes (Principled BSDF) stay available in the material editor.
    bl_use_shading_nodes_custom = False

    def render(self, depsgraph):
        # A panel button's render (addon/jobs.py): its algorithm, or only the export.
        request = jobs.take()
        if request is not None and request.export is not None:
            request.outcome["export"] = request.export(depsgraph)
            return
        LAST.clear()
        LAST["status"] = None
        scene = depsgraph.scene
        settings = scene.raytree
        algorithm, mesh = settings.algorithm, settings.mesh
        if request is not None:
            algorithm, mesh = request.algorithm, request.mesh
        label = algorithm_label(algorithm, mesh)
        warnings = []
        try:
            data, core_scene = prepare(depsgraph, warnings)
        except RenderFailed as exc:
            self._fail(str(exc))
            return
        for text in warnings:
            self.report({"WARNING"}, f"RayTree: {text}")

        def progress(fraction, phase):
            self.update_progress(fraction)
            self.update_stats("", f"RayTree {label} | {phase.replace('_', ' ')} {fraction:.0%}")

        try:
            result = run_core(
                core_scene, algorithm, mesh, progress, self.test_break, settings.workers
            )
        except core.RenderCancelled:
            LAST["status"] = "cancelled"
            self.update_stats("", "RayTree: cancelled")
            return
        except (
            ValueError,
            MemoryError,
            core.WorkerError,
        ) as exc:  # e.g. an algorithm this core does not have
            self._fail(str(exc))
            return

        width, height = data["camera"]["width"], data["camera"]["height"]
        out = self.begin_result(0, 0, width, height)
        try:
            # Assigning a (pixels, 4) array works in Blender 3.4 and 5.0 (foreach_set does not
            # in 3.4); Blender's rows run bottom-up.
            out.layers[0].passes["Combined"].rect = to_rgba_bottom_up(result.image).reshape(-1, 4)
        finally:
            self.end_result(out)
        rays, seconds = total_rays(result.stats), total_seconds(result.stats)
        self.update_stats("", f"RayTree {label} | {rays:,} rays | {seconds:.2f} s")
        LAST.update(status="ok", scene=data, result=result, warnings=warnings, label=label)

    def _fail(self, message):
        LAST.update(status="error", message=message)
        self.report({"ERROR"}, f"RayTree: {message}")
        self.update_stats("", f"RayTree: {message}")


# Blender's panels that make sense with RayTree (format, output, camera lens, lamp settings,
# the material's node surface): RayTree is added to their COMPAT_ENGINES on register and
# removed on unregister. Names missing in a Blender version are skipped.
COMPAT_PANELS = (
    "RENDER_PT_format",
    "RENDER_PT_frame_range",
    "RENDER_PT_output",
    "RENDER_PT_color_management",
    "DATA_PT_context_camera",
    "DATA_PT_lens",
    "DATA_PT_camera",
    "DATA_PT_camera_display",
    "DATA_PT_context_light",
    "DATA_PT_light",
    "DATA_PT_EEVEE_light",
    "DATA_PT_spot",
    "DATA_PT_area",
    "DATA_PT_context_mesh",
    "EEVEE_MATERIAL_PT_context_material",
    "EEVEE_MATERIAL_PT_surface",
    "OBJECT_PT_visibility",
)
_added_to = []
classes = (RayTreeRenderEngine,)
_register_classes, _unregister_classes = classes_factory(classes)


def register():
    _register_classes()
    for name in COMPAT_PANELS:
        panel = getattr(bpy.types, name, None)
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if engines is not None and "RAYTREE" not in engines:
            engines.add("RAYTREE")
            _added_to.append(panel)


def unregister():
    while _added_to:
        _added_to.pop().COMPAT_ENGINES.discard("RAYTREE")
    _unregister_classes()
