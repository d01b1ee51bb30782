"""The paper's Tables 1, 2 and 3 (da Cunha & Freitas 1987) measured on this renderer:

    python scripts/paper_tables.py [--scale 0.25] [--out DIR] [--scenes 1,4] [--table1-scene K]
                                   [--repeat N] [--scenes-dir DIR]

renders each scene of blend_samples/paper_scene_<k>.json (made by scripts/make_paper_scenes.py)
at 1024x768 times ``--scale`` with Algorithm A and with Algorithm B (n = 4), and prints beside
the paper's numbers: Table 3 (A's and B's primary rays and seconds, rays_A/rays_B, T_A/T_B),
the growth of A's time with polygons, lights and depth, Table 2 (scene 4's phases as shares of
the total) and the analogue of Table 1 (A's and B's colours at eight pixels of one scene and
their difference in %). Writes DIR/paper_tables.md and DIR/paper_tables.json (default DIR:
out/paper_tables/), and per scene A's and B's images (PNG) and A's polygon ids (.npy), so that
the ray counts can be checked against the covered pixels.

"Rays" are primary rays, as in the paper (its rays_B is rays_A / 4 rounded up, in every row):
for A one per pixel where a polygon is seen, for B the corner rays of the cells plus the pixels
B traces one by one. Seconds are this machine's wall-clock time of one render each (the fastest
of ``--repeat`` renders); only the ratios measured in the same run are comparable with the
paper's Burroughs A10F. What matches the paper and what does not: docs/paper-tables.md.
"""

from __future__ import annotations

import json
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

import numpy as np  # noqa: E402

from raytree_core import SceneError, load_scene, render  # noqa: E402
from raytree_core.io.cli import OneLineParser  # noqa: E402
from raytree_core.io.imageio import write_array, write_image, write_text  # noqa: E402

DEFAULT_SCENES_DIR = os.path.join(REPO, "blend_samples")
DEFAULT_OUT = os.path.join(REPO, "out", "paper_tables")
WIDTH, HEIGHT = 1024, 768
MESH = 4  # the paper's n: B shoots one ray for every four of A

# The paper's Table 3 (../shared/seed/paper-tables.csv): polygons, ART level, lights, then
# (rays, seconds) for A and for B, at 1024 x 768.
TABLE3 = {
    1: (91, 2, {"point": 1, "spot": 1}, 292483, 2557.10, 73121, 858.09),
    2: (102, 2, {"point": 1, "spot": 1}, 247570, 2372.56, 61893, 765.34),
    3: (88, 2, {"point": 1, "spot": 1}, 61094, 637.77, 15274, 219.92),
    4: (648, 2, {"point": 1, "spot": 1}, 38506, 3623.54, 9627, 1228.32),
    5: (5, 2, {"point": 1, "spot": 1}, 189727, 1289.40, 47432, 415.94),
    6: (10, 2, {"point": 1, "spot": 1}, 237923, 1609.03, 59481, 519.04),
    7: (648, 2, {"point": 3}, 38506, 3230.45, 9627, 1113.95),
    8: (648, 3, {"point": 3}, 38506, 6752.31, 9627, 2328.38),
}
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


class UsageError(Exception):
    pass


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


def light_kinds(data: dict) -> dict:
    kinds: dict = {}
    for lt in data.get("lights", []):
        kinds[lt["type"]] = kinds.get(lt["type"], 0) + 1
    return kinds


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
    keeps each algorithm's fastest render (the one least disturbed by other work)."""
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
        "polygons": sum(len(m["faces"]) for m in data["meshes"]),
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
    from raytree_core.algorithms.primary import primary_visibility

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


def build_report(
    scale: float, scenes: list[int], table1_scene: int, scenes_dir: str, out: str, repeat: int = 1
):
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
    # Every scene is read and checked before the first render: a bad one stops the run at once.
    datas = {
        k: scaled_scene(os.path.join(scenes_dir, f"paper_scene_{k}.json"), scale) for k in scenes
    }
    loaded = {}
    for k, d in datas.items():
        try:
            loaded[k] = load_scene(d)
        except SceneError as exc:
            raise exc.with_source(os.path.join(scenes_dir, f"paper_scene_{k}.json")) from None
    os.makedirs(out, exist_ok=True)
    for k in scenes:
        data = datas[k]
        print(f"paper_tables: scene {k} ({width}x{height}) ...", file=sys.stderr, flush=True)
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


def _lights(kinds: dict) -> str:
    return " + ".join(f"{v} {t}" for t, v in sorted(kinds.items()))


def _f(v, fmt):
    return "-" if v is None else format(v, fmt)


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
    lines += [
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
    lines += [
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
    if report["table2"]:
        lines += [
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
    t1 = report["table1"]
    if t1:
        lines += ["", f"## Table 1 (scene {t1['scene']}): A's and B's colours at eight pixels", ""]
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
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------- command line


def parse_scenes(text: str) -> list[int]:
    if not text:
        return list(TABLE3)
    out = []
    for part in text.split(","):
        try:
            k = int(part)
        except ValueError:
            raise UsageError(f"--scenes: '{part}' is not a scene number (1 to 8)") from None
        if k not in TABLE3:
            raise UsageError(f"--scenes: there is no scene {k} in Table 3 (1 to 8)")
        if k not in out:
            out.append(k)
    return out


def main(argv=None) -> int:
    p = OneLineParser(
        description="Render the paper's eight scenes with A and B and print Tables 1-3 beside "
        "the paper's numbers."
    )
    p.add_argument("--scale", type=float, default=1.0, help="image scale (1 = 1024x768)")
    p.add_argument("--out", default=DEFAULT_OUT, help="output folder (default out/paper_tables/)")
    p.add_argument("--scenes", default="", help="comma-separated scene numbers (default all)")
    p.add_argument(
        "--table1-scene",
        type=int,
        default=DEFAULT_TABLE1_SCENE,
        help=f"scene of the Table 1 analogue (default {DEFAULT_TABLE1_SCENE})",
    )
    p.add_argument(
        "--scenes-dir", default=DEFAULT_SCENES_DIR, help="folder of paper_scene_<k>.json"
    )
    p.add_argument(
        "--repeat", type=int, default=1, help="renders per algorithm and scene; the fastest counts"
    )
    args = p.parse_args(argv)
    try:
        if not (0 < args.scale <= 2) or not np.isfinite(args.scale):
            raise UsageError(f"--scale: {args.scale} is not in (0, 2]")
        if min(image_size(args.scale)) < MESH:
            raise UsageError(f"--scale: {args.scale} gives an image smaller than one cell")
        if args.repeat < 1:
            raise UsageError(f"--repeat: {args.repeat} is not a whole number >= 1")
        scenes = parse_scenes(args.scenes)
        if args.table1_scene not in TABLE3:
            raise UsageError(f"--table1-scene: there is no scene {args.table1_scene} (1 to 8)")
        for k in scenes:
            path = os.path.join(args.scenes_dir, f"paper_scene_{k}.json")
            if not os.path.isfile(path):
                raise UsageError(f"{path}: no such file (run scripts/make_paper_scenes.py)")
        report = build_report(
            args.scale, scenes, args.table1_scene, args.scenes_dir, args.out, args.repeat
        )
        md = to_markdown(report)
        write_text(os.path.join(args.out, "paper_tables.json"), json.dumps(report, indent=1))
        write_text(os.path.join(args.out, "paper_tables.md"), md)
        sys.stdout.write(md)
        return 0
    except (UsageError, SceneError) as exc:
        print(f"paper_tables.py: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"paper_tables.py: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
