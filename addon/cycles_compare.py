"""RayTree against Cycles: the same scene rendered by both, error against run time.

``compare_cycles(context, samples, out_dir)`` (the panel's "Compare with Cycles" button through
``bpy.ops.raytree.compare_cycles``, and scripts/compare_cycles.py) does, in this order:

1. exports the scene twice, as the paper's model and as the calibrated one (Cycles' units,
   raytree_core/shading/calibrated.py), and renders both with Algorithms A and B (n = 4);
2. sets Cycles up to be comparable (``comparable_settings``: CPU, radius-0 lamps, no diffuse
   bounces, glossy/transmission/transparent bounces = tree depth - 1, no clamping, a Gaussian
   filter 0.01 px wide so that every sample goes through the pixel's centre like RayTree's ray,
   Standard view, exposure 0, no denoising, fixed seed) and renders a converged reference and
   one image per sample count, each read back as linear floats from an EXR;
3. restores every setting it changed (``SettingsGuard``), even after an error;
4. measures each render against the reference and writes the report (addon/cycles_report.py,
   free of bpy: results.json, report.md, error_vs_time.png when matplotlib is there,
   side_by_side.png and difference.png); in Blender, the images "RayTree vs Cycles" and
   "RayTree - Cycles difference".

Tree depth d (the paper's levels, 1 = the primary hit only) is Cycles' d - 1 bounces.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time

import bpy
import numpy as np
from bpy.props import BoolProperty, IntProperty, StringProperty

from . import jobs
from . import report_folder as folders
from .core import core, limits
from .cycles_report import (
    DEFAULT_SAMPLES,
    MESH,
    REFERENCE_SAMPLES,
    TARGET_REL_MSE,
    CompareError,
    check_same_size,
    compare_images,
    cycles_error_at,
    make_images,
    parse_samples,
    report_markdown,
    sample_counts,
    summarise,
    summary_line,
    write_report,
)
from .mesh_compare import BackgroundComparison
from .mesh_compare import estimate as raytree_estimate
from .operators import export_for_render
from .registration import classes_factory
from .rendering import RenderFailed, write_own_image

__all__ = [  # the report's names stay importable from here (scripts, tests)
    "DEFAULT_SAMPLES",
    "MESH",
    "REFERENCE_SAMPLES",
    "TARGET_REL_MSE",
    "CompareError",
    "compare_images",
    "cycles_error_at",
    "parse_samples",
    "report_markdown",
    "summarise",
    "summary_line",
]
COMPARE_CYCLES_IDNAME = "raytree.compare_cycles"  # addon/operators.py's hook
SIDE_BY_SIDE_IMAGE = "RayTree vs Cycles"
DIFFERENCE_IMAGE = "RayTree - Cycles difference"
SUMMARY_KEY = "last_cycles_compare"  # scene.raytree[...]: the numbers the panel shows


# ---------------------------------------------------------------- Cycles set up to compare


def comparable_settings(scene, depth, samples, filepath):
    """(owner, attribute, value) triples that make Cycles render what RayTree models.

    Attributes a Blender version lacks are skipped (e.g. use_soft_falloff before 4.0,
    media_type before 5.0).
    """
    cy, r, vs = scene.cycles, scene.render, scene.view_settings
    im = r.image_settings
    bounces = max(int(depth) - 1, 0)
    items = [
        (r, "engine", "CYCLES"),
        (cy, "device", "CPU"),
        (cy, "samples", int(samples)),
        (cy, "use_adaptive_sampling", False),
        (cy, "use_denoising", False),
        (cy, "time_limit", 0.0),
        (cy, "seed", 0),
        (cy, "use_animated_seed", False),
        (cy, "max_bounces", bounces),
        (cy, "diffuse_bounces", 0),
        (cy, "glossy_bounces", bounces),
        (cy, "transmission_bounces", bounces),
        (cy, "transparent_max_bounces", bounces),
        (cy, "volume_bounces", 0),
        (cy, "sample_clamp_direct", 0.0),
        (cy, "sample_clamp_indirect", 0.0),
        (cy, "blur_glossy", 0.0),
        (cy, "caustics_reflective", True),
        (cy, "caustics_refractive", True),
        # Not BOX: Blender gives Cycles a box filter of width 1 whatever filter_width says
        # (intern/cycles/blender/sync.cpp).
        (cy, "pixel_filter_type", "GAUSSIAN"),
        (cy, "filter_width", 0.01),  # Cycles' smallest: every sample at the pixel's centre
        (cy, "film_exposure", 1.0),
        (r, "film_transparent", False),
        (r, "use_motion_blur", False),
        (r, "use_border", False),
        (r, "use_compositing", False),
        (r, "use_sequencer", False),
        (r, "filepath", filepath),
        (r, "use_file_extension", True),
        (im, "media_type", "IMAGE"),
        (im, "file_format", "OPEN_EXR"),
        (im, "color_mode", "RGB"),
        (im, "color_depth", "32"),
        (im, "exr_codec", "ZIP"),
        (vs, "view_transform", "Standard"),
        (vs, "look", "None"),
        (vs, "exposure", 0.0),
        (vs, "gamma", 1.0),
        (vs, "use_curve_mapping", False),
    ]
    for light in _scene_lights(scene):
        if light.type in ("POINT", "SPOT"):
            items.append((light, "shadow_soft_size", 0.0))  # radius 0: a point, hard shadows
            items.append((light, "use_soft_falloff", False))
    return items


def _scene_lights(scene):
    seen, out = set(), []
    for obj in scene.objects:
        if obj.type == "LIGHT" and obj.data is not None and obj.data.name_full not in seen:
            seen.add(obj.data.name_full)
            out.append(obj.data)
    return out


class SettingsGuard:
    """Sets attributes and puts every one back on exit, in reverse order, error or not."""

    def __init__(self):
        self.saved = []

    def apply(self, items):
        """Sets each (owner, attribute, value); every old value is read before any is set
        (setting a file format changes the colour depth, say)."""
        items = [(o, a, v) for o, a, v in items if hasattr(o, a)]
        olds = [getattr(o, a) for o, a, _ in items]
        for (owner, attr, value), old in zip(items, olds, strict=True):
            try:
                setattr(owner, attr, value)
            except (TypeError, ValueError, AttributeError):
                continue  # not settable in this version (e.g. an enum item it lacks)
            self.saved.append((owner, attr, old))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        # Twice: some values depend on others (an EXR's colour depth "32" is not a PNG's, so
        # the depth can only be put back once the format is), and setting is idempotent.
        for _ in range(2):
            for owner, attr, old in reversed(self.saved):
                try:
                    setattr(owner, attr, old)
                except (TypeError, ValueError, AttributeError):
                    pass  # e.g. an enum that lost its item meanwhile: nothing better to do
        self.saved.clear()
        return False


def read_exr(path):
    """(H, W, 3) float32 linear pixels of an EXR, row 0 at the top; the image is removed from
    bpy.data again (Blender's Render Result has no readable pixels, hence the file)."""
    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
        buf = np.empty(w * h * img.channels, dtype=np.float32)
        img.pixels.foreach_get(buf)
        return buf.reshape(h, w, img.channels)[::-1, :, :3].copy()
    finally:
        bpy.data.images.remove(img)


def render_cycles(scene, samples, folder):
    """One Cycles render at ``samples``: (image, seconds of bpy.ops.render.render)."""
    scene.cycles.samples = int(samples)
    path = os.path.join(folder, f"cycles_{samples}")
    scene.render.filepath = path
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    seconds = time.perf_counter() - t0
    exr = path + ".exr"
    if not os.path.exists(exr):
        raise CompareError(f"Cycles wrote no {exr} (is the output format EXR?)")
    return read_exr(exr), seconds


# ---------------------------------------------------------------- RayTree's side


def export_both(context, warnings):
    """The scene contract as the paper's model and as the calibrated one (whose ambient and
    background are the world's radiance, export.world_radiance), read from the render
    depsgraph as F12 reads it (operators.export_for_render): what Cycles renders too."""
    try:
        (paper, calibrated), more = export_for_render(context, ("paper", "calibrated"))
    except RenderFailed as exc:
        raise CompareError(str(exc)) from None
    warnings.extend(w for w in more if w not in warnings)
    try:
        return core.load_scene(paper), core.load_scene(calibrated)
    except core.SceneError as exc:
        raise CompareError(str(exc)) from None


# ---------------------------------------------------------------- the comparison


def render_cycles_series(scene, depth, samples, reference_samples, out):
    """The converged reference and one Cycles render per sample count, one render per step
    (a generator: it yields the step's text before each render, so that a modal operator gets
    control between them); every setting is put back afterwards, also when the generator is
    closed early (Esc). Fills ``out`` with reference, ref_seconds, runs and applied."""
    folder = tempfile.mkdtemp(prefix="raytree-cycles-")
    runs = out["runs"] = []
    try:
        with SettingsGuard() as guard:
            settings = comparable_settings(
                scene, depth, reference_samples, os.path.join(folder, "x")
            )
            guard.apply(settings)
            out["applied"] = {
                f"{type(o).__name__}.{a}": _plain(getattr(o, a)) for o, a, _ in guard.saved
            }
            yield f"Cycles reference, {reference_samples} samples"
            out["reference"], out["ref_seconds"] = render_cycles(scene, reference_samples, folder)
            for s in samples:
                yield f"Cycles {s} samples"
                image, seconds = render_cycles(scene, s, folder)
                runs.append(
                    {"renderer": "Cycles", "samples": s, "seconds": seconds, "image": image}
                )
    except RuntimeError as exc:
        raise CompareError(f"Cycles render failed: {str(exc).strip().splitlines()[-1]}") from None
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _plain(value):
    if isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def _show(scene, results, images, out_dir):
    """The report files, Blender's two images and the panel's summary line."""
    if out_dir is not None:
        write_report(results, images, out_dir)
    write_own_image(SIDE_BY_SIDE_IMAGE, images["labelled"])
    write_own_image(DIFFERENCE_IMAGE, images["difference_linear"])
    scene.raytree[SUMMARY_KEY] = summary_line(results)


def comparison_steps(
    context,
    samples=DEFAULT_SAMPLES,
    out_dir=None,
    reference_samples=REFERENCE_SAMPLES,
    mesh=MESH,
):
    """The whole comparison (module docstring) as steps: a generator that yields
    ("job", (fn, args)) for RayTree's renders (plain data: fn(emit, *args) runs here or in a
    job's process, addon/jobs.py; what it returns is sent back) and ("step", text) before each
    Cycles render (on the main thread, as Blender requires). It returns the results dict."""
    samples = sample_counts(samples, reference_samples)
    scene = context.scene
    warnings = []
    paper, calibrated = export_both(context, warnings)
    scenes = {"paper": paper, "calibrated": calibrated}
    search = limits.comparison_search(calibrated)  # C and D where brute force would be slow
    warnings.append(f"RayTree: {limits.comparison_note(calibrated, search)}")
    raytree_runs = yield ("job", (jobs.raytree_renders_child, (scenes, mesh, search)))
    series = {}
    for text in render_cycles_series(
        scene, calibrated.max_depth, samples, reference_samples, series
    ):
        yield ("step", text)
    reference = series["reference"]
    check_same_size(reference, raytree_runs)
    mask = compare_images(reference, series["runs"], raytree_runs)
    results = summarise(
        calibrated,
        reference_samples,
        series["ref_seconds"],
        series["runs"],
        raytree_runs,
        mask,
        bpy.data.filepath,
    )
    results.update(
        cycles_settings=series["applied"], warnings=warnings, blender=bpy.app.version_string
    )
    labels = (f"Cycles {reference_samples} samples", "calibrated A", "paper A")
    _show(scene, results, make_images(reference, raytree_runs, labels), out_dir)
    return results


def compare_cycles(
    context,
    samples=DEFAULT_SAMPLES,
    out_dir=None,
    reference_samples=REFERENCE_SAMPLES,
    mesh=MESH,
    progress=None,
):
    """The whole comparison, blocking (scripts, tests); returns the results dict."""
    steps = comparison_steps(context, samples, out_dir, reference_samples, mesh)
    value = None
    try:
        while True:
            kind, what = steps.send(value)
            value = None
            if kind == "job":
                if progress is not None:
                    progress("RayTree")
                fn, args = what
                value = fn(lambda *_: None, *args)
            elif progress is not None:
                progress(what)
    except StopIteration as stop:
        return stop.value


# ---------------------------------------------------------------- the operator


def report_folder(context):
    """The panel's report folder's 'cycles' subfolder, made and marked (addon/report_folder.py);
    a temporary one for an unsaved file (a '//' path has no meaning there)."""
    raw = context.scene.raytree.compare_dir
    if raw.startswith("//") and not bpy.data.filepath:
        base = os.path.join(tempfile.gettempdir(), "raytree_compare")
    else:
        base = folders.resolve(raw, bpy.data.filepath)
    return folders.claim(os.path.join(folders.claim(base), "cycles"))


def estimate(context, samples, reference_samples, mesh=MESH):
    """(seconds, how): RayTree's four renders from a small trial (mesh_compare.estimate), and
    Cycles' from two trial renders at the full size, 1 and 4 samples: a fixed cost per render
    (scene sync, BVH) plus a cost per sample, times the comparison's renders and samples."""
    (data,), _ = export_for_render(context, ("calibrated",))
    search = limits.comparison_search(core.load_scene(data))
    rt_seconds, _ = raytree_estimate(data, [mesh], [("A", 1), ("B", mesh)], search=search)
    trial = {}
    for _ in render_cycles_series(context.scene, data["max_depth"], [4], 1, trial):
        pass
    t1, t4 = trial["ref_seconds"], trial["runs"][0]["seconds"]
    per_sample = max((t4 - t1) / 3, 0.0)
    fixed = max(t1 - per_sample, 0.0)
    counts = sample_counts(samples, reference_samples)
    cycles = (len(counts) + 1) * fixed + (sum(counts) + reference_samples) * per_sample
    how = (
        f"RayTree {rt_seconds * 2:.1f} s (a small trial), Cycles {cycles:.1f} s "
        f"(trials at 1 and 4 samples: {fixed:.2f} s a render + {per_sample:.3f} s a sample)"
    )
    return rt_seconds * 2 + cycles, how


class RAYTREE_OT_compare_cycles(BackgroundComparison, bpy.types.Operator):
    """Render the scene with Cycles (set up to be comparable) and with RayTree: error against
    run time, the images "RayTree vs Cycles" and "RayTree - Cycles difference", and a report.
    From the panel it says first what it will cost, then runs step by step (Esc cancels)"""

    bl_idname = COMPARE_CYCLES_IDNAME
    bl_label = "Compare with Cycles"

    samples: StringProperty(name="Samples", default=",".join(map(str, DEFAULT_SAMPLES)))
    reference_samples: IntProperty(name="Reference Samples", default=REFERENCE_SAMPLES, min=1)
    background: BoolProperty(default=False, options={"HIDDEN", "SKIP_SAVE"})
    estimate_text: StringProperty(default="", options={"HIDDEN", "SKIP_SAVE"})

    DIALOG_NOTE = "Esc cancels between two renders (a Cycles render runs to its end)."
    DIALOG_PROPS = ("samples", "reference_samples")
    _steps = _job = None

    def invoke(self, context, event):
        try:
            samples = parse_samples(self.samples)
            seconds, how = estimate(context, samples, self.reference_samples)
        except (CompareError, RenderFailed) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        r = context.scene.render
        pct = r.resolution_percentage
        text = (
            f"{r.resolution_x * pct // 100} x {r.resolution_y * pct // 100} px, "
            f"{len(samples) + 1} Cycles renders and 4 RayTree renders: about "
            f"{limits.duration(seconds)}|{how}"
        )
        return self.confirm(context, text, 560)

    def execute(self, context):
        try:
            folder = report_folder(context)
            samples = parse_samples(self.samples)
            if not (self.background and context.window is not None):
                results = compare_cycles(context, samples, folder, self.reference_samples)
                return self._finish(results, folder)
            self._folder, self._done, self._total = folder, 0, len(samples) + 2
            self._steps = comparison_steps(context, samples, folder, self.reference_samples)
            self._advance(None)
        except (CompareError, ValueError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        except StopIteration as stop:
            return self._finish(stop.value, folder)
        self.start_ui(context)
        self._status(context)
        return {"RUNNING_MODAL"}

    def _advance(self, value):
        """The next step: a RayTree job started in a thread, or a Cycles render announced (it
        runs at the next call, so that the interface first shows what is coming)."""
        kind, what = self._steps.send(value)
        self._done += 1
        self._text = "RayTree renders" if kind == "job" else what
        self._job = jobs.Job(jobs.in_process(what[0], *what[1])).start() if kind == "job" else None

    def _status(self, context):
        context.window_manager.progress_update(self._done / self._total)
        context.workspace.status_text_set(
            f"RayTree vs Cycles: {self._text} (step {self._done} of {self._total}), Esc to cancel"
        )

    def modal(self, context, event):
        if event.type == "ESC" or jobs.STOP.is_set():
            jobs.STOP.clear()
            self.cancel(context)
            self.report({"WARNING"}, "RayTree vs Cycles: cancelled (settings restored)")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        job = self._job
        if job is not None and job.running:
            return {"PASS_THROUGH"}
        try:
            if job is not None and job.error is not None:
                raise job.error
            self._advance(job.result if job is not None else None)
        except StopIteration as stop:
            self._stop_ui(context)
            return self._finish(stop.value, self._folder)
        except (CompareError, core.RenderCancelled, ValueError, core.WorkerError) as exc:
            self.cancel(context)
            self.report({"ERROR"}, f"RayTree vs Cycles: {exc}")
            return {"CANCELLED"}
        self._status(context)
        return {"PASS_THROUGH"}

    def cancel(self, context):
        # Esc, or Blender dropping the handler: join the thread, then close the steps, which
        # puts every Cycles setting back (SettingsGuard in render_cycles_series).
        if self._job is not None:
            self._job.cancel(wait=True)
        if self._steps is not None:
            self._steps.close()
        self._stop_ui(context)

    def _finish(self, results, folder):
        for text in results["warnings"]:
            self.report({"WARNING"}, text)
        self.report({"INFO"}, f"RayTree vs Cycles: {summary_line(results)} (report in {folder})")
        return {"FINISHED"}


classes = (RAYTREE_OT_compare_cycles,)
register, unregister = classes_factory(classes)
