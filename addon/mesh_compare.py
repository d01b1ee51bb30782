"""The "Compare mesh sizes" button: A, then B and B-adaptive for n = 2..8, error against time.

The work is the core's (``raytree_core.analysis.compare.compare_mesh_sizes``, the function behind
scripts/compare_mesh_sizes.py), so the report files are the ones that script writes: results.json,
report.md, a difference heat map per render and, when matplotlib is importable in Blender's
Python, error_vs_time.png. The add-on adds an image per render in bpy.data.images ("RayTree A",
"RayTree B n=2", ...) and a line per render in the panel.
"""

from __future__ import annotations

import json
import time

import bpy
from bpy.props import BoolProperty, StringProperty

from . import jobs
from . import report_folder as folders
from .core import compare, core, limits
from .mesh_plot import plot_function
from .operators import export_for_render
from .props import image_name, label, needs_mesh
from .registration import classes_factory
from .rendering import RenderFailed, write_own_image

TRIAL_PIXELS = 64 * 48  # the estimate's trial image
TRIAL_BUDGET_S = 1.0  # at most this long for the trial (the confirm dialog waits for it)


def parse_sizes(text):
    """ "2,3,4" -> [2, 3, 4]; a clear ValueError for anything else."""
    try:
        sizes = [int(s) for s in text.replace(" ", "").split(",") if s]
    except ValueError:
        raise ValueError(
            f"sizes: expected whole numbers separated by commas, got '{text}'"
        ) from None
    if not sizes or min(sizes) < 2:
        raise ValueError(f"sizes: each mesh size must be 2 or more, got '{text}'")
    return sizes


def report_folder(setting):
    """The folder the report goes into, made and marked (addon/report_folder.py's rule)."""
    return folders.report_folder(setting, bpy.data.filepath)


def configs(sizes):
    """The comparison's renders in its order: A, then B and B-adaptive for each n."""
    return [("A", 1)] + [("B", n) for n in sizes] + [("B-adaptive", n) for n in sizes]


def _shrunk(data, pixels=TRIAL_PIXELS):
    """A copy of the scene dict whose image has about ``pixels`` pixels, same aspect; and the
    factor between the two pixel counts."""
    cam = data["camera"]
    w, h = int(cam["width"]), int(cam["height"])
    k = min(1.0, (pixels / (w * h)) ** 0.5)
    small = dict(data, camera=dict(cam, width=max(8, round(w * k)), height=max(8, round(h * k))))
    sw, sh = small["camera"]["width"], small["camera"]["height"]
    return small, (w * h) / (sw * sh)


def estimate(data, sizes, budget=TRIAL_BUDGET_S, renders=None, search=None):
    """What the comparison will cost, from a trial: the same renders on a copy of the scene
    about 64 x 48 pixels large, as many as fit in ``budget`` seconds (the rest priced as A, the
    dearest), scaled by the pixel count (a render's cost grows with its rays, one or more per
    pixel). ``renders``: (algorithm, n) pairs, the comparison's by default; ``search``, the
    comparison's (limits.comparison_search). Returns (seconds, one line saying how it was
    estimated)."""
    renders = configs(sizes) if renders is None else renders
    small, factor = _shrunk(data)
    scene = core.load_scene(small)
    times, t_start = {}, time.perf_counter()
    for alg, n in renders:
        if time.perf_counter() - t_start > budget and times:
            break
        t0 = time.perf_counter()
        core.render(scene, alg, mesh=max(n, 2), search=search)
        times[alg, n] = time.perf_counter() - t0
    todo = len(renders) - len(times)
    seconds = (sum(times.values()) + todo * times["A", 1]) * factor
    cam = small["camera"]
    how = (
        f"from a trial of {len(times)} of the {len(times) + todo} renders at "
        f"{cam['width']} x {cam['height']} px, scaled by the pixel count"
    )
    return seconds, how


