"""RayTree against Cycles: the same scene rendered by both, error against run time (issue 5).

``compare_cycles(context, samples, out_dir)`` (the panel's "Compare with Cycles" button through
``bpy.ops.raytree.compare_cycles``, and scripts/compare_cycles.py) does, in this order:

1. exports the scene twice, as the paper's model and as the calibrated one (Cycles' units,
   raytree_core/shading/calibrated.py), and renders both with Algorithms A and B (n = 4);
2. sets Cycles up to be comparable (``comparable_settings``: CPU, radius-0 lamps, no diffuse
   bounces, glossy/transmission/transparent bounces = tree depth - 1, no clamping, a 0.01 px
   box filter so that every sample goes through the pixel's centre like RayTree's ray, Standard
   view, exposure 0, no denoising, fixed seed) and renders a converged reference and one image
   per sample count, each read back as linear floats from an EXR;
3. restores every setting it changed (``SettingsGuard``), even after an error;
4. measures each render against the reference (raytree_core.analysis.metrics, with and without a
   1-pixel band around silhouettes) and writes results.json, report.md, error_vs_time.png
   (when matplotlib is there), side_by_side.png and difference.png; in Blender, the images
   "RayTree vs Cycles" and "RayTree - Cycles difference".

Tree depth d (the paper's levels, 1 = the primary hit only) is Cycles' d - 1 bounces.
"""

from __future__ import annotations

import importlib
import json
import os
import shutil
import tempfile
import time

import bpy
import numpy as np
from bpy.props import IntProperty, StringProperty

from .core import core
from .export import ExportError, export_scene
from .rendering import write_own_image

COMPARE_CYCLES_IDNAME = "raytree.compare_cycles"  # addon/operators.py's hook
DEFAULT_SAMPLES = (1, 4, 16, 64, 256)
REFERENCE_SAMPLES = 1024
MESH = 4  # Algorithm B's n in the comparison
SIDE_BY_SIDE_IMAGE = "RayTree vs Cycles"
DIFFERENCE_IMAGE = "RayTree - Cycles difference"
# The core's submodules (the vendored copy in an installed add-on, the checkout's otherwise).
metrics = importlib.import_module(core.__name__ + ".analysis.metrics")
imageio = importlib.import_module(core.__name__ + ".io.imageio")
heat_map = importlib.import_module(core.__name__ + ".analysis.compare").heat_map
SUMMARY_KEY = "last_cycles_compare"  # scene.raytree[...]: the numbers the panel shows
TARGET_REL_MSE = 0.01


class CompareError(Exception):
    """One line for the user: what failed and why."""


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


# ---------------------------------------------------------------- measuring and reporting


def measure(image, reference, mask):
    return {
        "errors": metrics.image_errors(image, reference),
        "errors_without_edges": metrics.image_errors(image, reference, mask),
    }


def cycles_error_at(cycles_records, seconds, key="rel_mse"):
    """Cycles' error (silhouettes masked) after ``seconds``, interpolated log-log along its
    curve; None when its fastest render took longer (it had no image yet)."""
    pts = sorted((r["seconds"], r["errors_without_edges"][key]) for r in cycles_records)
    if not pts or seconds < pts[0][0]:
        return None
    t = np.log([p[0] for p in pts])
    e = np.log(np.maximum([p[1] for p in pts], 1e-30))
    return float(np.exp(np.interp(np.log(seconds), t, e)))


def compare_images(reference, cycles_runs, raytree_runs):
    """Fills each record's errors against the converged Cycles render; returns the mask."""
    calibrated_a = next(
        r for r in raytree_runs if r["shading"] == "calibrated" and r["algorithm"] == "A"
    )
    mask = ~metrics.silhouette_band(calibrated_a["ids"])
    for rec in cycles_runs + raytree_runs:
        rec.update(measure(rec["image"], reference, mask))
    return mask


