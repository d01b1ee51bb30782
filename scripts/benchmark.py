"""Speed and scale of RayTree's core, measured on this machine in one run (issue 8).

    .venv/bin/python scripts/benchmark.py [--quick] [--out DIR]

Writes DIR/benchmark.json, DIR/benchmark.md (the tables) and DIR/scaling.png (time per ray
against the polygon count, log-log). Sections:

* scenes: time and rays per second of A, B (n = 4), C and D on the bundled scenes
  (blend_samples/*.json, their own sizes) and the paper's eight scenes (paper_scene_*.json, at
  their 1024x768; missing ones are skipped);
* threshold: C with and without the tree on small scenes, the crossover behind
  octree.MIN_POLYGONS;
* scaling: microseconds per ray for 100, 1,000, 10,000 and 100,000 polygons with the octree (C)
  and without (A). Without the tree 100,000 polygons are measured on a small image only (time
  per ray does not depend on the image size there: each ray tests every polygon), and the line
  through the 1,000 and 10,000 points is extended to 100,000 and labelled as an extrapolation;
* inner loop: ray-polygon pair tests per second (brute force and octree) against a numpy
  roofline measured here: a vectorized multiply-add over arrays of as many elements;
* workers: the same render with 1 and 2 worker processes;
* memory: peak resident memory of a 1920x1080 render of 1,000 polygons, in a fresh process.

Timings are of ``render()`` on a loaded scene (the JSON parse is not counted; C's tree build is).
``--quick`` shrinks every image (and so the run, to under about two minutes); its figures are
for checking the script, the full run's are the ones to quote.
"""

from __future__ import annotations

import glob
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from raytree_core import load_scene, render  # noqa: E402
from raytree_core.accel.brute_force import BruteForce  # noqa: E402
from raytree_core.accel.culling import CullingCounters  # noqa: E402
from raytree_core.accel.octree import MIN_POLYGONS, Octree  # noqa: E402
from raytree_core.geometry.rays import Rays  # noqa: E402
from raytree_core.io.cli import OneLineParser  # noqa: E402

NEVER = 1 << 62  # octree_min_polygons that builds no tree: C as A


def terrain_scene(n_polygons, width=640, height=480, depth=2, lights=2):
    """About ``n_polygons`` polygons: a rolling terrain of triangles (ks = 0.3, so every hit
    spawns a reflected ray) inside a box of five walls, seen from inside, ``lights`` point
    lights. The terrain is a grid of nx x ny quads cut in two triangles (planar)."""
    tri = max(2, n_polygons - 5)
    ny = max(1, int(round(np.sqrt(tri / 2 * 3 / 4))))
    nx = max(1, int(round(tri / 2 / ny)))
    X, Y = np.meshgrid(np.linspace(-8, 8, nx + 1), np.linspace(-6, 6, ny + 1), indexing="xy")
    Z = 0.6 * np.sin(X * 1.3) * np.cos(Y * 1.1) + 0.25 * np.sin(3.1 * X + 2.3 * Y)
    verts = np.stack([X, Y, Z], -1).reshape(-1, 3)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    L = 10.0
    box = [[-L, -L, -2], [L, -L, -2], [L, L, -2], [-L, L, -2]]
    box += [[-L, -L, 8], [L, -L, 8], [L, L, 8], [-L, L, 8]]
    walls = [[0, 3, 2, 1], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]

    def mat(name, color, ks):
        return {"name": name, "color": color, "ka": 0.2, "kd": 0.7, "ks": ks}

    return {
        "format": "raytree-scene",
        "version": 1,
        "camera": {
            "eye": [0, -9.5, 6],
            "look_at": [0, 0, 0],
            "up": [0, 0, 1],
            "fov_deg": 60,
            "width": width,
            "height": height,
        },
        "background": [0.05, 0.05, 0.08],
        "ambient": [0.1, 0.1, 0.1],
        "max_depth": depth,
        "materials": [mat("ground", [0.5, 0.7, 0.4], 0.3), mat("wall", [0.8, 0.7, 0.6], 0.0)],
        "meshes": [
            {"name": "terrain", "vertices": verts.tolist(), "faces": faces.tolist()},
            {"name": "box", "vertices": box, "faces": walls, "material": 1},
        ],
        "lights": [
            {"type": "point", "position": [4 * (-1) ** i, -3 + 2 * i, 6], "intensity": 0.6}
            for i in range(lights)
        ],
    }


