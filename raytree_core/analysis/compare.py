"""Mesh-size comparison: error against run time of B and adaptive B for several n, against A.

``compare_mesh_sizes(scene, sizes, out_dir)`` renders A once, then B and B-adaptive for each n,
and measures each render's wall time and rays and its error against A (metrics.py). With an
``out_dir`` it writes ``results.json`` (one record per render), ``report.md`` (a table like the
paper's Table 3 with the errors, and the analogue of its Table 1), a difference heat map per
render, and, when given a ``plot`` function (scripts/compare_mesh_sizes.py passes one made with
matplotlib), ``error_vs_time.png``. numpy and the standard library only, so Blender's Python can
run it too.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from ..algorithms.render import render
from ..geometry.scene import Scene, load_scene
from ..io.imageio import png_bytes, write_bytes
from .metrics import image_errors, silhouette_band

DEFAULT_SIZES = (2, 3, 4, 5, 6, 7, 8)


def heat_map(diff: np.ndarray, scale: float) -> np.ndarray:
    """|difference| (H, W) as an 8-bit RGB heat map: black (0) to red, yellow, white (scale),
    on a square-root scale, so that differences a hundredth of the largest still show (at a
    tenth of the way to white) next to the few large ones at silhouettes."""
    x = np.sqrt(np.clip(diff / scale if scale > 0 else np.zeros_like(diff), 0, 1))
    r = np.clip(3 * x, 0, 1)
    g = np.clip(3 * x - 1, 0, 1)
    b = np.clip(3 * x - 2, 0, 1)
    return np.round(np.stack([r, g, b], axis=-1) * 255).astype(np.uint8)


def table1_pixels(scene, face_ids: np.ndarray, n: int, count: int = 8) -> list[tuple[int, int]]:
    """Pixels as the paper's Table 1 seems to take them: inside a polygon, away from its edges,
    and (for n > 2) strictly inside one of B's cells, so interpolated by B rather than traced;
    spread evenly over the image. B's cells start at each polygon's envelope (algorithm_b.py),
    so the cell of a pixel follows from the polygon seen there."""
    H, W = face_ids.shape
    ok = (face_ids >= 0) & ~silhouette_band(face_ids, width=2)
    rows, cols = np.mgrid[0:H, 0:W]
    polys = scene.polygons
    if n > 2 and len(polys):
        internal = np.full(int(max(polys.face_id.max(), face_ids.max())) + 1, -1)
        internal[polys.face_id] = np.arange(len(polys))
        p = internal[np.maximum(face_ids, 0)]
        ok &= p >= 0
        p = np.maximum(p, 0)
        r0, r1, c0, c1 = scene.camera.envelopes(polys)
        y0 = r0[p] + (rows - r0[p]) // n * n
        x0 = c0[p] + (cols - c0[p]) // n * n
        y1 = np.minimum(y0 + n - 1, r1[p])
        x1 = np.minimum(x0 + n - 1, c1[p])
        ok &= (rows > y0) & (rows < y1) & (cols > x0) & (cols < x1)
    flat = np.flatnonzero(ok)
    if len(flat) == 0:
        return []
    pick = flat[np.linspace(0, len(flat) - 1, min(count, len(flat))).astype(int)]
    return [(int(r), int(c)) for r, c in zip(*np.divmod(pick, W), strict=True)]


def compare_mesh_sizes(
    scene,
    sizes=DEFAULT_SIZES,
    out_dir=None,
    adaptive=True,
    repeats=1,
    plot=None,
    progress=None,
    table1_mesh=4,
    on_result=None,
    cancel=None,
    search=None,
) -> dict:
    """Renders A, then B (and B-adaptive) for each n in ``sizes``; returns the results dict.

    ``on_result(algorithm, n, result)``, when given, receives each render (the Blender add-on
    keeps its image); ``cancel()`` is polled by every render (RenderCancelled). ``search``
    ("octree": A is then C and B is D, render()'s option) is every render's search."""
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    sizes = [int(n) for n in sizes]
    for n in sizes:
        if n < 1:
            raise ValueError(f"mesh sizes must be >= 1, got {n}")
    runs = [("B", n) for n in sizes] + ([("B-adaptive", n) for n in sizes] if adaptive else [])
    configs = [("A", 1)] + runs
    rounds = max(1, int(repeats))
    total = rounds * len(configs)

    def step(k, what):
        if progress is not None:
            progress(k / total, what)

    first, best = _timed_rounds(scene, configs, rounds, step, on_result, cancel, search)
    ref, t_ref = first["A", 1], best["A", 1]
    band = silhouette_band(ref.polygon_ids)
    records = [_record(alg, n, first[alg, n], best[alg, n], ref, t_ref, band) for alg, n in configs]
    images = {key: first[key].image for key in runs}
    t1_mesh = table1_mesh if ("B", table1_mesh) in images else (sizes[0] if sizes else None)
    table1 = [] if t1_mesh is None else _table1(scene, ref, images[("B", t1_mesh)], t1_mesh)
    results = {
        "scene": scene.source,
        "image": {"width": scene.camera.width, "height": scene.camera.height},
        "polygons": len(scene.polygons),
        "lights": len(scene.lights),
        "max_depth": scene.max_depth,
        "sizes": sizes,
        "repeats": repeats,
        "search": search or "brute force",
        "records": records,
        "table1": {"mesh": t1_mesh, "pixels": table1},
    }
    if out_dir is not None:
        _write(results, out_dir, ref, images, plot)
    step(total, "done")
    return results


def _timed_rounds(scene, configs, rounds, step, on_result, cancel=None, search=None):
    """Each render's time is its best over ``rounds`` runs, taken in rounds (A, every B, then
    again): a slow spell of the machine then touches every render alike instead of all the
    runs of one, so the ratios between them hold steadier. The results kept are those of the
    first round (the renders are deterministic)."""
    first, best = {}, {}
    for r in range(rounds):
        for k, (alg, n) in enumerate(configs):
            step(r * len(configs) + k, f"{alg} n={n}" + (f", run {r + 1}" if rounds > 1 else ""))
            t0 = time.perf_counter()
            res = render(scene, algorithm=alg, mesh=n, cancel=cancel, search=search)
            best[alg, n] = min(best.get((alg, n), np.inf), time.perf_counter() - t0)
            if r == 0:
                first[alg, n] = res
                if on_result is not None:
                    on_result(alg, n, res)
    return first, best


def _table1(scene, ref, b_img, mesh) -> list[dict]:
    """A's and B's colours (mean of RGB) at the pixels of ``table1_pixels``, as the paper's
    Table 1, with their difference relative to A in %."""
    out = []
    for r, c in table1_pixels(scene, ref.polygon_ids, mesh):
        a_val = float(ref.image[r, c].mean())
        b_val = float(b_img[r, c].mean())
        pct = abs(a_val - b_val) / a_val * 100 if a_val > 0 else 0.0
        out.append({"pixel": [r, c], "A": a_val, "B": b_val, "difference_pct": pct})
    return out


def _record(alg, n, res, seconds, ref, t_ref, band) -> dict:
    rays = res.stats["rays"]
    return {
        "algorithm": alg,
        "mesh": n,
        "seconds": seconds,
        "speedup": t_ref / seconds if seconds > 0 else float("inf"),
        "rays": dict(rays),
        "ray_ratio": ref.stats["rays"]["primary"] / max(1, rays["primary"]),
        "errors": image_errors(res.image, ref.image),
        "errors_without_edges": image_errors(res.image, ref.image, ~band),
        "phases": res.stats["seconds"],
    }


def _name(alg, n):
    return f"{alg.replace('-adaptive', '_adaptive')}_n{n}"


def _write(results, out_dir, ref, images, plot):
    os.makedirs(out_dir, exist_ok=True)
    diffs = {key: np.abs(img - ref.image).max(axis=-1) for key, img in images.items()}
    scale = max((float(d.max()) for d in diffs.values()), default=0.0)
    for (alg, n), d in diffs.items():
        path = os.path.join(out_dir, f"diff_{_name(alg, n)}.png")
        write_bytes(path, png_bytes(heat_map(d, scale)))
    for rec in results["records"]:
        if rec["algorithm"] != "A":
            rec["heat_map"] = f"diff_{_name(rec['algorithm'], rec['mesh'])}.png"
    results["heat_map_scale"] = scale
    if plot is not None:
        plot(results, os.path.join(out_dir, "error_vs_time.png"))
        results["plot"] = "error_vs_time.png"
    write_bytes(
        os.path.join(out_dir, "results.json"), (json.dumps(results, indent=2) + "\n").encode()
    )
    write_bytes(os.path.join(out_dir, "report.md"), report_markdown(results).encode())


def report_markdown(results: dict) -> str:
    img = results["image"]
    lines = [
        "# Mesh-size comparison: error against run time",
        "",
        f"Scene `{results['scene']}`: {img['width']}x{img['height']}, {results['polygons']} "
        f"polygons, {results['lights']} lights, tree depth {results['max_depth']}. "
        f"Errors against A on linear values; times are the best of {results['repeats']} run(s) "
        "measured in this one run."
        + (" Over the octree: A is C, B is D." if results.get("search") == "octree" else ""),
        "",
        "| algorithm | n | primary rays | total rays | rays_A/rays | seconds | T_A/T | mean abs "
        "| RMSE | rel. MSE | max | p99 | > 4/255 | PSNR dB |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results["records"]:
        e = r["errors"]
        lines.append(
            f"| {r['algorithm']} | {r['mesh']} | {r['rays']['primary']} | {r['rays']['total']} "
            f"| {r['ray_ratio']:.2f} | {r['seconds']:.3f} | {r['speedup']:.2f} "
            f"| {e['mean_abs']:.2e} | {e['rmse']:.2e} | {e['rel_mse']:.2e} | {e['max']:.3f} "
            f"| {e['p99']:.3f} | {e['share_visible'] * 100:.2f}% | {e['psnr_db']:.1f} |"
        )
    t1 = results["table1"]
    if t1["pixels"]:
        lines += [
            "",
            f"## Analogue of the paper's Table 1 (A and B with n = {t1['mesh']}, mean of RGB)",
            "",
            "| pixel (row, col) | A | B | difference (%) |",
            "|---|---|---|---|",
        ]
        for p in t1["pixels"]:
            lines.append(
                f"| {p['pixel'][0]}, {p['pixel'][1]} | {p['A']:.5f} | {p['B']:.5f} "
                f"| {p['difference_pct']:.5f} |"
            )
    if "plot" in results:
        lines += ["", f"![error against time]({results['plot']})"]
    return "\n".join(lines) + "\n"