def compare_cycles(
    context,
    samples=DEFAULT_SAMPLES,
    out_dir=None,
    reference_samples=REFERENCE_SAMPLES,
    mesh=MESH,
    progress=None,
):
    """The whole comparison (module docstring); returns the results dict (images left out)."""
    samples = sorted({int(s) for s in samples})
    if not samples or samples[0] < 1 or int(reference_samples) < 1:
        raise CompareError("sample counts must be whole numbers >= 1")

    def step(what):
        if progress is not None:
            progress(what)

    scene = context.scene
    warnings = []
    step("RayTree")
    paper, calibrated = export_both(context, warnings)
    raytree_runs = render_raytree({"paper": paper, "calibrated": calibrated}, mesh)
    folder = tempfile.mkdtemp(prefix="raytree-cycles-")
    cycles_runs = []
    try:
        with SettingsGuard() as guard:
            settings = comparable_settings(
                scene, calibrated.max_depth, reference_samples, os.path.join(folder, "x")
            )
            guard.apply(settings)
            applied = {f"{type(o).__name__}.{a}": _plain(getattr(o, a)) for o, a, _ in guard.saved}
            step(f"Cycles reference, {reference_samples} samples")
            reference, ref_seconds = render_cycles(scene, reference_samples, folder)
            for s in samples:
                step(f"Cycles {s} samples")
                image, seconds = render_cycles(scene, s, folder)
                cycles_runs.append(
                    {"renderer": "Cycles", "samples": s, "seconds": seconds, "image": image}
                )
    except RuntimeError as exc:
        raise CompareError(f"Cycles render failed: {str(exc).strip().splitlines()[-1]}") from None
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    if reference.shape[:2] != raytree_runs[0]["image"].shape[:2]:
        raise CompareError(
            f"Cycles rendered {reference.shape[1]}x{reference.shape[0]}, RayTree "
            f"{raytree_runs[0]['image'].shape[1]}x{raytree_runs[0]['image'].shape[0]}"
        )
    mask = compare_images(reference, cycles_runs, raytree_runs)
    results = summarise(
        scene, calibrated, reference_samples, ref_seconds, cycles_runs, raytree_runs, mask
    )
    results["cycles_settings"] = applied
    results["warnings"] = warnings
    results["blender"] = bpy.app.version_string
    images = make_images(reference, raytree_runs)
    if out_dir is not None:
        write_report(results, images, out_dir)
    write_own_image(SIDE_BY_SIDE_IMAGE, images["side_by_side"])
    write_own_image(DIFFERENCE_IMAGE, images["difference_linear"])
    scene.raytree[SUMMARY_KEY] = summary_line(results)
    return results