def timed(scene, algorithm, **kw):
    t0 = time.perf_counter()
    r = render(scene, algorithm, **kw)
    seconds = time.perf_counter() - t0
    rays = r.stats["rays"]["total"]
    return {
        "algorithm": algorithm,
        "seconds": round(seconds, 3),
        "rays": rays,
        "rays_per_second": round(rays / seconds, 1),
        "us_per_ray": round(1e6 * seconds / max(rays, 1), 3),
        "search": r.stats["search"],
        "polygons": r.stats["polygons"],
        "image": f"{r.stats['image']['width']}x{r.stats['image']['height']}",
        "pairs_tested": r.stats["culling"]["tested"],
    }


def resized(scene_dict, factor):
    d = json.loads(json.dumps(scene_dict))
    cam = d["camera"]
    cam["width"] = max(8, int(cam["width"] * factor))
    cam["height"] = max(6, int(cam["height"] * factor))
    return d


def log(msg):
    print(f"benchmark: {msg}", file=sys.stderr, flush=True)


def bench_scenes(quick):
    rows = []
    paths = sorted(glob.glob(os.path.join(ROOT, "blend_samples", "*.json")))
    for path in paths:
        name = os.path.basename(path)[:-5]
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
        paper = name.startswith("paper_scene_")
        factor = (0.25 if paper else 0.5) if quick else 1.0
        scene = load_scene(resized(data, factor))
        for alg in ("A", "B", "C", "D"):
            row = timed(scene, alg, mesh=4)
            row["scene"] = name
            rows.append(row)
        log(f"scenes: {name} " + " ".join(f"{r['algorithm']} {r['seconds']}s" for r in rows[-4:]))
    return rows


def bench_threshold(quick):
    rows = []
    size = (64, 48) if quick else (128, 96)
    for n in (16, 32, 48, 64, 96, 128, 256, 512):
        scene = load_scene(terrain_scene(n, *size))
        brute = timed(scene, "C", octree_min_polygons=NEVER)
        tree = timed(scene, "C", octree_min_polygons=0)
        rows.append(
            {
                "polygons": len(scene.polygons),
                "image": f"{size[0]}x{size[1]}",
                "brute_seconds": brute["seconds"],
                "octree_seconds": tree["seconds"],
            }
        )
        log(f"threshold: {rows[-1]}")
    return rows


def bench_scaling(quick):
    """Time per ray with and without the octree as the polygon count grows."""
    tree_size = (160, 120) if quick else (640, 480)
    brute_size = {100: (64, 48), 1000: (64, 48), 10000: (32, 24), 100000: (16, 12)}
    if not quick:
        brute_size = {100: (160, 120), 1000: (64, 48), 10000: (32, 24), 100000: (16, 12)}
    rows = []
    for n in (100, 1000, 10000, 100000):
        scene = load_scene(terrain_scene(n, *tree_size))
        row = timed(scene, "C")
        row["with_octree"] = True
        rows.append(row)
        log(f"scaling: {n} C {row['seconds']} s {row['us_per_ray']} us/ray")
        scene = load_scene(terrain_scene(n, *brute_size[n]))
        row = timed(scene, "A")
        row["with_octree"] = False
        rows.append(row)
        log(f"scaling: {n} A {row['seconds']} s {row['us_per_ray']} us/ray ({row['image']})")
    return rows


