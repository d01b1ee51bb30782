"""The Cycles comparison's measures and report, free of bpy (tested without Blender).

addon/cycles_compare.py renders (Cycles and RayTree) and hands the records here: each render
is measured against the converged Cycles reference (raytree_core.analysis.metrics, with and
without a 1-pixel band around silhouettes), the targets are judged, and the report is written:
results.json, report.md, error_vs_time.png (when matplotlib is there), side_by_side.png and
difference.png (docs/cycles.md).
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from .core import compare, core, imageio, metrics

DEFAULT_SAMPLES = (1, 4, 16, 64, 256)
REFERENCE_SAMPLES = 1024
MESH = 4  # Algorithm B's n in the comparison
TARGET_REL_MSE = 0.01


class CompareError(Exception):
    """One line for the user: what failed and why."""


def parse_samples(text):
    """ "1,4, 16" -> [1, 4, 16]; a CompareError for anything but whole numbers >= 1."""
    try:
        values = [int(s) for s in str(text).replace(" ", "").split(",") if s]
    except ValueError:
        raise CompareError(f"samples: expected whole numbers separated by commas: {text}") from None
    if not values or min(values) < 1:
        raise CompareError(f"samples: expected whole numbers >= 1: {text}")
    return values


def sample_counts(samples, reference_samples):
    """The sample counts sorted, each once; a CompareError when any is below 1."""
    counts = sorted({int(s) for s in samples})
    if not counts or counts[0] < 1 or int(reference_samples) < 1:
        raise CompareError("sample counts must be whole numbers >= 1")
    return counts


def check_same_size(reference, raytree_runs):
    """Cycles and RayTree must have rendered the same number of pixels to be compared."""
    ours = raytree_runs[0]["image"]
    if reference.shape[:2] != ours.shape[:2]:
        raise CompareError(
            f"Cycles rendered {reference.shape[1]}x{reference.shape[0]}, RayTree "
            f"{ours.shape[1]}x{ours.shape[0]}"
        )


# ---------------------------------------------------------------- RayTree's renders


def render_raytree(scenes, mesh=MESH, cancelled=None, search=None):
    """Each of (paper, calibrated) x (A, B n=mesh): records with image, ids and wall time.
    Plain data in and out (a job's thread runs it); ``cancelled`` polled by every render;
    ``search`` ("octree": A is then C, B is D) is core.render's."""
    runs = []
    for shading, scene in scenes.items():
        for algorithm in ("A", "B"):
            kwargs = {"mesh": mesh} if algorithm == "B" else {}
            t0 = time.perf_counter()
            result = core.render(scene, algorithm, cancel=cancelled, search=search, **kwargs)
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


# ---------------------------------------------------------------- measuring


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


def _calibrated_a(raytree_runs):
    return next(r for r in raytree_runs if r["shading"] == "calibrated" and r["algorithm"] == "A")


def compare_images(reference, cycles_runs, raytree_runs):
    """Fills each record's errors against the converged Cycles render; returns the mask."""
    mask = ~metrics.silhouette_band(_calibrated_a(raytree_runs)["ids"])
    for rec in cycles_runs + raytree_runs:
        rec.update(measure(rec["image"], reference, mask))
    return mask


# Two errors within this factor of each other are a tie: Cycles' error at RayTree's time is
# interpolated along a noisy curve, and RayTree's own time varies from run to run.
TIE_FACTOR = 1.1


def verdict(err, cycles_err):
    """Who is lower at the same time: "RayTree lower", "Cycles lower", "tie" (within
    TIE_FACTOR), or "no Cycles image yet" (nothing to compare with: no winner)."""
    if cycles_err is None:
        return "no Cycles image yet"
    lo, hi = sorted((err, cycles_err))
    if hi <= lo * TIE_FACTOR:
        return "tie"
    return "RayTree lower" if err < cycles_err else "Cycles lower"


def run_comparisons(cycles_runs, raytree_runs):
    """For each RayTree run: its error against the converged reference (silhouettes masked),
    Cycles' error after the same time (None: Cycles had no image yet) and the verdict."""
    out = []
    for r in raytree_runs:
        err = r["errors_without_edges"]["rel_mse"]
        at_same = cycles_error_at(cycles_runs, r["seconds"])
        out.append(
            {
                "shading": r["shading"],
                "algorithm": r["algorithm"],
                "seconds": r["seconds"],
                "rel_mse_without_edges": err,
                "cycles_rel_mse_at_same_time": at_same,
                "verdict": verdict(err, at_same),
            }
        )
    return out


def _targets(cycles_runs, raytree_runs):
    cal_a = _calibrated_a(raytree_runs)
    at_same = cycles_error_at(cycles_runs, cal_a["seconds"])
    err = cal_a["errors_without_edges"]["rel_mse"]
    return {
        "calibrated_A_rel_mse_without_edges": err,
        "rel_mse_target": TARGET_REL_MSE,
        "rel_mse_met": bool(err <= TARGET_REL_MSE),
        "calibrated_A_seconds": cal_a["seconds"],
        "cycles_rel_mse_at_same_time": at_same,
        "cycles_fastest_seconds": min((r["seconds"] for r in cycles_runs), default=None),
        # None where Cycles had no image yet: then nothing was compared, nobody was faster
        "faster_to_lower_error": None if at_same is None else bool(err < at_same),
        "verdict": verdict(err, at_same),
        "runs": run_comparisons(cycles_runs, raytree_runs),
    }


def summarise(
    calibrated, ref_samples, ref_seconds, cycles_runs, raytree_runs, mask, scene_path=None
):
    """The results dict (images and id maps left out): the scene, every record, the targets.
    ``calibrated``: the calibrated core scene; ``scene_path``: the .blend (None: unsaved)."""

    def strip(rec):
        return {k: v for k, v in rec.items() if k not in ("image", "ids")}

    return {
        "scene": scene_path or "(unsaved)",
        "image": {"width": calibrated.camera.width, "height": calibrated.camera.height},
        "polygons": len(calibrated.polygons),
        "lights": len(calibrated.lights),
        "max_depth": calibrated.max_depth,
        "masked_pixels": int((~mask).sum()),
        "reference": {"samples": int(ref_samples), "seconds": ref_seconds},
        "cycles": [strip(r) for r in cycles_runs],
        "raytree": [strip(r) for r in raytree_runs],
        "targets": _targets(cycles_runs, raytree_runs),
    }


def _run_text(run, fastest):
    """ "calibrated A: rel MSE 9.2e-02 at 0.40 s; Cycles at 0.40 s: 3.1e-02: Cycles lower" """
    head = (
        f"{run['shading']} {run['algorithm']}: rel MSE {run['rel_mse_without_edges']:.2e} "
        f"at {run['seconds']:.2f} s"
    )
    same = run["cycles_rel_mse_at_same_time"]
    if same is None:
        first = "" if fastest is None else f" (its first took {fastest:.2f} s)"
        return f"{head}; Cycles had no image yet at {run['seconds']:.2f} s{first}"
    return f"{head}; Cycles at {run['seconds']:.2f} s: {same:.2e}: {run['verdict']}"


def target_text(t):
    """Whether calibrated A met the target error."""
    return (
        f"calibrated A {t['calibrated_A_rel_mse_without_edges']:.2%} rel MSE, target "
        f"{t['rel_mse_target']:.0%}: {'met' if t['rel_mse_met'] else 'NOT met'}"
    )


def verdict_lines(results):
    """What was compared, a line each: the target, then every RayTree run against the
    converged reference and against Cycles after the same time (errors with silhouettes
    masked)."""
    t = results["targets"]
    fastest = t["cycles_fastest_seconds"]
    runs = t.get("runs") or []
    return [target_text(t)] + [_run_text(r, fastest) for r in runs]


def summary_line(results):
    """One line (the panel shows its "; "-separated parts a line each): the target, and
    calibrated A against Cycles at the same time."""
    t = results["targets"]
    cal = next(
        (r for r in t.get("runs") or [] if (r["shading"], r["algorithm"]) == ("calibrated", "A")),
        None,
    )
    if cal is None:  # a results.json of an older version: the target's numbers only
        return target_text(t)
    return f"{target_text(t)}; {_run_text(cal, t['cycles_fastest_seconds'])}"


# ---------------------------------------------------------------- images and files


# A 5 x 7 bitmap font (the classic LCD character shapes), one string of 7 rows per glyph: the
# side-by-side image gets its labels without PIL or matplotlib (Debian's Blender has neither).
GLYPHS = {
    "A": "01110 10001 10001 11111 10001 10001 10001",
    "B": "11110 10001 10001 11110 10001 10001 11110",
    "C": "01110 10001 10000 10000 10000 10001 01110",
    "D": "11100 10010 10001 10001 10001 10010 11100",
    "E": "11111 10000 10000 11110 10000 10000 11111",
    "F": "11111 10000 10000 11110 10000 10000 10000",
    "G": "01110 10001 10000 10111 10001 10001 01111",
    "H": "10001 10001 10001 11111 10001 10001 10001",
    "I": "01110 00100 00100 00100 00100 00100 01110",
    "J": "00111 00010 00010 00010 00010 10010 01100",
    "K": "10001 10010 10100 11000 10100 10010 10001",
    "L": "10000 10000 10000 10000 10000 10000 11111",
    "M": "10001 11011 10101 10101 10001 10001 10001",
    "N": "10001 10001 11001 10101 10011 10001 10001",
    "O": "01110 10001 10001 10001 10001 10001 01110",
    "P": "11110 10001 10001 11110 10000 10000 10000",
    "Q": "01110 10001 10001 10001 10101 10010 01101",
    "R": "11110 10001 10001 11110 10100 10010 10001",
    "S": "01111 10000 10000 01110 00001 00001 11110",
    "T": "11111 00100 00100 00100 00100 00100 00100",
    "U": "10001 10001 10001 10001 10001 10001 01110",
    "V": "10001 10001 10001 10001 10001 01010 00100",
    "W": "10001 10001 10001 10101 10101 10101 01010",
    "X": "10001 10001 01010 00100 01010 10001 10001",
    "Y": "10001 10001 10001 01010 00100 00100 00100",
    "Z": "11111 00001 00010 00100 01000 10000 11111",
    "0": "01110 10001 10011 10101 11001 10001 01110",
    "1": "00100 01100 00100 00100 00100 00100 01110",
    "2": "01110 10001 00001 00010 00100 01000 11111",
    "3": "11111 00010 00100 00010 00001 10001 01110",
    "4": "00010 00110 01010 10010 11111 00010 00010",
    "5": "11111 10000 11110 00001 00001 10001 01110",
    "6": "00110 01000 10000 11110 10001 10001 01110",
    "7": "11111 00001 00010 00100 01000 01000 01000",
    "8": "01110 10001 10001 01110 10001 10001 01110",
    "9": "01110 10001 10001 01111 00001 00010 01100",
    " ": "00000 00000 00000 00000 00000 00000 00000",
    "-": "00000 00000 00000 11111 00000 00000 00000",
    "=": "00000 00000 11111 00000 11111 00000 00000",
    ".": "00000 00000 00000 00000 00000 01100 01100",
    ",": "00000 00000 00000 00000 01100 00100 01000",
    "/": "00001 00001 00010 00100 01000 10000 10000",
    "|": "00100 00100 00100 00100 00100 00100 00100",
}
GLYPH_W, GLYPH_H = 5, 7


def text_mask(text, scale=1):
    """(7 scale, 6 scale len - scale) booleans: ``text`` in the 5 x 7 font, upper-cased, one
    blank column between letters; characters the font lacks are drawn as a space."""
    rows = []
    for ch in text.upper():
        glyph = GLYPHS.get(ch, GLYPHS[" "]).split()
        rows.append(np.array([[c == "1" for c in r] for r in glyph], dtype=bool))
        rows.append(np.zeros((GLYPH_H, 1), dtype=bool))
    mask = np.concatenate(rows[:-1], axis=1) if rows else np.zeros((GLYPH_H, 0), dtype=bool)
    return np.kron(mask, np.ones((scale, scale), dtype=bool))


def label_band(labels, widths, gap, ink=1.0, paper=0.05):
    """A band above panels ``widths`` wide separated by ``gap`` columns, each panel's label
    centred over it (cut to the panel's width), as linear RGB."""
    scale = max(1, min(widths) // 160 + 1)
    pad = 2 * scale
    height = GLYPH_H * scale + 2 * pad
    band = np.full((height, sum(widths) + gap * (len(widths) - 1), 3), paper, dtype=np.float32)
    x = 0
    for text, w in zip(labels, widths, strict=True):
        mask = text_mask(text, scale)[:, : max(w - 2, 0)]
        left = x + (w - mask.shape[1]) // 2
        band[pad : pad + mask.shape[0], left : left + mask.shape[1]][mask] = ink
        x += w + gap
    return band


def srgb_to_linear(c):
    """The sRGB transfer function inverted (IEC 61966-2-1), for values in 0..1."""
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def make_images(reference, raytree_runs, labels=("Cycles", "calibrated A", "paper A")):
    """Cycles | calibrated A | paper A side by side (linear), the same with ``labels`` drawn
    above each ("labelled": the PNG and Blender's image), and |calibrated A - Cycles|."""
    get = {(r["shading"], r["algorithm"]): r["image"] for r in raytree_runs}
    cal, pap = get[("calibrated", "A")], get[("paper", "A")]
    h = reference.shape[0]
    gap = np.full((h, 2, 3), 0.5, dtype=np.float32)
    side = np.concatenate([reference, gap, cal, gap, pap], axis=1).astype(np.float32)
    w = reference.shape[1]
    band = label_band(labels, [w, cal.shape[1], pap.shape[1]], gap.shape[1])
    labelled = np.concatenate([band, side], axis=0)
    diff = np.abs(cal.astype(np.float64) - reference).max(axis=-1)
    scale = float(max(diff.max(), 1e-12))
    heat = compare.heat_map(diff, scale)
    # The heat map as linear values, so that Blender's sRGB display shows the PNG's colours.
    linear = srgb_to_linear(heat / 255.0).astype(np.float32)
    return {
        "side_by_side": side,
        "labelled": labelled,
        "difference": heat,
        "difference_linear": linear,
        "scale": scale,
    }


def finite(value):
    """JSON has no NaN or infinity (a PSNR of identical images, a measure of no pixels): null."""
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def write_report(results, images, out_dir):
    """The report's files in ``out_dir`` (made if missing); a CompareError if it cannot be."""
    try:
        os.makedirs(out_dir, exist_ok=True)
        io = imageio
        io.write_bytes(
            os.path.join(out_dir, "side_by_side.png"),
            io.png_bytes(io.to_8bit(images.get("labelled", images["side_by_side"]))),
        )
        io.write_bytes(os.path.join(out_dir, "difference.png"), io.png_bytes(images["difference"]))
        results["difference_scale"] = images["scale"]
        if plot_error_vs_time(results, os.path.join(out_dir, "error_vs_time.png")):
            results["plot"] = "error_vs_time.png"
        text = json.dumps(finite(results), indent=2, allow_nan=False) + "\n"
        io.write_bytes(os.path.join(out_dir, "results.json"), text.encode())
        io.write_bytes(os.path.join(out_dir, "report.md"), report_markdown(results).encode())
    except OSError as exc:
        raise CompareError(f"cannot write to '{out_dir}': {exc.strerror or exc}") from None


# ---------------------------------------------------------------- the plot


def _plot_cycles(ax, cyc, key):
    errors = [r["errors_without_edges"][key] for r in cyc]
    seconds = [r["seconds"] for r in cyc]
    ax.plot(seconds, errors, "o-", color="tab:blue", label="Cycles (samples per pixel)")
    for r, t, e in zip(cyc, seconds, errors, strict=True):
        ax.annotate(
            str(r["samples"]), (t, e), textcoords="offset points", xytext=(4, 4), fontsize=8
        )


def _plot_raytree(ax, runs, key):
    marks = {"A": "s", f"B n={MESH}": "^"}
    colours = {"calibrated": "tab:green", "paper": "tab:red"}
    for r in runs:
        ax.plot(
            r["seconds"],
            max(r["errors_without_edges"][key], 1e-12),
            marks.get(r["algorithm"], "D"),
            color=colours[r["shading"]],
            markersize=8,
            label=f"RayTree {r['shading']} {r['algorithm']}",
        )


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
    _plot_cycles(ax, results["cycles"], key)
    _plot_raytree(ax, results["raytree"], key)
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


# ---------------------------------------------------------------- report.md


def _table(results):
    lines = [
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
    return lines


def _verdict(results):
    t = results["targets"]
    lines = [
        "## Targets",
        "",
        f"- calibrated A, relative MSE with silhouettes masked: "
        f"{t['calibrated_A_rel_mse_without_edges']:.4%} (target <= 1%): "
        f"{'met' if t['rel_mse_met'] else 'NOT met'}.",
        "",
        "Each RayTree run against the converged reference, and Cycles' error after the same "
        "wall time (interpolated log-log along its curve; errors within "
        f"x{TIE_FACTOR:g} of each other are a tie; before Cycles' first image there is "
        "nothing to compare with):",
        "",
    ]
    lines += [f"- {text}." for text in verdict_lines(results)[1:]]
    return lines


def report_markdown(results):
    img = results["image"]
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
        *_table(results),
        "",
        *_verdict(results),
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