def _finite(value):
    """JSON has no NaN or infinity (a PSNR of identical images, a measure of no pixels): null."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def _plain(value):
    if isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def summarise(scene, calibrated, ref_samples, ref_seconds, cycles_runs, raytree_runs, mask):
    def strip(rec):
        return {k: v for k, v in rec.items() if k not in ("image", "ids")}

    cal_a = next(r for r in raytree_runs if r["shading"] == "calibrated" and r["algorithm"] == "A")
    at_same = cycles_error_at(cycles_runs, cal_a["seconds"])
    err = cal_a["errors_without_edges"]["rel_mse"]
    return {
        "scene": bpy.data.filepath or "(unsaved)",
        "image": {"width": calibrated.camera.width, "height": calibrated.camera.height},
        "polygons": len(calibrated.polygons),
        "lights": len(calibrated.lights),
        "max_depth": calibrated.max_depth,
        "masked_pixels": int((~mask).sum()),
        "reference": {"samples": int(ref_samples), "seconds": ref_seconds},
        "cycles": [strip(r) for r in cycles_runs],
        "raytree": [strip(r) for r in raytree_runs],
        "targets": {
            "calibrated_A_rel_mse_without_edges": err,
            "rel_mse_target": TARGET_REL_MSE,
            "rel_mse_met": bool(err <= TARGET_REL_MSE),
            "calibrated_A_seconds": cal_a["seconds"],
            "cycles_rel_mse_at_same_time": at_same,
            "cycles_fastest_seconds": min((r["seconds"] for r in cycles_runs), default=None),
            "faster_to_lower_error": bool(at_same is None or err < at_same),
        },
    }


def summary_line(results):
    t = results["targets"]
    same = t["cycles_rel_mse_at_same_time"]
    same_text = "no image yet" if same is None else f"{same:.2e}"
    return (
        f"calibrated A: rel MSE {t['calibrated_A_rel_mse_without_edges']:.2e} "
        f"in {t['calibrated_A_seconds']:.2f} s; Cycles at that time: {same_text}"
    )


def _srgb8(linear):
    return imageio.to_8bit(linear)


def make_images(reference, raytree_runs):
    """Cycles | calibrated A | paper A side by side (linear), and |calibrated A - Cycles|."""
    get = {(r["shading"], r["algorithm"]): r["image"] for r in raytree_runs}
    cal, pap = get[("calibrated", "A")], get[("paper", "A")]
    h = reference.shape[0]
    gap = np.full((h, 2, 3), 0.5, dtype=np.float32)
    side = np.concatenate([reference, gap, cal, gap, pap], axis=1).astype(np.float32)
    diff = np.abs(cal.astype(np.float64) - reference).max(axis=-1)
    scale = float(max(diff.max(), 1e-12))
    heat = heat_map(diff, scale)
    # The heat map as linear values, so that Blender's sRGB display shows the PNG's colours.
    c = heat / 255.0
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)
    return {"side_by_side": side, "difference": heat, "difference_linear": linear, "scale": scale}


def write_report(results, images, out_dir):
    try:
        os.makedirs(out_dir, exist_ok=True)
        io = imageio
        io.write_bytes(
            os.path.join(out_dir, "side_by_side.png"),
            io.png_bytes(_srgb8(images["side_by_side"])),
        )
        io.write_bytes(os.path.join(out_dir, "difference.png"), io.png_bytes(images["difference"]))
        results["difference_scale"] = images["scale"]
        if plot_error_vs_time(results, os.path.join(out_dir, "error_vs_time.png")):
            results["plot"] = "error_vs_time.png"
        text = json.dumps(_finite(results), indent=2, allow_nan=False) + "\n"
        io.write_bytes(os.path.join(out_dir, "results.json"), text.encode())
        io.write_bytes(os.path.join(out_dir, "report.md"), report_markdown(results).encode())
    except OSError as exc:
        raise CompareError(f"cannot write to '{out_dir}': {exc.strerror or exc}") from None


def plot_error_vs_time(results, path, key="rel_mse"):
    """Cycles' curve over its sample counts and RayTree's points, log-log; False without
    matplotlib (Debian's Blender has none)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    cyc = results["cycles"]
    ax.plot(
        [r["seconds"] for r in cyc],
        [r["errors_without_edges"][key] for r in cyc],
        "o-",
        color="tab:blue",
        label="Cycles (samples per pixel)",
    )
    for r in cyc:
        ax.annotate(
            str(r["samples"]),
            (r["seconds"], r["errors_without_edges"][key]),
            textcoords="offset points",
            xytext=(4, 4),
            fontsize=8,
        )
    marks = {"A": "s", f"B n={MESH}": "^"}
    colours = {"calibrated": "tab:green", "paper": "tab:red"}
    for r in results["raytree"]:
        ax.plot(
            r["seconds"],
            max(r["errors_without_edges"][key], 1e-12),
            marks.get(r["algorithm"], "D"),
            color=colours[r["shading"]],
            markersize=8,
            label=f"RayTree {r['shading']} {r['algorithm']}",
        )
    ax.axhline(TARGET_REL_MSE, color="grey", lw=0.8, ls="--", label="1% target")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("relative MSE vs converged Cycles (silhouettes masked)")
    ax.set_title("Error against run time")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return True


def report_markdown(results):
    img, t = results["image"], results["targets"]
    lines = [
        "# RayTree against Cycles",
        "",
        f"Scene `{results['scene']}`: {img['width']}x{img['height']}, {results['polygons']} "
        f"polygons, {results['lights']} lights, tree depth {results['max_depth']} "
        f"(Cycles: {results['max_depth'] - 1} glossy/transmission bounces, no diffuse bounce). "
        f"Blender {results['blender']}. Reference: Cycles at {results['reference']['samples']} "
        f"samples ({results['reference']['seconds']:.2f} s). Errors on linear values; "
        f"'masked' leaves out a 1-pixel band around silhouettes ({results['masked_pixels']} "
        "pixels). Times are wall times measured in this one run.",
        "",
        "| renderer | shading / samples | algorithm | seconds | rel. MSE | rel. MSE masked "
        "| RMSE | mean abs | max | p99 | > 4/255 | > 4/255 masked |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = [("Cycles", str(r["samples"]), "path tracing", r) for r in results["cycles"]]
    rows += [("RayTree", r["shading"], r["algorithm"], r) for r in results["raytree"]]
    for who, what, alg, r in rows:
        e, m = r["errors"], r["errors_without_edges"]
        lines.append(
            f"| {who} | {what} | {alg} | {r['seconds']:.3f} | {e['rel_mse']:.2e} "
            f"| {m['rel_mse']:.2e} | {e['rmse']:.2e} | {e['mean_abs']:.2e} | {e['max']:.3f} "
            f"| {e['p99']:.3f} | {e['share_visible'] * 100:.2f}% "
            f"| {m['share_visible'] * 100:.2f}% |"
        )
    same = t["cycles_rel_mse_at_same_time"]
    lines += [
        "",
        "## Targets",
        "",
        f"- calibrated A, relative MSE with silhouettes masked: "
        f"{t['calibrated_A_rel_mse_without_edges']:.4%} (target <= 1%): "
        f"{'met' if t['rel_mse_met'] else 'NOT met'}.",
        f"- calibrated A took {t['calibrated_A_seconds']:.3f} s; Cycles after that time: "
        + (
            f"no image yet (its fastest render, {t['cycles_fastest_seconds']:.3f} s)"
            if same is None
            else f"relative MSE {same:.2e} (interpolated along its curve)"
        )
        + f": {'RayTree lower' if t['faster_to_lower_error'] else 'Cycles lower'}.",
    ]
    if results.get("warnings"):
        lines += ["", "Warnings: " + "; ".join(results["warnings"])]
    lines += ["", "![Cycles, calibrated A, paper A](side_by_side.png)"]
    lines += [
        "",
        f"![|calibrated A - Cycles|, white = {results.get('difference_scale', 0):.3g}]"
        "(difference.png)",
    ]
    if "plot" in results:
        lines += ["", f"![error against time]({results['plot']})"]
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- the operator


def parse_samples(text):
    try:
        values = [int(s) for s in str(text).replace(" ", "").split(",") if s]
    except ValueError:
        raise CompareError(f"samples: expected whole numbers separated by commas: {text}") from None
    if not values or min(values) < 1:
        raise CompareError(f"samples: expected whole numbers >= 1: {text}")
    return values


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


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
