"""Speed and scale of RayTree's core, measured on this machine in one run (scripts/benchmark.py is
its command line; docs/performance.md quotes its figures).

Sections:

* scenes: time and rays per second of A, B (n = 4), C and D on the bundled scenes
  (blend_samples/*.json, their own sizes) and the paper's eight scenes (paper_scene_*.json, at
  their 1024x768; missing ones are skipped);
* threshold: C with and without the tree on small scenes, the crossover behind
  octree.MIN_POLYGONS;
* scaling: microseconds per ray for 100, 1,000, 10,000 and 100,000 polygons with the octree (C)
  and without (A). Without the tree 100,000 polygons are measured on a small image only (time
  per ray does not depend on the image size there: each ray tests every polygon);
* inner loop: ray-polygon pair tests per second (brute force and octree) against a numpy
  roofline measured here: a vectorized multiply-add over arrays of as many elements;
* workers: the same render with 1 and 2 worker processes;
* memory: peak resident memory of a 1920x1080 render of 1,000 polygons, in a fresh process;
* dense meshes: C on the 18-polygon Cornell box and on scanned-like meshes of 70,000 and
  1,000,000 small triangles (scenes.scanned_scene) at 640x480, depth 2, two lights, each in a
  fresh process (seconds, processor seconds, peak resident memory), and the growth of C's
  time per ray from the box to the 70k mesh; with ``pythons`` (other interpreters, e.g. one
  with numpy 2), the same renders in each, alternately.

Timings are of ``render()`` on a loaded scene (the JSON parse is not counted; C's tree build is).
``quick`` shrinks every image; its figures are for checking, the full run's are the ones to quote.
Each ``bench_*`` takes a ``log(message)`` callback for its progress.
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

from ..accel.brute_force import BruteForce
from ..accel.culling import CullingCounters
from ..accel.octree import MIN_POLYGONS, Octree
from ..algorithms.render import render
from ..geometry.rays import Rays
from ..geometry.scene import load_scene
from .scenes import terrain_scene

# The folder holding the raytree_core package: the memory child imports the core from there.
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NEVER = 1 << 62  # octree_min_polygons that builds no tree: C as A


def _quiet(message) -> None:
    pass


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


def bench_scenes(quick, scenes_dir, log=_quiet):
    """A, B (n = 4), C and D on every scene JSON of ``scenes_dir``."""
    rows = []
    paths = sorted(glob.glob(os.path.join(scenes_dir, "*.json")))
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


def bench_threshold(quick, log=_quiet):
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


def bench_scaling(quick, log=_quiet):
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


def bench_inner_loop(quick, log=_quiet):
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


def bench_workers(quick, log=_quiet):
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
from raytree_core.analysis.scenes import terrain_scene
from raytree_core import load_scene, render
scene = load_scene(terrain_scene(1000, {w}, {h}))
t0 = time.perf_counter()
r = render(scene, "C")
s = time.perf_counter() - t0
print(json.dumps({{"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "seconds": s, "rays": r.stats["rays"]["total"]}}))
"""


def bench_memory(quick, log=_quiet):
    w, h = (960, 540) if quick else (1920, 1080)
    code = MEMORY_CHILD.format(root=ROOT, w=w, h=h)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1:]}
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res["image"] = f"{w}x{h}"
    res["polygons"] = 1000
    log(f"memory: {res}")
    return res


DENSE_CHILD = """
import json, resource, sys, time
sys.path.insert(0, {root!r})
import numpy as np
from raytree_core.analysis.scenes import cornell_box, scanned_scene
from raytree_core import load_scene, render
n, w, h = {n}, {w}, {h}
scene = load_scene(cornell_box(w, h) if n == 18 else scanned_scene(n, w, h))
t0, c0 = time.perf_counter(), time.process_time()
r = render(scene, "C")
s, c = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({{"peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                  "seconds": round(s, 3), "cpu_seconds": round(c, 3),
                  "rays": r.stats["rays"]["total"], "polygons": len(scene.polygons),
                  "numpy": np.__version__, "search": r.stats["search"]}}))
"""