def bench_inner_loop(quick):
    """Pair tests per second of the searches' inner loops against a numpy multiply-add over
    arrays of as many elements (the roofline: what numpy streams through memory per second)."""
    scene = load_scene(terrain_scene(2000, 32, 24))
    polys = scene.polygons
    rng = np.random.default_rng(0)
    n = 1000 if quick else 4000
    p = rng.integers(0, len(polys), n)
    d = rng.normal(size=(n, 3))
    d[:, 2] = np.abs(d[:, 2])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rays = Rays.make(polys.centroid[p], d, skip=p)
    out = {}
    for name, search in (("brute_force", BruteForce(polys)), ("octree", Octree(polys))):
        c = CullingCounters()
        t0 = time.perf_counter()
        search.intersect(rays, c)
        s = time.perf_counter() - t0
        out[name] = {"pairs": c.tested, "seconds": round(s, 4), "pairs_per_second": c.tested / s}
    pairs = out["brute_force"]["pairs"]
    a, b, c3 = (rng.random(pairs) for _ in range(3))
    res = np.empty(pairs)
    reps = 3
    t0 = time.perf_counter()
    for _ in range(reps):
        np.multiply(a, b, out=res)
        np.add(res, c3, out=res)
    s = (time.perf_counter() - t0) / reps
    out["roofline"] = {"elements": pairs, "seconds": round(s, 4), "per_second": pairs / s}
    for name in ("brute_force", "octree"):
        out[name]["multiply_adds_per_test"] = round(
            out["roofline"]["per_second"] / out[name]["pairs_per_second"], 1
        )
    log(f"inner loop: {out}")
    return out


def bench_workers(quick):
    size = (320, 240) if quick else (640, 480)
    scene = load_scene(terrain_scene(10000, *size))
    # A ratio of two 10 s runs moves by 10-20% with the machine's other work: each is timed
    # twice, alternately, and the faster of each kept (the least disturbed run).
    runs = {1: [], 2: []}
    for _ in range(1 if quick else 2):
        for w in (1, 2):
            runs[w].append(timed(scene, "C", workers=w))
    one, two = (min(runs[w], key=lambda r: r["seconds"]) for w in (1, 2))
    out = {
        "scene": f"terrain 10,000 polygons {size[0]}x{size[1]}, C",
        "one_worker_seconds": one["seconds"],
        "two_workers_seconds": two["seconds"],
        "speedup": round(one["seconds"] / two["seconds"], 3),
        "same_rays": one["rays"] == two["rays"],
    }
    log(f"workers: {out}")
    return out


MEMORY_CHILD = """
import json, resource, sys, time
sys.path.insert(0, {root!r})
sys.path.insert(0, {scripts!r})
from benchmark import terrain_scene
from raytree_core import load_scene, render
scene = load_scene(terrain_scene(1000, {w}, {h}))
t0 = time.perf_counter()
r = render(scene, "C")
s = time.perf_counter() - t0
print(json.dumps({{"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "seconds": s, "rays": r.stats["rays"]["total"]}}))
"""


def bench_memory(quick):
    w, h = (960, 540) if quick else (1920, 1080)
    code = MEMORY_CHILD.format(root=ROOT, scripts=os.path.join(ROOT, "scripts"), w=w, h=h)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1:]}
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["image"] = f"{w}x{h}"
    res["polygons"] = 1000
    log(f"memory: {res}")
    return res


def plot(rows, path):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "matplotlib is not installed: no plot"
    tree = [r for r in rows if r["with_octree"]]
    brute = [r for r in rows if not r["with_octree"]]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.loglog(
        [r["polygons"] for r in tree], [r["us_per_ray"] for r in tree], "o-", label="C (octree)"
    )
    ax.loglog(
        [r["polygons"] for r in brute],
        [r["us_per_ray"] for r in brute],
        "s-",
        label="A (brute force), 100k on a small image",
    )
    by_n = {r["polygons"]: r["us_per_ray"] for r in brute}
    ns = sorted(by_n)
    if len(ns) >= 3:
        # straight line through the 1,000 and 10,000 points, extended: an extrapolation
        x0, x1 = ns[1], ns[2]
        slope = np.log(by_n[x1] / by_n[x0]) / np.log(x1 / x0)
        xe = ns[-1]
        ye = by_n[x1] * (xe / x1) ** slope
        ax.loglog([x1, xe], [by_n[x1], ye], "k:", label=f"A extrapolated (slope {slope:.2f})")
    ax.set_xlabel("polygons")
    ax.set_ylabel("microseconds per ray (whole render)")
    ax.set_title("Time per ray against the polygon count")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return None


