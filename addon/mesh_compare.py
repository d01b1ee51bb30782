"""The "Compare mesh sizes" button: A, then B and B-adaptive for n = 2..8, error against time.

The work is the core's (``raytree_core.analysis.compare.compare_mesh_sizes``, the function behind
scripts/compare_mesh_sizes.py), so the report files are the ones that script writes: results.json,
report.md, a difference heat map per render and, when matplotlib is importable in Blender's
Python, error_vs_time.png. The add-on adds an image per render in bpy.data.images ("RayTree A",
"RayTree B n=2", ...) and a line per render in the panel.
"""

from __future__ import annotations

import json
import os

import bpy
from bpy.props import StringProperty

from .core import compare
from .props import image_name, label, needs_mesh
from .rendering import RenderFailed, prepare, write_own_image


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
    """The folder the user picked, absolute; '//' needs a saved .blend to mean anything."""
    if setting.startswith("//") and not bpy.data.filepath:
        raise ValueError(
            f"report folder '{setting}' is relative to the .blend, which is not saved yet "
            "(save it or pick an absolute folder)"
        )
    return os.path.abspath(bpy.path.abspath(setting))


STYLES = ("o-", "s--", "^-.", "d:")  # the plot's curves, one per algorithm with a mesh size


def _plot_function():
    """A matplotlib plot of error against time, or None when Blender's Python has no
    matplotlib (Debian's Blender usually has not): the report then has no plot."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except Exception:
        return None

    def plot(results, path):
        fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
        # One curve per algorithm with a mesh size, in the order the comparison ran them; the
        # reference (the first record, A's ray per pixel) is the vertical line.
        meshed = [r for r in results["records"] if needs_mesh(r["algorithm"])]
        for alg, style in zip(dict.fromkeys(r["algorithm"] for r in meshed), STYLES, strict=False):
            recs = [r for r in meshed if r["algorithm"] == alg]
            if recs:
                xs = [r["seconds"] for r in recs]
                ys = [max(r["errors"]["rmse"], 1e-12) for r in recs]
                ax.plot(xs, ys, style, label=alg)
                for r, x, y in zip(recs, xs, ys, strict=True):
                    ax.annotate(f"n={r['mesh']}", (x, y), fontsize=8)
        ref = results["records"][0]
        ax.axvline(ref["seconds"], color="grey", ls="--", label=ref["algorithm"])
        ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel("RMSE against A (linear)")
        ax.legend()
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)

    return plot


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


class RAYTREE_OT_compare_mesh_sizes(bpy.types.Operator):
    """Render A, and B and B-adaptive for n = 2 to 8: error against time, an image per n, and
    the report files (results.json, report.md, heat maps) in the report folder"""

    bl_idname = "raytree.compare_mesh_sizes"
    bl_label = "Compare Mesh Sizes"

    sizes: StringProperty(name="Sizes", default="2,3,4,5,6,7,8")

    def execute(self, context):
        settings = context.scene.raytree
        wm = context.window_manager
        try:
            sizes = parse_sizes(self.sizes)
            folder = report_folder(settings.compare_dir)
            _, scene = prepare(context.evaluated_depsgraph_get(), [])
        except (ValueError, RenderFailed) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        images = {}

        def keep(algorithm, n, result):
            name = image_name(algorithm, n)
            images[name] = write_own_image(name, result.image).name

        wm.progress_begin(0.0, 1.0)
        try:
            results = compare.compare_mesh_sizes(
                scene,
                sizes=sizes,
                out_dir=folder,
                plot=_plot_function(),
                progress=lambda f, _p: wm.progress_update(f),
                on_result=keep,
            )
        except OSError as exc:
            self.report({"ERROR"}, f"cannot write to '{folder}': {exc.strerror or exc}")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
        lines = summary_lines(results)
        settings.last_compare = json.dumps(
            {"folder": folder, "lines": lines, "images": list(images.values())}
        )
        self.report({"INFO"}, f"RayTree: compared {len(lines)} renders, report in {folder}")
        return {"FINISHED"}


def last_comparison(settings):
    """The panel's view of the last comparison: {"folder", "lines", "images"} or None."""
    try:
        return json.loads(settings.last_compare) if settings.last_compare else None
    except ValueError:
        return None


classes = (RAYTREE_OT_compare_mesh_sizes,)
register, unregister = bpy.utils.register_classes_factory(classes)
