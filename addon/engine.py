"""The RayTree render engine: F12 and ``bpy.ops.render.render()`` with the scene's settings."""

from __future__ import annotations

import sys

import bpy

from . import jobs, viewport
from .core import core, parallel
from .props import label as algorithm_label
from .props import warm_up_workers
from .registration import classes_factory
from .rendering import (
    RenderFailed,
    blender_result,
    border_region,
    long_render_note,
    prepare,
    run_core,
    to_rgba_bottom_up,
    total_rays,
    total_seconds,
)

# The last F12 render, for the headless script and the panel: status is "ok", "error" or
# "cancelled"; on "ok" also the scene dict that was rendered, the core's result (the full
# frame's pixel grid), the render region (row0, row1, col0, col1) and what Blender's Render
# Result holds: "image" and "polygon_ids" (rows top-down; rendering.blender_result).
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
        settings = depsgraph.scene.raytree
        algorithm, mesh = settings.algorithm, settings.mesh
        if request is not None:
            algorithm, mesh = request.algorithm, request.mesh
        label = algorithm_label(algorithm, mesh)
        warnings = []
        try:
            data, core_scene = prepare(depsgraph, warnings)
            region = border_region(depsgraph.scene.render, data["camera"])
        except RenderFailed as exc:
            self._fail(str(exc))
            return
        for text in warnings:
            self.report({"WARNING"}, f"RayTree: {text}")
        search = "octree" if settings.octree_search else None
        scheduler = settings.scheduler.strip() or None
        workers = 1 if scheduler else settings.workers
        self._announce(core_scene, algorithm, mesh, workers, search)

        def progress(fraction, phase):
            self.update_progress(fraction)
            self.update_stats("", f"Algorithm {label} | {phase.replace('_', ' ')} {fraction:.0%}")

        try:
            result = run_core(
                core_scene,
                algorithm,
                mesh,
                progress,
                self.test_break,
                workers,
                region,
                search,
                scheduler,
            )
        except core.RenderCancelled:
            LAST["status"] = "cancelled"
            self.update_stats("", "RayTree: cancelled")
            return
        except (ValueError, MemoryError, core.ResourceError, core.WorkerError) as exc:
            self._fail(str(exc))
            return
        if not self._write_result(result, region):
            return
        # The render's own warnings, after the scene's (a Dask cluster's slow memory settings).
        for text in result.stats.get("warnings", [])[len(core_scene.warnings) :]:
            self.report({"WARNING"}, f"RayTree: {text}")
            warnings.append(text)
        rays, seconds = total_rays(result.stats), total_seconds(result.stats)
        self.update_stats("", f"Algorithm {label} | {rays:,} rays | {seconds:.2f} s")
        LAST.update(status="ok", scene=data, result=result, warnings=warnings, label=label)
        LAST.update(region=region, **blender_result(result, region, depsgraph.scene.render))

    def _announce(self, core_scene, algorithm, mesh, workers, search):
        """Before a brute-force render that will take long: how long, as an estimate, and what
        C or D would take, in Blender's report line and the render window's status."""
        note = LAST["estimate"] = long_render_note(core_scene, algorithm, mesh, workers, search)
        if note is not None:
            self.report({"WARNING"}, f"RayTree: {note}")
            self.update_stats("", f"RayTree: {note}")
            if bpy.app.background:  # a headless render (scripts/render_blend.py) says it first
                print(f"RayTree: {note}", file=sys.stderr, flush=True)

    def _write_result(self, result, region):
        """The region's pixels (the whole frame without one) into Blender's Render Result,
        which Blender sizes to the region (and, without "Crop to Render Region", places in
        the full frame itself)."""
        row0, row1, col0, col1 = region
        out = self.begin_result(0, 0, col1 - col0, row1 - row0)
        try:
            if (out.resolution_x, out.resolution_y) != (col1 - col0, row1 - row0):
                self._fail(
                    f"Blender's render result is {out.resolution_x} x {out.resolution_y}, the "
                    f"render region {col1 - col0} x {row1 - row0} pixels: nothing written"
                )
                return False
            # Blender's rows run bottom-up. foreach_set copies the buffer (Blender 5.0: 0.02 s
            # at 1920x1080, where assigning the array element by element takes 8 s). Blender
            # 3.4's wants one item per pixel and refuses the flat buffer (TypeError), but takes
            # the (pixels, 4) array as fast (0.05 s); assigning is the last resort.
            part = result.image[row0:row1, col0:col1]
            rgba = to_rgba_bottom_up(part).reshape(-1, 4)
            combined = out.layers[0].passes["Combined"]
            try:
                combined.rect.foreach_set(rgba.ravel())
            except TypeError:
                try:
                    combined.rect.foreach_set(rgba)
                except TypeError:
                    combined.rect = rgba
        finally:
            self.end_result(out)
        return True

    # ------------------------------------------------------------ Rendered viewport shading

    def view_update(self, context, depsgraph):
        self._viewport().scene_changed(context, depsgraph)

    def view_draw(self, context, depsgraph):
        viewport.draw(self, self._viewport(), context, depsgraph)

    def _viewport(self):
        state = getattr(self, "_view_state", None)
        if state is None:
            state = self._view_state = viewport.ViewportState()
        return state

    def __del__(self):
        # The viewport's job is cancelled with the engine Blender frees (shading changed, the
        # area closed); a Blender whose RenderEngine has a __del__ of its own gets it called.
        try:
            state = getattr(self, "_view_state", None)
        except ReferenceError:  # Blender freed the engine first (its Python object outlived it)
            return
        if state is not None:
            state.free()
        parent = getattr(super(), "__del__", None)
        if parent is not None:
            parent()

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


@bpy.app.handlers.persistent
def _warm_up_after_load(_dummy=None):
    """A file whose scene renders on workers: their processes start, in the background, as
    soon as it is open (props.warm_up_workers)."""
    scene = getattr(bpy.context, "scene", None)
    if scene is not None and scene.render.engine == "RAYTREE":
        warm_up_workers(scene.raytree)


def register():
    _register_classes()
    bpy.app.handlers.load_post.append(_warm_up_after_load)
    for name in COMPAT_PANELS:
        panel = getattr(bpy.types, name, None)
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if engines is not None and "RAYTREE" not in engines:
            engines.add("RAYTREE")
            _added_to.append(panel)


def unregister():
    viewport.stop_all()
    if _warm_up_after_load in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(_warm_up_after_load)
    parallel.stop_standby()  # no idle process outlives the add-on
    while _added_to:
        _added_to.pop().COMPAT_ENGINES.discard("RAYTREE")
    _unregister_classes()
