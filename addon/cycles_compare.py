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
from bpy.props import IntProperty, StringProperty

from .core import core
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
from .export import ExportError, export_scene
from .rendering import write_own_image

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
    background are the world's radiance, export.world_radiance)."""
    depsgraph = context.evaluated_depsgraph_get()
    try:
        paper = export_scene(depsgraph, warnings, shading="paper")
        more = []
        calibrated = export_scene(depsgraph, more, shading="calibrated")
        warnings.extend(w for w in more if w not in warnings)
    except ExportError as exc:
        raise CompareError(str(exc)) from None
    try:
        return core.load_scene(paper), core.load_scene(calibrated)
    except core.SceneError as exc:
        raise CompareError(str(exc)) from None


def render_raytree(scenes, mesh=MESH):
    """Each of (paper, calibrated) x (A, B n=mesh): records with image, ids and wall time."""
    runs = []
    for shading, scene in scenes.items():
        for algorithm in ("A", "B"):
            kwargs = {"mesh": mesh} if algorithm == "B" else {}
            t0 = time.perf_counter()
            result = core.render(scene, algorithm, **kwargs)
            seconds = time.perf_counter() - t0
            label = algorithm if algorithm == "A" else f"B n={mesh}"
            runs.append(
                {
                    "renderer": "RayTree",
                    "shading": shading,
                    "algorithm": label,
                    "seconds": seconds,
                    "rays": int(result.stats["rays"]["total"]),
                    "image": result.image,
                    "ids": result.polygon_ids,
                }
            )
    return runs


# ---------------------------------------------------------------- the comparison


def render_cycles_series(scene, depth, samples, reference_samples, step):
    """The converged reference and one Cycles render per sample count, with every setting put
    back afterwards: (reference, its seconds, records, the settings applied as plain values)."""
    folder = tempfile.mkdtemp(prefix="raytree-cycles-")
    runs = []
    try:
        with SettingsGuard() as guard:
            settings = comparable_settings(
                scene, depth, reference_samples, os.path.join(folder, "x")
            )
            guard.apply(settings)
            applied = {f"{type(o).__name__}.{a}": _plain(getattr(o, a)) for o, a, _ in guard.saved}
            step(f"Cycles reference, {reference_samples} samples")
            reference, ref_seconds = render_cycles(scene, reference_samples, folder)
            for s in samples:
                step(f"Cycles {s} samples")
                image, seconds = render_cycles(scene, s, folder)
                runs.append(
                    {"renderer": "Cycles", "samples": s, "seconds": seconds, "image": image}
                )
    except RuntimeError as exc:
        raise CompareError(f"Cycles render failed: {str(exc).strip().splitlines()[-1]}") from None
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return reference, ref_seconds, runs, applied


def _plain(value):
    if isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def _show(scene, results, images, out_dir):
    """The report files, Blender's two images and the panel's summary line."""
    if out_dir is not None:
        write_report(results, images, out_dir)
    write_own_image(SIDE_BY_SIDE_IMAGE, images["side_by_side"])
    write_own_image(DIFFERENCE_IMAGE, images["difference_linear"])
    scene.raytree[SUMMARY_KEY] = summary_line(results)


def compare_cycles(
    context,
    samples=DEFAULT_SAMPLES,
    out_dir=None,
    reference_samples=REFERENCE_SAMPLES,
    mesh=MESH,
    progress=None,
):
    """The whole comparison (module docstring); returns the results dict (images left out)."""
    samples = sample_counts(samples, reference_samples)

    def step(what):
        if progress is not None:
            progress(what)

    scene = context.scene
    warnings = []
    step("RayTree")
    paper, calibrated = export_both(context, warnings)
    raytree_runs = render_raytree({"paper": paper, "calibrated": calibrated}, mesh)
    reference, ref_seconds, cycles_runs, applied = render_cycles_series(
        scene, calibrated.max_depth, samples, reference_samples, step
    )
    check_same_size(reference, raytree_runs)
    mask = compare_images(reference, cycles_runs, raytree_runs)
    results = summarise(
        calibrated,
        reference_samples,
        ref_seconds,
        cycles_runs,
        raytree_runs,
        mask,
        bpy.data.filepath,
    )
    results.update(cycles_settings=applied, warnings=warnings, blender=bpy.app.version_string)
    _show(scene, results, make_images(reference, raytree_runs), out_dir)
    return results


# ---------------------------------------------------------------- the operator


def report_folder(context):
    """The panel's report folder with a 'cycles' subfolder; a temporary one for an unsaved
    file (a '//' path has no meaning there)."""
    raw = context.scene.raytree.compare_dir
    path = bpy.path.abspath(raw)
    if path.startswith("//"):
        path = os.path.join(tempfile.gettempdir(), "raytree_compare")
    return os.path.join(path, "cycles")


class RAYTREE_OT_compare_cycles(bpy.types.Operator):
    """Render the scene with Cycles (set up to be comparable) and with RayTree: error against
    run time, the images "RayTree vs Cycles" and "RayTree - Cycles difference", and a report"""

    bl_idname = COMPARE_CYCLES_IDNAME
    bl_label = "Compare with Cycles"

    samples: StringProperty(name="Samples", default=",".join(map(str, DEFAULT_SAMPLES)))
    reference_samples: IntProperty(name="Reference Samples", default=REFERENCE_SAMPLES, min=1)

    def execute(self, context):
        folder = report_folder(context)
        try:
            samples = parse_samples(self.samples)
            results = compare_cycles(context, samples, folder, self.reference_samples)
        except CompareError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        for text in results["warnings"]:
            self.report({"WARNING"}, text)
        self.report({"INFO"}, f"RayTree vs Cycles: {summary_line(results)} (report in {folder})")
        return {"FINISHED"}


classes = (RAYTREE_OT_compare_cycles,)
register, unregister = bpy.utils.register_classes_factory(classes)