def markdown(res) -> str:
    lines = [f"# RayTree benchmark ({'quick' if res['quick'] else 'full'} run)", ""]
    lines.append(f"Machine: {res['machine']}. Load average at start: {res['load_at_start']}.")
    lines.append("")
    lines.append("## Scenes")
    lines.append("")
    lines.append("| scene | image | polygons | A s | B(4) s | C s | D s | A rays/s | C rays/s |")
    lines.append("|---|---|---|---|---|---|---|---|---|")
    by_scene = {}
    for r in res["scenes"]:
        by_scene.setdefault(r["scene"], {})[r["algorithm"]] = r
    for name, d in by_scene.items():
        a = d["A"]
        lines.append(
            f"| {name} | {a['image']} | {a['polygons']} | {d['A']['seconds']} | "
            f"{d['B']['seconds']} | {d['C']['seconds']} ({d['C']['search']}) | "
            f"{d['D']['seconds']} | {d['A']['rays_per_second']:.0f} | "
            f"{d['C']['rays_per_second']:.0f} |"
        )
    lines += ["", "## Threshold (C with and without the tree)", ""]
    lines.append(f"Current octree.MIN_POLYGONS = {MIN_POLYGONS}.")
    lines.append("")
    lines.append("| polygons | image | brute force s | octree s |")
    lines.append("|---|---|---|---|")
    for r in res["threshold"]:
        lines.append(
            f"| {r['polygons']} | {r['image']} | {r['brute_seconds']} | {r['octree_seconds']} |"
        )
    lines += ["", "## Time per ray against the polygon count", ""]
    lines.append("| polygons | search | image | seconds | rays | us per ray |")
    lines.append("|---|---|---|---|---|---|")
    for r in res["scaling"]:
        lines.append(
            f"| {r['polygons']} | {'octree (C)' if r['with_octree'] else 'brute force (A)'} | "
            f"{r['image']} | {r['seconds']} | {r['rays']} | {r['us_per_ray']} |"
        )
    g = res["scaling_growth"]
    lines.append("")
    lines.append(
        f"Growth of time per ray from 1,000 to 100,000 polygons: with the octree "
        f"{g['octree']:.2f}x; without it {g['brute_force']:.1f}x (its 100,000 point measured "
        "on a small image)."
    )
    il = res["inner_loop"]
    lines += ["", "## Inner loop against the numpy roofline", ""]
    lines.append("| loop | pair tests | seconds | tests per second | multiply-adds per test |")
    lines.append("|---|---|---|---|---|")
    for k in ("brute_force", "octree"):
        v = il[k]
        label = "octree (its traversal included)" if k == "octree" else "brute force"
        lines.append(
            f"| {label} | {v['pairs']} | {v['seconds']} | {v['pairs_per_second']:.3g} | "
            f"{v['multiply_adds_per_test']} |"
        )
    lines.append(
        f"| roofline: a*b+c | {il['roofline']['elements']} | {il['roofline']['seconds']} | "
        f"{il['roofline']['per_second']:.3g} | 1 |"
    )
    w = res["workers"]
    lines += ["", "## Worker processes", ""]
    lines.append(
        f"{w['scene']}: 1 worker {w['one_worker_seconds']} s, 2 workers "
        f"{w['two_workers_seconds']} s: {w['speedup']}x (same rays: {w['same_rays']})."
    )
    m = res["memory"]
    lines += ["", "## Memory", ""]
    if "error" in m:
        lines.append(f"failed: {m['error']}")
    else:
        lines.append(
            f"C, {m['polygons']} polygons at {m['image']}: peak resident {m['peak_rss_mb']:.0f} "
            f"MB ({m['seconds']:.1f} s, {m['rays']} rays)."
        )
    lines += ["", "## Targets", ""]
    for t in res["targets"]:
        lines.append(f"- {t}")
    return "\n".join(lines) + "\n"