def summary_lines(results):
    """One short line per render for the panel: time, error against A, speed-up."""
    lines = []
    for r in results["records"]:
        name = label(r["algorithm"], r["mesh"])
        if needs_mesh(r["algorithm"]):
            lines.append(
                f"{name}: {r['seconds']:.2f} s (x{r['speedup']:.1f}), "
                f"RMSE {r['errors']['rmse']:.2e}"
            )
        else:
            lines.append(f"{name}: {r['seconds']:.2f} s, {r['rays']['total']:,} rays")
    return lines


def comparison_work(scene, sizes, folder, done, search=None):
    """The comparison as a job's work (addon/jobs.py): plain data in, plain data out; each
    render's image is appended to ``done`` for the main thread to put into Blender."""

    def work(progress, cancelled):
        return compare.compare_mesh_sizes(
            scene,
            sizes=sizes,
            out_dir=folder,
            plot=plot_function(),
            progress=progress,
            on_result=lambda alg, n, result: done.append((alg, n, result.image)),
            cancel=cancelled,
            search=search,
        )

    return work


class BackgroundComparison:
    """What the two comparison operators share: the confirm dialog with the estimate, and the
    window manager's progress and status text while they run (the class sets DIALOG_NOTE,
    DIALOG_PROPS and has the hidden properties background and estimate_text)."""

    DIALOG_NOTE = ""
    DIALOG_PROPS = ()
    _timer = None

    def confirm(self, context, text, width):
        """The confirm dialog (OK calls execute, which then runs in the background)."""
        self.estimate_text = text
        self.background = context.window is not None
        return context.window_manager.invoke_props_dialog(self, width=width)

    def draw(self, context):
        col = self.layout.column(align=True)
        for line in self.estimate_text.split("|"):
            col.label(text=line)
        col.label(text=self.DIALOG_NOTE)
        for name in self.DIALOG_PROPS:
            self.layout.prop(self, name)

    def start_ui(self, context):
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        self._timer = wm.event_timer_add(0.2, window=context.window)
        wm.modal_handler_add(self)
        jobs.STOP.clear()
        jobs.ACTIVE.add(self.bl_idname)

    def _stop_ui(self, context):
        jobs.ACTIVE.discard(self.bl_idname)
        if self._timer is not None:
            context.window_manager.event_timer_remove(self._timer)
            context.window_manager.progress_end()
            context.workspace.status_text_set(None)
            self._timer = None