def _dense_run(python, n, w, h):
    code = DENSE_CHILD.format(root=ROOT, n=n, w=w, h=h)
    out = subprocess.run([python, "-c", code], capture_output=True, text=True)
    if out.returncode != 0:
        return {"error": out.stderr.strip().splitlines()[-1:], "python": python}
    res = json.loads(out.stdout.strip().splitlines()[-1])
    res.update(image=f"{w}x{h}", python=python, scene="cornell" if n == 18 else f"scan {n}")
    res["us_per_ray"] = round(1e6 * res["cpu_seconds"] / max(res["rays"], 1), 3)
    return res


def bench_dense(quick, log=_quiet, pythons=()):
    """C on the Cornell box and on scanned-like meshes, each render in a fresh process (its
    peak memory is the render's), in every interpreter of ``pythons`` after this one,
    alternately; the best of two runs of each (by processor time: the machine is shared)."""
    w, h = (160, 120) if quick else (640, 480)
    interpreters = [sys.executable, *pythons]
    sizes = (18, 70000) if quick else (18, 70000, 1000000)
    rows = []
    for n in sizes:
        runs = {p: [] for p in interpreters}
        for _ in range(1 if quick or n > 100000 else 2):
            for p in interpreters:
                runs[p].append(_dense_run(p, n, w, h))
        for p in interpreters:
            ok = [r for r in runs[p] if "error" not in r]
            best = min(ok, key=lambda r: r["cpu_seconds"]) if ok else runs[p][0]
            rows.append(best)
            log(f"dense: {best}")
    return rows


def dense_growth(rows, python=None) -> float | None:
    """Growth of C's processor time per ray from the Cornell box to the 70k mesh."""
    python = python or sys.executable
    by = {r["scene"]: r for r in rows if r.get("python") == python and "error" not in r}
    if "cornell" in by and "scan 70000" in by:
        return round(by["scan 70000"]["us_per_ray"] / by["cornell"]["us_per_ray"], 2)
    return None


def _dense_lines(res) -> list[str]:
    lines = ["", "## Dense meshes (C, each render in a fresh process)", ""]
    lines.append(
        "| scene | polygons | image | numpy | seconds | processor s | rays | us/ray "
        "(processor) | peak MB |"
    )
    lines.append("|---|---|---|---|---|---|---|---|---|")
    for r in res["dense"]:
        if "error" in r:
            lines.append(f"| failed: {r['error']} ({r['python']}) |")
            continue
        lines.append(
            f"| {r['scene']} | {r['polygons']} | {r['image']} | {r['numpy']} | {r['seconds']} | "
            f"{r['cpu_seconds']} | {r['rays']} | {r['us_per_ray']} | {r['peak_rss_mb']:.0f} |"
        )
    g = res.get("dense_growth")
    if g is not None:
        lines += ["", f"Growth of C's time per ray from the Cornell box to the 70k mesh: {g}x."]
    return lines


def _scenes_lines(res) -> list[str]:
    lines = ["## Scenes", ""]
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
    return lines


def _threshold_lines(res) -> list[str]:
    lines = ["", "## Threshold (C with and without the tree)", ""]
    lines.append(f"Current octree.MIN_POLYGONS = {MIN_POLYGONS}.")
    lines.append("")
    lines.append("| polygons | image | brute force s | octree s |")
    lines.append("|---|---|---|---|")
    for r in res["threshold"]:
        lines.append(
            f"| {r['polygons']} | {r['image']} | {r['brute_seconds']} | {r['octree_seconds']} |"
        )
    return lines


def _scaling_lines(res) -> list[str]:
    lines = ["", "## Time per ray against the polygon count", ""]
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
    return lines


def _inner_loop_lines(res) -> list[str]:
    il = res["inner_loop"]
    lines = ["", "## Inner loop against the numpy roofline", ""]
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
    return lines


def _workers_memory_lines(res) -> list[str]:
    w = res["workers"]
    lines = ["", "## Worker processes", ""]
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
    return lines


