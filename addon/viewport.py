"""Rendered viewport shading: RayTree in the 3D viewport (RenderEngine.view_update/view_draw).

Progressive, which is what Algorithm B is for: B with a large mesh (n = 16) at once, then
n = 8 and 4, then A (B with n = 2 makes every pixel a corner, A's image, so A itself is the
last step), each drawn as soon as it is ready, while the view stays still. A changed scene
(view_update, and only when the exported scene differs) or a changed view (the view and
projection matrices or the region's size, seen in view_draw) cancels the running job through
the core's cancel callback and starts again from the coarse B.

Never blocking the interface: the core runs in a thread on the exported scene dict, plain
data; the thread never touches bpy. The main thread polls the jobs with a timer
(``bpy.app.timers``) and tags the 3D views for redraw when a new image is ready; view_draw
uploads it to a GPU texture and draws it with the scene's view transform
(``RenderEngine.bind_display_space_shader``).
"""

from __future__ import annotations

import threading

import bpy
import numpy as np

from .core import core
from .export import ExportError, export_scene
from .viewcam import view_camera, view_key

STAGES = (("B", 16), ("B", 8), ("B", 4), ("A", None))  # coarse to exact
REDRAW_SECONDS = 0.1  # how often the timer looks for a new image

_VIEWS: set = set()  # the live viewport states, for the timer and unregister


class ViewJob:
    """One progressive render of one view in a thread, from the scene dict alone."""

    def __init__(self, data, workers=1, stages=STAGES):
        self.data, self.workers, self.stages = data, int(workers), stages
        self.cancelled = threading.Event()
        self.lock = threading.Lock()
        self.image = None  # the latest image, (H, W, 3) linear, rows top-down
        self.label = ""  # its algorithm: "B n=16", ..., "A"
        self.version = 0  # counts the images made
        self.error = None
        self.finished = threading.Event()
        self.progress_after_cancel = 0  # chunks of work reported after the cancel
        self.thread = threading.Thread(target=self._run, name="RayTree viewport", daemon=True)
        self.thread.start()

    def _run(self):
        try:
            scene = core.load_scene(self.data)
            for algorithm, mesh in self.stages:
                kwargs = {"mesh": mesh} if mesh else {}
                result = core.render(
                    scene,
                    algorithm,
                    progress=self._progress,
                    cancel=self.cancelled.is_set,
                    workers=self.workers,
                    keep_workers=True,  # the next stage, or F12, takes them (standby workers)
                    **kwargs,
                )
                with self.lock:
                    self.image = result.image
                    self.label = f"{algorithm} n={mesh}" if mesh else algorithm
                    self.version += 1
        except core.RenderCancelled:
            pass
        except (core.SceneError, ValueError, MemoryError, core.WorkerError) as exc:
            self.error = str(exc)
        finally:
            self.finished.set()

    def _progress(self, fraction, phase):
        if self.cancelled.is_set():
            self.progress_after_cancel += 1

    def cancel(self):
        self.cancelled.set()

    @property
    def done(self):
        return self.finished.is_set() and self.version == len(self.stages)


class ViewportState:
    """What one viewport engine keeps: the exported scene, its view, the job, the texture."""

    def __init__(self):
        self.data = None  # the exported scene (camera: the view's)
        self.key = None  # the view it was rendered for
        self.job = None
        self.error = None
        self.texture = None
        self.drawn = -1  # the job's image version in the texture
        _VIEWS.add(self)

    def scene_changed(self, context, depsgraph):
        """view_update: export again; restart only if the scene dict changed."""
        warnings = []
        try:
            camera = _camera_of(context)
            data = export_scene(depsgraph, warnings, camera=camera)
        except (ExportError, ValueError) as exc:
            self._stop(str(exc))
            return
        if data != self.data:
            self.data = data
            self.key = _key_of(context)
            self._restart(depsgraph.scene.raytree.workers)

    def view_changed(self, context):
        """view_draw: a new view (matrices or size) restarts the job with the same scene."""
        key = _key_of(context)
        if key == self.key or self.data is None:
            return
        try:
            camera = _camera_of(context)
        except ValueError as exc:
            self._stop(str(exc))
            self.key = key
            return
        self.data = dict(self.data, camera=camera)
        self.key = key
        self._restart(context.scene.raytree.workers)

    def _restart(self, workers):
        if self.job is not None:
            self.job.cancel()
        self.error = None
        self.job = ViewJob(self.data, workers)
        self.drawn = -1
        _start_timer()

    def _stop(self, message):
        if self.job is not None:
            self.job.cancel()
        self.job, self.error, self.texture = None, message, None

    def needs_redraw(self):
        return self.job is not None and self.job.version != self.drawn

    def active(self):
        return self.job is not None and not self.job.finished.is_set()

    def free(self):
        if self.job is not None:
            self.job.cancel()
        self.texture = None
        _VIEWS.discard(self)

    def status(self):
        """The line the viewport shows (RenderEngine.update_stats)."""
        if self.error:
            return f"RayTree: {self.error}"
        job = self.job
        if job is None or job.version == 0:
            return "RayTree: rendering B n=16"
        if job.error:
            return f"RayTree: {job.error}"
        if job.done:
            return f"RayTree: Algorithm {job.label}"
        return f"RayTree: Algorithm {job.label}, refining"

    def texture_now(self):
        """The GPU texture of the job's latest image (made again when a newer one is ready)."""
        import gpu

        job = self.job
        if job is None:
            return None
        with job.lock:
            image, version = job.image, job.version
        if image is None:
            return None
        if version != self.drawn or self.texture is None:
            h, w = image.shape[:2]
            rgba = np.ones((h, w, 4), dtype=np.float32)
            rgba[:, :, :3] = image[::-1]  # a texture's rows run bottom-up
            buffer = gpu.types.Buffer("FLOAT", w * h * 4, rgba.ravel())
            self.texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=buffer)
            self.drawn = version
        return self.texture


def _matrices(context):
    rv3d, region = context.region_data, context.region
    view = [list(row) for row in rv3d.view_matrix]
    window = [list(row) for row in rv3d.window_matrix]
    return view, window, region.width, region.height


def _camera_of(context):
    return view_camera(*_matrices(context))


def _key_of(context):
    return view_key(*_matrices(context))


def draw(engine, state, context, depsgraph):
    """view_draw: the latest image over the whole region, through the scene's view transform."""
    from gpu_extras.presets import draw_texture_2d

    state.view_changed(context)
    engine.update_stats("", state.status())
    texture = state.texture_now()
    if texture is None:
        return
    region = context.region
    engine.bind_display_space_shader(depsgraph.scene)
    try:
        draw_texture_2d(texture, (0, 0), region.width, region.height)
    finally:
        engine.unbind_display_space_shader()


def _tag_redraw():
    for window in bpy.context.window_manager.windows:
        for area in window.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()


def _tick():
    """The timer: redraws the 3D views when a job has a new image; stops when all are done."""
    if any(v.needs_redraw() for v in list(_VIEWS)):
        _tag_redraw()
    if any(v.active() or v.needs_redraw() for v in list(_VIEWS)):
        return REDRAW_SECONDS
    return None


def _start_timer():
    if not bpy.app.timers.is_registered(_tick):
        bpy.app.timers.register(_tick, first_interval=REDRAW_SECONDS)


def stop_all():
    """Unregister: every job cancelled, the timer gone."""
    for view in list(_VIEWS):
        view.free()
    if bpy.app.timers.is_registered(_tick):
        bpy.app.timers.unregister(_tick)