class RAYTREE_OT_compare_mesh_sizes(BackgroundComparison, bpy.types.Operator):
    """Render A, and B and B-adaptive for n = 2 to 8: error against time, an image per n, and
    the report files (results.json, report.md, heat maps) in the report folder. From the panel
    it says first what it will cost, then runs in the background (Esc cancels)"""

    bl_idname = "raytree.compare_mesh_sizes"
    bl_label = "Compare Mesh Sizes"

    sizes: StringProperty(name="Sizes", default="2,3,4,5,6,7,8")
    # Set by invoke: execute then runs in the background (the confirm dialog calls execute).
    background: BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})
    estimate_text: StringProperty(default="", options={"HIDDEN", "SKIP_SAVE"})

    DIALOG_NOTE = "It runs in the background: Esc cancels."
    DIALOG_PROPS = ("sizes",)
    _job = None

    def _setup(self, context):
        """(sizes, folder, core scene) or None after reporting the one line that says why."""
        try:
            sizes = parse_sizes(self.sizes)
            folder = report_folder(context.scene.raytree.compare_dir)
            (data,), warnings = export_for_render(context)
            scene = core.load_scene(data)
        except (ValueError, RenderFailed, core.SceneError) as exc:
            self.report({"ERROR"}, str(exc))
            return None
        for text in warnings:
            self.report({"WARNING"}, text)
        return sizes, folder, scene, data

    def invoke(self, context, event):
        setup = self._setup(context)
        if setup is None:
            return {"CANCELLED"}
        sizes, _, scene, data = setup
        search = limits.comparison_search(scene)
        seconds, how = estimate(data, sizes, search=search)
        cam = data["camera"]
        text = (
            f"{len(configs(sizes))} renders of {cam['width']} x {cam['height']} px, "
            f"{len(scene.polygons):,} polygons: about {limits.duration(seconds)}|{how}"
            f"|{limits.comparison_note(scene, search)}"
        )
        return self.confirm(context, text, 460)

    def execute(self, context):
        setup = self._setup(context)
        if setup is None:
            return {"CANCELLED"}
        sizes, folder, scene, data = setup
        search = limits.comparison_search(scene)
        self.report({"INFO"}, f"RayTree: {limits.comparison_note(scene, search)}")
        self._folder = folder
        done = self._done = []  # the job's thread sees this list, never the operator
        if self.background and context.window is not None:
            # In a process (addon/jobs.py says why), its images relayed to self._done.
            work = jobs.in_process(
                jobs.compare_mesh_sizes_child,
                data,
                sizes,
                folder,
                search,
                on_message=lambda message: done.append(message[1:]),
            )
            self._job = jobs.Job(work).start()
            self.start_ui(context)
            return {"RUNNING_MODAL"}
        self._job = jobs.Job(comparison_work(scene, sizes, folder, done, search))
        # Blocking (scripts, background mode): the same work, in this thread.
        wm = context.window_manager
        wm.progress_begin(0.0, 1.0)
        try:
            self._job.run_here()
        finally:
            wm.progress_end()
        return self._finish(context)

    def modal(self, context, event):
        if event.type == "ESC" or jobs.STOP.is_set():
            jobs.STOP.clear()
            self.cancel(context)  # the process terminated, the thread joined, here
            if self._job.result is not None:  # it had finished before the Esc was seen
                return self._finish(context)
            self.report({"WARNING"}, "RayTree: comparison cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        self._keep_images()
        job = self._job
        context.window_manager.progress_update(job.fraction)
        context.workspace.status_text_set(
            f"RayTree: comparing mesh sizes, {job.text} ({job.fraction:.0%}), Esc to cancel"
        )
        if job.running:
            return {"PASS_THROUGH"}
        self._stop_ui(context)
        return self._finish(context)

    def _keep_images(self):
        while self._done:
            alg, n, image = self._done.pop(0)
            write_own_image(image_name(alg, n), image)

    def cancel(self, context):
        # Also what Blender calls when it drops the handler (file loaded, window closed): the
        # thread never outlives the operator.
        if self._job is not None:
            self._job.cancel(wait=True)
        self._stop_ui(context)

    def _finish(self, context):
        self._keep_images()
        job = self._job
        if isinstance(job.error, (core.RenderCancelled, jobs.JobCancelled)):
            self.report({"WARNING"}, "RayTree: comparison cancelled")
            return {"CANCELLED"}
        if isinstance(job.error, OSError):
            err = job.error
            self.report({"ERROR"}, f"cannot write to '{self._folder}': {err.strerror or err}")
            return {"CANCELLED"}
        if job.error is not None:
            self.report({"ERROR"}, f"RayTree: {type(job.error).__name__}: {job.error}")
            return {"CANCELLED"}
        lines = summary_lines(job.result)
        images = [image_name(r["algorithm"], r["mesh"]) for r in job.result["records"]]
        context.scene.raytree.last_compare = json.dumps(
            {"folder": self._folder, "lines": lines, "images": images}
        )
        self.report({"INFO"}, f"RayTree: compared {len(lines)} renders, report in {self._folder}")
        for area in context.screen.areas if context.screen else ():
            area.tag_redraw()
        return {"FINISHED"}


def last_comparison(settings):
    """The panel's view of the last comparison: {"folder", "lines", "images"} or None."""
    try:
        return json.loads(settings.last_compare) if settings.last_compare else None
    except ValueError:
        return None


classes = (RAYTREE_OT_compare_mesh_sizes,)
register, unregister = classes_factory(classes)