def targets(res):
    out = []
    full = not res["quick"]
    big = [r for r in res["scaling"] if r["with_octree"] and r["polygons"] >= 90000]
    if big:
        r = big[0]
        ok = r["seconds"] < 60
        note = "" if r["image"] == "640x480" else " (not the target's 640x480: quick run)"
        out.append(
            f"100,000 polygons, {r['image']}, depth 2, two lights, C: {r['seconds']} s "
            f"(target < 60 s: {'met' if ok else 'NOT met'}){note}"
        )
    quick = "" if full else " (quick run: small images, where the fixed costs weigh more)"
    g = res["scaling_growth"]["octree"]
    out.append(f"time per ray 1k -> 100k with the octree grows {g:.2f}x (target <= 3x){quick}")
    paper = [r for r in res["scenes"] if r["scene"].startswith("paper_scene_")]
    for alg, limit in (("A", 30), ("C", 10)):
        rs = [r for r in paper if r["algorithm"] == alg]
        if rs:
            worst = max(rs, key=lambda r: r["seconds"])
            size = "" if full else " (quick run: images 1/4 of the size)"
            out.append(
                f"paper scenes with {alg}: slowest {worst['scene']} {worst['seconds']} s at "
                f"{worst['image']} (target < {limit} s at 1024x768){size}"
            )
    w = res["workers"]
    out.append(f"2 workers vs 1: {w['speedup']}x (target >= 1.7x){quick}")
    m = res["memory"]
    if "peak_rss_mb" in m:
        out.append(f"{m['image']} render of 1,000 polygons: peak RSS {m['peak_rss_mb']:.0f} MB")
    return out


def main(argv=None) -> int:
    ap = OneLineParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small images: a check in ~2 minutes")
    ap.add_argument("--out", default=".", help="folder for benchmark.json/.md and scaling.png")
    args = ap.parse_args(argv)
    if not os.path.isdir(args.out):
        print(f"benchmark: error: --out {args.out}: not a folder", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    res = {
        "quick": args.quick,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {np.__version__}",
        "load_at_start": [round(x, 2) for x in os.getloadavg()],
        "min_polygons": MIN_POLYGONS,
    }
    res["memory"] = bench_memory(args.quick)
    res["inner_loop"] = bench_inner_loop(args.quick)
    res["threshold"] = bench_threshold(args.quick)
    res["scaling"] = bench_scaling(args.quick)
    res["workers"] = bench_workers(args.quick)
    res["scenes"] = bench_scenes(args.quick)

    def growth(octree):
        lo = [r for r in res["scaling"] if r["with_octree"] == octree and 900 < r["polygons"]]
        lo.sort(key=lambda r: r["polygons"])
        return lo[-1]["us_per_ray"] / lo[0]["us_per_ray"]

    res["scaling_growth"] = {"octree": growth(True), "brute_force": growth(False)}
    res["load_at_end"] = [round(x, 2) for x in os.getloadavg()]
    res["total_seconds"] = round(time.perf_counter() - t0, 1)
    res["targets"] = targets(res)
    problem = plot(res["scaling"], os.path.join(args.out, "scaling.png"))
    if problem:
        res["plot"] = problem
    with open(os.path.join(args.out, "benchmark.json"), "w", encoding="utf-8") as fh:
        json.dump(res, fh, indent=2, default=float)
        fh.write("\n")
    md = markdown(res)
    md += f"\nTotal run time {res['total_seconds']} s; load at end {res['load_at_end']}.\n"
    with open(os.path.join(args.out, "benchmark.md"), "w", encoding="utf-8") as fh:
        fh.write(md)
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