def markdown(res) -> str:
    lines = [f"# RayTree benchmark ({'quick' if res['quick'] else 'full'} run)", ""]
    lines.append(f"Machine: {res['machine']}. Load average at start: {res['load_at_start']}.")
    lines.append("")
    lines += _scenes_lines(res) + _threshold_lines(res) + _scaling_lines(res)
    lines += _inner_loop_lines(res) + _workers_memory_lines(res)
    if "dense" in res:
        lines += _dense_lines(res)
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
    return out + _dense_targets(res, quick)


def _dense_targets(res, quick) -> list[str]:
    out = []
    rows = [r for r in res.get("dense", []) if "error" not in r]
    g = res.get("dense_growth")
    if g is not None:
        out.append(f"C per ray, Cornell box -> 70k scan: {g}x (target <= 4x){quick}")
    for r in rows:
        if r["python"] != sys.executable or r["scene"] == "cornell":
            continue
        big = r["polygons"] > 100000
        limit = "< 2 GB" if big else "< 15 s on one core, < 1 GB"
        out.append(
            f"{r['scene']} at {r['image']}, C: {r['seconds']} s ({r['cpu_seconds']} processor "
            f"s), peak {r['peak_rss_mb']:.0f} MB (target {limit}){quick}"
        )
    others = {r["python"] for r in rows} - {sys.executable}
    for p in sorted(others):
        mine = {r["scene"]: r for r in rows if r["python"] == sys.executable}
        theirs = [r for r in rows if r["python"] == p and r["scene"] in mine]
        if theirs:
            r = max(theirs, key=lambda r: r["polygons"])
            ratio = r["cpu_seconds"] / mine[r["scene"]]["cpu_seconds"]
            out.append(
                f"numpy {r['numpy']} against {mine[r['scene']]['numpy']} on {r['scene']}: "
                f"{ratio:.2f}x the processor time (target <= 1.10x)"
            )
    return out


def scaling_growth(scaling, octree: bool) -> float:
    """Growth of time per ray from the 1,000-polygon point to the largest one."""
    lo = [r for r in scaling if r["with_octree"] == octree and 900 < r["polygons"]]
    lo.sort(key=lambda r: r["polygons"])
    return lo[-1]["us_per_ray"] / lo[0]["us_per_ray"]


def run(quick: bool, scenes_dir: str, log=_quiet, pythons=()) -> dict:
    """Every section, in the order of the full run; the results dict (benchmark.json).
    ``pythons``: other interpreters the dense-mesh section runs too (e.g. numpy 2's)."""
    t0 = time.perf_counter()
    res = {
        "quick": quick,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {np.__version__}",
        "load_at_start": [round(x, 2) for x in os.getloadavg()],
        "min_polygons": MIN_POLYGONS,
    }
    res["memory"] = bench_memory(quick, log)
    res["inner_loop"] = bench_inner_loop(quick, log)
    res["threshold"] = bench_threshold(quick, log)
    res["scaling"] = bench_scaling(quick, log)
    res["workers"] = bench_workers(quick, log)
    res["scenes"] = bench_scenes(quick, scenes_dir, log)
    res["dense"] = bench_dense(quick, log, pythons)
    res["dense_growth"] = dense_growth(res["dense"])
    res["scaling_growth"] = {
        "octree": scaling_growth(res["scaling"], True),
        "brute_force": scaling_growth(res["scaling"], False),
    }
    res["load_at_end"] = [round(x, 2) for x in os.getloadavg()]
    res["total_seconds"] = round(time.perf_counter() - t0, 1)
    res["targets"] = targets(res)
    return res


def write(res: dict, out: str) -> str:
    """benchmark.json and benchmark.md in ``out``; returns the Markdown."""
    with open(os.path.join(out, "benchmark.json"), "w", encoding="utf-8") as fh:
        json.dump(res, fh, indent=2, default=float)
        fh.write("\n")
    md = markdown(res)
    md += f"\nTotal run time {res['total_seconds']} s; load at end {res['load_at_end']}.\n"
    with open(os.path.join(out, "benchmark.md"), "w", encoding="utf-8") as fh:
        fh.write(md)
    return md
