"""The paper's Tables 1, 2 and 3 (da Cunha & Freitas 1987) measured on this renderer
(scripts/paper_tables.py is its command line).

Each scene of blend_samples/paper_scene_<k>.json (analysis/paper_scenes.py) is rendered at
1024x768 times a scale with Algorithm A and with Algorithm B (n = 4); the report holds beside
the paper's numbers: Table 3 (A's and B's primary rays and seconds, rays_A/rays_B, T_A/T_B),
the growth of A's time with polygons, lights and depth, Table 2 (scene 4's phases as shares of
the total) and the analogue of Table 1 (A's and B's colours at eight pixels of one scene and
their difference in %).

"Rays" are primary rays, as in the paper (its rays_B is rays_A / 4 rounded up, in every row):
for A one per pixel where a polygon is seen, for B the corner rays of the cells plus the pixels
B traces one by one. Seconds are this machine's wall-clock time of one render each (the fastest
of ``repeat`` renders); only the ratios measured in the same run are comparable with the
paper's Burroughs A10F. What matches the paper and what does not: docs/paper-tables.md.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np

from ..algorithms.primary import primary_visibility
from ..algorithms.render import render
from ..errors import SceneError
from ..geometry.scene import load_scene
from ..io.cliutil import UsageError
from ..io.imageio import write_array, write_image, write_text
from .paper_scenes import HEIGHT, TABLE3, WIDTH, light_kinds, polygon_count, scene_numbers

MESH = 4  # the paper's n: B shoots one ray for every four of A
# Table 2 (scene 4), seconds of A and B per phase, named as the core's stats name them.
TABLE2_SCENE = 4
TABLE2 = {
    "shooting_rays": (1998.55, 835.78),
    "intersections_colour_shadows": (1608.15, 388.56),
    "reflected_transmitted_contribution": (16.42, 3.22),
    "total": (3623.12, 1227.56),
}
PHASE_LABELS = {
    "shooting_rays": "shooting rays",
    "intersections_colour_shadows": "intersections + partial colour + shadows",
    "reflected_transmitted_contribution": "reflected/transmitted contribution",
}
# Table 1: A's and B's colours at eight pixels of one (unnamed) scene.
TABLE1 = [
    (0.29674, 0.29674, 0.0),
    (0.30375, 0.30375, 0.0),
    (0.29830, 0.29830, 0.0),
    (0.30172, 0.30172, 0.0),
    (0.29899, 0.29911, 0.04014),
    (0.30063, 0.30075, 0.03992),
    (0.30232, 0.30240, 0.02646),
    (0.29739, 0.29746, 0.02354),
]
DEFAULT_TABLE1_SCENE = 1


def paper_row(k: int) -> dict:
    polygons, depth, lights, rays_a, t_a, rays_b, t_b = TABLE3[k]
    return {
        "polygons": polygons,
        "depth": depth,
        "lights": dict(lights),
        "rays_A": rays_a,
        "seconds_A": t_a,
        "rays_B": rays_b,
        "seconds_B": t_b,
        "rays_ratio": rays_a / rays_b,
        "time_ratio": t_a / t_b,
    }


def image_size(scale: float) -> tuple[int, int]:
    return max(1, round(WIDTH * scale)), max(1, round(HEIGHT * scale))


def scaled_scene(path: str, scale: float) -> dict:
    """The scene JSON of ``path`` with its image scaled (the field of view kept)."""
    with open(path, encoding="utf-8") as fh:
        try:
            data = json.load(fh)
        except json.JSONDecodeError as exc:
            raise UsageError(f"{path}: line {exc.lineno}: not JSON ({exc.msg})") from None
    if not isinstance(data, dict) or not isinstance(data.get("camera"), dict):
        raise UsageError(f"{path}: not a RayTree scene (no camera)")
    data["camera"]["width"], data["camera"]["height"] = image_size(scale)
    return data


def table1_pixels(scene, ids: np.ndarray, n: int = MESH):
    """Eight pixels in the manner of the paper's Table 1: the four corners and the four inner
    pixels of one n x n cell of B lying wholly on one polygon. The paper's eight colours are
    nearly equal, so its cell lay on a plain surface: the polygon is the one seen at the most
    pixels among those neither transparent nor mirrors (kt = 0, ks < 0.5; any polygon if there
    is none), and of its whole cells the one nearest the image's centre. None if no cell is
    whole.

    ``ids`` are the internal polygon indices seen at each pixel (primary visibility)."""
    H, W = ids.shape
    mats = scene.materials
    mat = scene.polygons.material
    plain = (mats.kt[mat] == 0) & (mats.ks[mat] < 0.5)
    counts = np.bincount(ids[ids >= 0], minlength=len(scene.polygons))
    if not counts.any():
        return None
    p = int(np.where(plain, counts, -1).argmax()) if counts[plain].any() else int(counts.argmax())
    r0, r1, c0, c1 = (int(v[p]) for v in scene.camera.envelopes(scene.polygons))
    # B's cells of polygon p start at its envelope's first line and column (algorithm_b.py).
    ys = np.arange(r0, r1 - n + 2, n)
    xs = np.arange(c0, c1 - n + 2, n)
    if len(ys) == 0 or len(xs) == 0:
        return None
    mine = (ids == p).astype(np.int64)
    integral = np.zeros((H + 1, W + 1), dtype=np.int64)
    integral[1:, 1:] = mine.cumsum(0).cumsum(1)
    y0, x0 = np.meshgrid(ys, xs, indexing="ij")
    count = (
        integral[y0 + n, x0 + n] - integral[y0, x0 + n] - integral[y0 + n, x0] + integral[y0, x0]
    )
    whole = count == n * n
    if not whole.any():
        return None
    dist = (y0 + (n - 1) / 2 - (H - 1) / 2) ** 2 + (x0 + (n - 1) / 2 - (W - 1) / 2) ** 2
    dist = np.where(whole, dist, np.inf)
    i, j = np.unravel_index(int(dist.argmin()), dist.shape)
    y, x = int(y0[i, j]), int(x0[i, j])
    m = n // 2
    corners = [(y, x), (y, x + n - 1), (y + n - 1, x), (y + n - 1, x + n - 1)]
    inner = [(y + m - 1, x + m - 1), (y + m - 1, x + m), (y + m, x + m - 1), (y + m, x + m)]
    return corners + inner


def image_difference(a: np.ndarray, b: np.ndarray, covered: np.ndarray) -> dict:
    """|A - B| relative to B, in %, of the channel mean over the covered pixels: how far the
    eight pixels of Table 1 speak for the whole image."""
    ga, gb = a[covered].mean(axis=-1), b[covered].mean(axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.where(gb > 0, 100 * np.abs(ga - gb) / gb, np.where(ga > 0, np.inf, 0.0))
    if len(d) == 0:
        return {"pixels": 0}
    return {
        "pixels": int(len(d)),
        "median_percent": float(np.median(d)),
        "p90_percent": float(np.percentile(d, 90)),
        "max_percent": float(d.max()),
        "share_within_0_04_percent": float(np.mean(d <= 0.04)),
    }


def run_scene(scene, repeat: int = 1) -> dict:
    """Renders one Scene with A and with B (n = MESH), A and B alternately ``repeat`` times;
    keeps each algorithm's fastest render (the one least disturbed by other work). B with the
    paper's cells, one polygon each (the tables are the paper's)."""
    scene = dataclasses.replace(scene, coherence="polygon")
    best: dict = {}
    for _ in range(repeat):
        for algo in ("A", "B"):
            res = render(scene, algo, mesh=MESH)
            if (
                algo not in best
                or res.stats["seconds"]["total"] < best[algo].stats["seconds"]["total"]
            ):
                best[algo] = res
    return {"scene": scene, **best}


def _measured(k: int, data: dict, runs: dict) -> dict:
    a, b = runs["A"].stats, runs["B"].stats
    rays_a, rays_b = a["rays"]["primary"], b["rays"]["primary"]
    t_a, t_b = a["seconds"]["total"], b["seconds"]["total"]
    return {
        "polygons": polygon_count(data),
        "depth": data["max_depth"],
        "lights": light_kinds(data),
        "rays_A": rays_a,
        "rays_B": rays_b,
        "rays_total_A": a["rays"]["total"],
        "rays_total_B": b["rays"]["total"],
        "pixels_traced_exactly_B": b.get("pixels_traced_exactly", 0),
        "cells_B": b.get("cells", 0),
        "corner_rays_off_polygon_B": b.get("corner_rays_off_polygon", 0),
        "seconds_A": t_a,
        "seconds_B": t_b,
        "rays_ratio": rays_a / rays_b if rays_b else None,
        "time_ratio": t_a / t_b if t_b else None,
        "phases_A": dict(a["seconds"]),
        "phases_B": dict(b["seconds"]),
    }


def table2(row: dict) -> list[dict]:
    out = []
    for phase, (pa, pb) in TABLE2.items():
        ma, mb = row["phases_A"][phase], row["phases_B"][phase]
        out.append(
            {
                "phase": phase,
                "label": PHASE_LABELS.get(phase, phase),
                "paper_seconds_A": pa,
                "paper_seconds_B": pb,
                "paper_share_A": pa / TABLE2["total"][0],
                "paper_share_B": pb / TABLE2["total"][1],
                "seconds_A": ma,
                "seconds_B": mb,
                "share_A": ma / row["phases_A"]["total"],
                "share_B": mb / row["phases_B"]["total"],
            }
        )
    return out


def table1(k: int, runs: dict) -> dict:
    scene = runs["scene"]
    ids, _ = primary_visibility(scene)
    pixels = table1_pixels(scene, ids)
    ia, ib = runs["A"].image.astype(np.float64), runs["B"].image.astype(np.float64)
    out = {"scene": k, "mesh": MESH, "pixels": [], "image": image_difference(ia, ib, ids >= 0)}
    if pixels is None:
        out["note"] = f"no {MESH} x {MESH} cell lies wholly on one polygon at this scale"
        return out
    out["polygon"] = int(scene.polygons.face_id[ids[pixels[0]]])
    for i, (r, c) in enumerate(pixels):
        # The paper prints one number per pixel: the mean of the three channels here.
        ga, gb = float(ia[r, c].mean()), float(ib[r, c].mean())
        out["pixels"].append(
            {
                "row": r,
                "col": c,
                "kind": "corner" if i < 4 else "inner",
                "A": ga,
                "B": gb,
                "A_rgb": [float(v) for v in ia[r, c]],
                "B_rgb": [float(v) for v in ib[r, c]],
                # "the differences of A's colours relative to B's" (section 4.2)
                "difference_percent": 100 * abs(ga - gb) / gb if gb else None,
            }
        )
    return out


def growth(rows: dict) -> list[dict]:
    """Ratios of A's and B's times between scenes that differ in one thing."""
    pairs = [
        (7, 4, "three points instead of a point and a spot"),
        (8, 7, "one more level of the ray tree"),
    ]
    out = []
    for hi, lo, what in pairs:
        if hi in rows and lo in rows:
            p_hi, p_lo = paper_row(hi), paper_row(lo)
            out.append(
                {
                    "scenes": [hi, lo],
                    "what": what,
                    "paper_A": p_hi["seconds_A"] / p_lo["seconds_A"],
                    "paper_B": p_hi["seconds_B"] / p_lo["seconds_B"],
                    "A": rows[hi]["seconds_A"] / rows[lo]["seconds_A"],
                    "B": rows[hi]["seconds_B"] / rows[lo]["seconds_B"],
                }
            )
    return out


def _load_all(scale: float, scenes: list[int], scenes_dir: str):
    """Every scene is read and checked before the first render: a bad one stops the run at
    once. The scene dicts (scaled) and the loaded Scenes, by number."""
    datas = {k: scaled_scene(scene_path(scenes_dir, k), scale) for k in scenes}
    loaded = {}
    for k, d in datas.items():
        try:
            loaded[k] = load_scene(d)
        except SceneError as exc:
            raise exc.with_source(scene_path(scenes_dir, k)) from None
    return datas, loaded


def build_report(
    scale: float,
    scenes: list[int],
    table1_scene: int,
    scenes_dir: str,
    out: str,
    repeat: int = 1,
    log=None,
):
    """Renders ``scenes`` and returns the report (what paper_tables.json holds); writes each
    scene's images and A's polygon ids into ``out``. ``log(message)`` hears of each scene."""
    width, height = image_size(scale)
    report = {
        "image": {"width": width, "height": height, "scale": scale},
        "repeat": repeat,
        "mesh": MESH,
        "scenes": {},
        "growth": [],
        "table2": None,
        "table1": None,
    }
    rows = {}
    datas, loaded = _load_all(scale, scenes, scenes_dir)
    os.makedirs(out, exist_ok=True)
    for k in scenes:
        data = datas[k]
        if log is not None:
            log(f"scene {k} ({width}x{height}) ...")
        runs = run_scene(loaded[k], repeat)
        rows[k] = _measured(k, data, runs)
        report["scenes"][str(k)] = {"paper": paper_row(k), "measured": rows[k]}
        write_image(os.path.join(out, f"scene_{k}_A.png"), runs["A"].image)
        write_image(os.path.join(out, f"scene_{k}_B.png"), runs["B"].image)
        write_array(os.path.join(out, f"scene_{k}_polygon_ids.npy"), runs["A"].polygon_ids)
        if k == TABLE2_SCENE:
            report["table2"] = table2(rows[k])
        if k == table1_scene:
            report["table1"] = table1(k, runs)
    report["growth"] = growth(rows)
    return report


# ---------------------------------------------------------------- Markdown


# ---------------------------------------------------------------- Markdown


def _lights(kinds: dict) -> str:
    return " + ".join(f"{v} {t}" for t, v in sorted(kinds.items()))


def _f(v, fmt):
    return "-" if v is None else format(v, fmt)


def _table3_lines(report: dict, s2: float) -> list[str]:
    lines = [
        "## Table 3",
        "",
        "| scene | polygons | depth | lights | rays A paper (x s^2) | rays A | rays B paper "
        "(x s^2) | rays B | rays A/B paper | rays A/B | T_A paper s | T_A s | T_B paper s "
        "| T_B s | T_A/T_B paper | T_A/T_B |",
        "|" + "---|" * 16,
    ]
    for k, entry in report["scenes"].items():
        p, m = entry["paper"], entry["measured"]
        lines.append(
            f"| {k} | {m['polygons']} | {m['depth']} | {_lights(m['lights'])} "
            f"| {p['rays_A'] * s2:.0f} | {m['rays_A']} | {p['rays_B'] * s2:.0f} | {m['rays_B']} "
            f"| {p['rays_ratio']:.3f} | {_f(m['rays_ratio'], '.3f')} "
            f"| {p['seconds_A']:.2f} | {m['seconds_A']:.3f} | {p['seconds_B']:.2f} "
            f"| {m['seconds_B']:.3f} | {p['time_ratio']:.2f} | {_f(m['time_ratio'], '.2f')} |"
        )
    return lines


def _rays_lines(report: dict) -> list[str]:
    lines = [
        "",
        "Where B's rays go (the paper's rays_B is rays_A / 4 in every row):",
        "",
        "| scene | rays A | rays A / 4 | B's cells | rays B | of which corners off the polygon "
        "| pixels B traced one by one | all rays A (with secondary and shadow) | all rays B |",
        "|" + "---|" * 9,
    ]
    for k, entry in report["scenes"].items():
        m = entry["measured"]
        lines.append(
            f"| {k} | {m['rays_A']} | {m['rays_A'] / 4:.0f} | {m['cells_B']} | {m['rays_B']} "
            f"| {m['corner_rays_off_polygon_B']} | {m['pixels_traced_exactly_B']} "
            f"| {m['rays_total_A']} | {m['rays_total_B']} |"
        )
    return lines


def _growth_lines(report: dict) -> list[str]:
    lines = [
        "",
        "Time per primary ray of A (how time grows with polygons and lights):",
        "",
        "| scene | polygons | lights | paper ms/ray | ours ms/ray |",
        "|---|---|---|---|---|",
    ]
    for k, entry in report["scenes"].items():
        p, m = entry["paper"], entry["measured"]
        ours = 1000 * m["seconds_A"] / m["rays_A"] if m["rays_A"] else None
        lines.append(
            f"| {k} | {m['polygons']} | {_lights(m['lights'])} "
            f"| {1000 * p['seconds_A'] / p['rays_A']:.2f} | {_f(ours, '.4f')} |"
        )
    if report["growth"]:
        lines += [
            "",
            "| time ratio | changes | paper A | ours A | paper B | ours B |",
            "|---|---|---|---|---|---|",
        ]
        for g in report["growth"]:
            hi, lo = g["scenes"]
            lines.append(
                f"| T(scene {hi}) / T(scene {lo}) | {g['what']} | {g['paper_A']:.2f} "
                f"| {g['A']:.2f} | {g['paper_B']:.2f} | {g['B']:.2f} |"
            )
    return lines


def _table2_lines(report: dict) -> list[str]:
    if not report["table2"]:
        return []
    lines = [
        "",
        f"## Table 2 (scene {TABLE2_SCENE}): phases as shares of the total",
        "",
        "| phase | paper A s | paper A | ours A s | ours A | paper B s | paper B | ours B s "
        "| ours B |",
        "|" + "---|" * 9,
    ]
    for r in report["table2"]:
        lines.append(
            f"| {r['label']} | {r['paper_seconds_A']:.2f} | {100 * r['paper_share_A']:.1f}% "
            f"| {r['seconds_A']:.3f} | {100 * r['share_A']:.1f}% "
            f"| {r['paper_seconds_B']:.2f} | {100 * r['paper_share_B']:.1f}% "
            f"| {r['seconds_B']:.3f} | {100 * r['share_B']:.1f}% |"
        )
    return lines


def _table1_lines(t1: dict | None) -> list[str]:
    if not t1:
        return []
    lines = ["", f"## Table 1 (scene {t1['scene']}): A's and B's colours at eight pixels", ""]
    if not t1["pixels"]:
        lines.append(f"Not measured: {t1['note']}.")
    else:
        lines += [
            f"One {t1['mesh']} x {t1['mesh']} cell of B on polygon {t1['polygon']} (the "
            "largest plain polygon, neither glass nor mirror; its whole cell nearest the "
            "image's centre): its four corners (traced by B) and its four inner pixels "
            "(blended). Colour: the mean of the three linear channels; difference relative "
            "to B, as in the paper.",
            "",
            "| pixel (row, col) | kind | A | B | difference % | paper A | paper B | paper % |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for px, (pa, pb, pd) in zip(t1["pixels"], TABLE1, strict=True):
            lines.append(
                f"| ({px['row']}, {px['col']}) | {px['kind']} | {px['A']:.5f} "
                f"| {px['B']:.5f} | {_f(px['difference_percent'], '.5f')} "
                f"| {pa:.5f} | {pb:.5f} | {pd:.5f} |"
            )
    im = t1["image"]
    if im.get("pixels"):
        lines += [
            "",
            f"Over all {im['pixels']} covered pixels of the scene: median difference "
            f"{im['median_percent']:.3f}%, 90th percentile {im['p90_percent']:.2f}%, largest "
            f"{im['max_percent']:.1f}%; {100 * im['share_within_0_04_percent']:.1f}% of the "
            "pixels within the paper's 0.04%.",
        ]
    return lines


def to_markdown(report: dict) -> str:
    img = report["image"]
    s2 = img["scale"] ** 2
    lines = [
        "# The paper's Tables 1-3 on RayTree",
        "",
        f"Images {img['width']} x {img['height']} (1024 x 768 x {img['scale']:g}); B with "
        f"n = {report['mesh']}. Rays are primary rays; the paper's ray counts are at "
        f"1024 x 768, so beside ours they are scaled by {s2:g} (scale squared). Seconds: the "
        f"fastest of {report['repeat']} render(s) each on this machine; compare the ratios, "
        "not the seconds.",
        "",
    ]
    lines += _table3_lines(report, s2) + _rays_lines(report) + _growth_lines(report)
    lines += _table2_lines(report) + _table1_lines(report["table1"])
    return "\n".join(lines) + "\n"


def write_report(report: dict, out: str) -> str:
    """paper_tables.json and paper_tables.md in ``out``; returns the Markdown."""
    md = to_markdown(report)
    write_text(os.path.join(out, "paper_tables.json"), json.dumps(report, indent=1))
    write_text(os.path.join(out, "paper_tables.md"), md)
    return md


def scene_path(scenes_dir: str, k: int) -> str:
    return os.path.join(scenes_dir, f"paper_scene_{k}.json")


def check_options(scale, repeat, scenes_text, table1_scene, scenes_dir) -> list[int]:
    """The scene numbers to run; UsageError for options that cannot give a report."""
    if not (0 < scale <= 2) or not np.isfinite(scale):
        raise UsageError(f"--scale: {scale} is not in (0, 2]")
    if min(image_size(scale)) < MESH:
        raise UsageError(f"--scale: {scale} gives an image smaller than one cell")
    if repeat < 1:
        raise UsageError(f"--repeat: {repeat} is not a whole number >= 1")
    scenes = scene_numbers(scenes_text)
    if table1_scene not in TABLE3:
        raise UsageError(f"--table1-scene: there is no scene {table1_scene} (1 to 8)")
    for k in scenes:
        path = scene_path(scenes_dir, k)
        if not os.path.isfile(path):
            raise UsageError(f"{path}: no such file (run scripts/make_paper_scenes.py)")
    return scenes
