"""Speed and scale of RayTree's core, measured on this machine in one run (scripts/benchmark.py is
its command line; docs/performance.md quotes its figures; benchmark_report.py judges the
targets and writes the Markdown).

Sections (``SECTIONS``; ``run(only=...)`` picks some):

* memory: peak resident memory of a 1920x1080 render of 1,000 polygons, in a fresh process;
* inner: ray-polygon pair tests per second (brute force and octree) against a numpy roofline
  measured here: a vectorized multiply-add over arrays of as many elements;
* threshold: C with and without the tree on small scenes, the crossover behind
  octree.MIN_POLYGONS;
* scaling: microseconds per ray on the terrain for 100 to 100,000 polygons with the octree (C)
  and without (A, on small images: each ray tests every polygon);
* scenes: A, B (n = 4), C and D on the bundled scenes and the paper's eight;
* dense: C on the 18-polygon Cornell box and on scanned-like meshes of 2k to 1M triangles
  (scenes.scanned_scene) at 640x480, depth 2, two lights, and A on the small ones (smaller
  images), each in a fresh process (seconds, processor seconds, peak resident memory); with
  ``pythons`` (other interpreters, e.g. one with numpy 2), C on the 70k and 1M meshes in each,
  alternately;
* workers: C on the 70k scan at 640x480 with 1 and 2 worker processes, alternately, the same
  pixels checked;
* coherence: A, B n = 2, 3, 4 and B-adaptive n = 8 at 640x480 on held-out scenes (none in
  blend_samples: ``held_out_scenes``) and on room.json, processor time, in rounds that run
  each compared pair side by side (``PAIRS``: a target takes the median of the rounds' ratios);
* frontier: B-adaptive n = 8's primary rays and max error as its tolerance goes down, against
  B n = 3's error and B n = 2's rays, on the held-out scenes that render in seconds;
* speckle: D (B n = 4 over the octree) against C on the 70k scan: primary rays, and pixels
  darker than C's away from silhouettes and shadow edges (coherence.edge_mask);
* blender (only when asked): F12 at 1920x1080 on Blender's default cube, bpy in a fresh
  process per render, 1 and 2 workers, alternately;
* dask (only when asked; dask is imported then): a 2-worker Dask LocalCluster against 2 local
  workers on the workers section's render.

Timings are of ``render()`` on a loaded scene (the JSON parse is not counted; C's tree build is).
Where two variants are compared they run alternately and the best of the runs is kept (the
machine may be shared). ``quick`` shrinks every image; its figures are for checking, the full
run's are the ones to quote. Each ``bench_*`` takes a ``log(message)`` callback.
"""

from __future__ import annotations

import functools
import glob
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

from ..accel.brute_force import BruteForce
from ..accel.culling import CullingCounters
from ..accel.octree import MIN_POLYGONS, Octree
from ..algorithms import parallel
from ..algorithms.render import render
from ..geometry.rays import Rays
from ..geometry.scene import load_scene
from . import benchmark_report as report
from . import coherence
from .metrics import image_errors
from .scenes import (
    ROOM_MATERIALS,
    box,
    camera_json,
    cornell_box,
    material_json,
    prism,
    quad,
    scanned_scene,
    scene_json,
    terrain_scene,
)

# The folder holding the raytree_core package: the children import the core from there.
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NEVER = 1 << 62  # octree_min_polygons that builds no tree: C as A
SECTIONS = (
    "memory",
    "inner",
    "threshold",
    "scaling",
    "scenes",
    "dense",
    "workers",
    "coherence",
    "frontier",
    "speckle",
    "blender",
    "dask",
)
OPTIONAL = ("blender", "dask")  # slow or needing more than numpy: run only when asked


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


# ---------------------------------------------------------------- held-out scenes

# Scenes the renderer was never tuned on (none is in blend_samples/): each built from the
# sample generators' parts with its own seed, so a run can be repeated exactly.
HELD_OUT_SEEDS = {"boxes": 1601, "terrain": 1602, "room variant": 1603}


def box_field(width=640, height=480, seed=HELD_OUT_SEEDS["boxes"], count=40):
    """``count`` boxes of random sizes, places and colours on a glossy floor, two lights."""
    rng = np.random.default_rng(seed)
    mats = [material_json("floor", [0.6, 0.6, 0.55], 0.2, 0.7, 0.3, 20.0)]
    mats += [
        material_json(f"box {k}", rng.uniform(0.2, 0.9, 3).round(3).tolist(), 0.2, 0.8, 0.1, 15.0)
        for k in range(4)
    ]
    xy = rng.uniform(-4, 4, (count, 2))
    size = rng.uniform(0.3, 1.0, (count, 3)) * [1, 1, 2]
    meshes = [quad("floor", [[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], 0)]
    meshes += [
        box(x, y, 0.0, sx, sy, sz, int(1 + k % 4))
        for k, ((x, y), (sx, sy, sz)) in enumerate(zip(xy, size, strict=True))
    ]
    lights = [
        {"type": "point", "position": [-3.0, -4.0, 6.0], "intensity": 0.6},
        {"type": "point", "position": [4.0, -1.0, 5.0], "intensity": 0.5},
    ]
    cam = camera_json([0.0, -9.0, 5.0], [0.0, 0.0, 0.5], [0, 0, 1], 55, width, height)
    return scene_json(cam, mats, meshes, lights, [0.05, 0.05, 0.08], [0.1, 0.1, 0.1], 2)


def seeded_terrain(width=640, height=480, seed=HELD_OUT_SEEDS["terrain"], cells=(24, 16)):
    """A terrain of 2 x 24 x 16 triangles whose heights are random sines (phases and
    frequencies from ``seed``), slightly glossy, under two lights, seen from above."""
    rng = np.random.default_rng(seed)
    nx, ny = cells
    X, Y = np.meshgrid(np.linspace(-6, 6, nx + 1), np.linspace(-4, 4, ny + 1), indexing="xy")
    Z = np.zeros_like(X)
    for amp, (fx, fy), ph in zip(
        (0.7, 0.3, 0.12), rng.uniform(0.3, 2.5, (3, 2)), rng.uniform(0, 6, 3), strict=True
    ):
        Z += amp * np.sin(fx * X + ph) * np.cos(fy * Y - ph)
    verts = np.stack([X, Y, Z], -1).reshape(-1, 3)
    idx = np.arange((nx + 1) * (ny + 1)).reshape(ny + 1, nx + 1)
    a, b, c, d = (
        idx[:-1, :-1].ravel(),
        idx[:-1, 1:].ravel(),
        idx[1:, 1:].ravel(),
        idx[1:, :-1].ravel(),
    )
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    mesh = {"name": "terrain", "vertices": verts.tolist(), "faces": faces.tolist(), "material": 0}
    mats = [material_json("ground", [0.45, 0.6, 0.35], 0.2, 0.7, 0.25, 20.0)]
    lights = [
        {"type": "point", "position": [-4.0, -3.0, 5.0], "intensity": 0.6},
        {"type": "point", "position": [3.0, 2.0, 4.0], "intensity": 0.5},
    ]
    cam = camera_json([0.0, -8.0, 5.5], [0.0, 0.0, 0.0], [0, 0, 1], 55, width, height)
    return scene_json(cam, mats, [mesh], lights, [0.3, 0.4, 0.6], [0.1, 0.1, 0.1], 2)


def room_variant(width=640, height=480, seed=HELD_OUT_SEEDS["room variant"]):
    """The sample room's materials and kinds of object (mirror, glass sheet, box, prism), moved,
    resized and seen from another place drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    bx, by, px, py = rng.uniform(-1.5, 1.5, 4)
    meshes = [
        quad("floor", [[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]], 0),
        quad("back wall", [[-3, 3, 0], [3, 3, 0], [3, 3, 3], [-3, 3, 3]], 1),
        quad("right wall", [[3, 3, 0], [3, -3, 0], [3, -3, 3], [3, 3, 3]], 1),
        quad(
            "mirror", [[-1.5, 2.98, 0.3], [1.5, 2.98, 0.3], [1.5, 2.98, 2.3], [-1.5, 2.98, 2.3]], 2
        ),
        quad(
            "glass sheet",
            [[-1.8, -1.0, 0.0], [-0.6, -1.4, 0.0], [-0.6, -1.4, 1.5], [-1.8, -1.0, 1.5]],
            3,
        ),
        box(bx, by, 0.0, *rng.uniform(0.6, 1.2, 3), 4),
        prism(
            px, py, 0.0, rng.uniform(0.4, 0.7), rng.uniform(0.8, 1.6), int(rng.integers(5, 9)), 5
        ),
    ]
    lights = [
        {"type": "point", "position": [-1.5, -2.0, 2.8], "intensity": 0.7},
        {"type": "point", "position": [2.0, 0.5, 2.7], "intensity": 0.5},
    ]
    eye = [float(rng.uniform(-2.0, 0.0)), -5.8, float(rng.uniform(1.5, 2.3))]
    cam = camera_json(eye, [0.3, 0.6, 0.9], [0, 0, 1], 55.0, width, height)
    mats = [material_json(*m) for m in ROOM_MATERIALS]
    return scene_json(cam, mats, meshes, lights, [0.02, 0.02, 0.03], [0.12, 0.12, 0.12], 3)


def held_out_scenes(width, height, scenes_dir):
    """(name, scene dict) of the held-out scenes and of blend_samples' room.json, at the size."""
    out = [
        ("cornell", cornell_box(width, height)),
        ("scan 2k", scanned_scene(2000, width, height)),
        ("boxes", box_field(width, height)),
        ("terrain", seeded_terrain(width, height)),
        ("room variant", room_variant(width, height)),
    ]
    path = os.path.join(scenes_dir, "room.json")
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
        data["camera"].update(width=width, height=height)
        out.append(("room.json", data))
    return out


# A child's peak memory is its own mm's high-water mark (VmHWM), not getrusage's ru_maxrss:
# Linux carries ru_maxrss over fork and exec, so a child of a 200 MB benchmark reported at least
# 200 MB whatever it rendered. getrusage is the fallback where /proc is missing.
PEAK_MB = """
def peak_mb():
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
"""

MEMORY_CHILD = (
    PEAK_MB
    + """
import json, sys, time
sys.path.insert(0, {root!r})
from raytree_core.analysis.scenes import terrain_scene
from raytree_core import load_scene, render
scene = load_scene(terrain_scene(1000, {w}, {h}))
t0 = time.perf_counter()
r = render(scene, "C")
s = time.perf_counter() - t0
print(json.dumps({{"peak_rss_mb": peak_mb(),
                  "seconds": s, "rays": r.stats["rays"]["total"]}}))
"""
)


def bench_memory(quick, log=_quiet):
    w, h = (480, 270) if quick else (1920, 1080)
    res = _child(sys.executable, MEMORY_CHILD.format(root=ROOT, w=w, h=h))
    if "error" in res:
        return res
    res["image"] = f"{w}x{h}"
    res["polygons"] = 1000
    log(f"memory: {res}")
    return res


# ---------------------------------------------------------------- dense meshes, fresh processes

DENSE_CHILD = (
    PEAK_MB
    + """
import json, sys, time
sys.path.insert(0, {root!r})
import numpy as np
from raytree_core.analysis.scenes import cornell_box, scanned_scene
from raytree_core import load_scene, render
n, w, h, alg = {n}, {w}, {h}, {alg!r}
scene = load_scene(cornell_box(w, h) if n == 18 else scanned_scene(n, w, h))
t0, c0 = time.perf_counter(), time.process_time()
r = render(scene, alg)
s, c = time.perf_counter() - t0, time.process_time() - c0
print(json.dumps({{"peak_rss_mb": peak_mb(),
                  "seconds": round(s, 3), "cpu_seconds": round(c, 3),
                  "rays": r.stats["rays"]["total"], "polygons": len(scene.polygons),
                  "numpy": np.__version__, "search": r.stats["search"]}}))
"""
)


def _child(python, code, argv=None):
    """Runs ``code`` (or the script and arguments ``argv``) in a fresh ``python``; the JSON of
    its last line, or {"error": ...}."""
    command = [python, *argv] if argv is not None else [python, "-c", code]
    out = subprocess.run(command, capture_output=True, text=True)
    if out.returncode != 0:
        return {"error": " ".join(out.stderr.strip().splitlines()[-1:]) or f"exit {out.returncode}"}
    for line in reversed(out.stdout.strip().splitlines()):  # bpy may print after it
        if line.startswith("{"):
            return json.loads(line)
    return {"error": "the child printed no result"}


def _dense_run(python, n, size, alg="C"):
    w, h = size
    res = _child(python, DENSE_CHILD.format(root=ROOT, n=n, w=w, h=h, alg=alg))
    res.update(image=f"{w}x{h}", python=python, algorithm=alg)
    res["scene"] = "cornell" if n == 18 else f"scan {n}"
    if "error" not in res:
        res["us_per_ray"] = round(1e6 * res["cpu_seconds"] / max(res["rays"], 1), 3)
    return res


def dense_plan(quick, pythons=()):
    """The dense renders as (algorithm, polygons, image size, interpreters, repeats): C at
    640x480 from the Cornell box to 1M; A (brute force) where feasible, on smaller images (its
    time per ray hardly depends on the image: every ray tests every polygon)."""
    if quick:
        c_sizes, a_sizes, size = (18, 2000, 70000), {18: (80, 60), 2000: (80, 60)}, (160, 120)
    else:
        c_sizes, size = (18, 2000, 10000, 70000, 1000000), (640, 480)
        a_sizes = {18: (160, 120), 2000: (160, 120), 10000: (80, 60)}
    here = [sys.executable]
    plan = []
    for n in c_sizes:
        every = here + list(pythons) if n >= 70000 else here
        plan.append(("C", n, size, every, 1 if quick or n > 100000 else 2))
    plan += [("A", n, s, here, 1) for n, s in a_sizes.items()]
    return plan


def bench_dense(quick, log=_quiet, pythons=()):
    """Each render of ``dense_plan`` in a fresh process (its peak memory is the render's), the
    interpreters alternately, the best of the repeats by processor time (the machine may be
    shared, and a single-process render's processor time is its time on one core)."""
    rows = []
    for alg, n, size, interpreters, repeats in dense_plan(quick, pythons):
        runs = {p: [] for p in interpreters}
        for _ in range(repeats):
            for p in interpreters:
                runs[p].append(_dense_run(p, n, size, alg))
        for p in interpreters:
            row = report.best(runs[p]) or runs[p][0]
            rows.append(row)
            log(f"dense: {row}")
    return rows


# ---------------------------------------------------------------- workers, Dask, F12


@functools.lru_cache(maxsize=1)
def scan_scene(n, width, height):
    """The loaded scanned-like scene and its faces per mesh (kept: several sections use it)."""
    data = scanned_scene(n, width, height)
    return load_scene(data), tuple(len(m["faces"]) for m in data["meshes"])


def _size(quick):
    return (160, 120) if quick else (640, 480)


def _wall(scene, algorithm, **kw):
    t0 = time.perf_counter()
    r = render(scene, algorithm, **kw)
    return time.perf_counter() - t0, r


def _same(a, b) -> bool:
    return bool(np.array_equal(a.image, b.image) and np.array_equal(a.polygon_ids, b.polygon_ids))


def compare_runs(fns, repeats):
    """Runs the ``fns`` (each returns (seconds, result)) in turn, ``repeats`` rounds; the
    best seconds of each and their first results."""
    times, results = [[] for _ in fns], [None] * len(fns)
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            s, r = fn()
            times[k].append(s)
            results[k] = results[k] or r
    return [min(t) for t in times], results


# Rounds of the workers' and Dask's races, alternating, the best of each kept: one process's
# time on this shared 2-core VM moves by a third from one render to the next (3.5-4.9 s, the
# same render, minutes apart), so two rounds drew ratios from 1.3x to 1.9x.
RACE_ROUNDS = 4


def _race(quick, *variants):
    """C on the 70k scan with each of the render options ``variants``, in turn, the best wall
    time of each (two processes share the work: processor time would not show it); (common
    entries of the section's result, the seconds of each, the last variant's stats). A variant
    is a dict of options, or (options, an untimed step run before each of its renders)."""
    w, h = _size(quick)
    scene, _ = scan_scene(70000, w, h)

    def timed(options, before=None):
        def fn():
            if before is not None:
                before()
            return _wall(scene, "C", **options)

        return fn

    fns = [timed(*(v if isinstance(v, tuple) else (v,))) for v in variants]
    seconds, results = compare_runs(fns, 1 if quick else RACE_ROUNDS)
    common = {"scene": f"70k scan, C, {w}x{h}", "rounds": 1 if quick else RACE_ROUNDS}
    common["same_pixels"] = all(_same(results[0], r) for r in results[1:])
    common["same_rays"] = all(results[0].stats["rays"] == r.stats["rays"] for r in results[1:])
    return common, seconds, results[-1].stats


def _new_workers():
    """Before a render on new worker processes: none waiting (a render takes standby workers
    first, and would then not start any)."""
    parallel.stop_standby()


def _kept_workers():
    """Before a render on kept workers: one waiting, past its imports (the add-on's state
    after its first render, or a while after it warmed them up)."""
    parallel.warm_up(2)
    parallel.wait_for_standby(60.0)


def bench_workers(quick, log=_quiet):
    """C on the 70k scan with 1 worker, 2 workers as ``--workers 2`` has them (processes
    started by the render, stopped at its end; none waiting before it), and 2 kept as standby
    workers between renders (keep_workers: the add-on's way, warmed up before, untimed).

    (Until 2026-12-22 the "2 workers" render took the standby worker the "kept" render of the
    round before had left, and the "kept" one started anew: the two figures were swapped.)"""
    try:
        out, (one, two, kept), stats = _race(
            quick,
            {"workers": 1},
            ({"workers": 2}, _new_workers),
            ({"workers": 2, "keep_workers": True}, _kept_workers),
        )
    finally:
        parallel.stop_standby()
    out.update(
        one_worker_seconds=round(one, 3),
        two_workers_seconds=round(two, 3),
        speedup=round(one / two, 3),
        standby_seconds=round(kept, 3),
        standby_speedup=round(one / kept, 3),
        worker_processes=stats.get("worker_processes"),
    )
    out["command_line"] = bench_command_line(quick)
    log(f"workers: {out}")
    return out


def bench_command_line(quick) -> dict:
    """The same render as a user types it, end to end: ``python -m raytree_core render`` of
    the scene's JSON with --workers 1 and 2, alternately, the best wall time of each (Python's
    start, reading the file and writing the PNG included: serial, in one process)."""
    w, h = _size(quick)
    folder = tempfile.mkdtemp(prefix="raytree-bench-")
    try:
        path = os.path.join(folder, "scan.json")
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(scanned_scene(70000, w, h), fh)
        seconds = {1: [], 2: []}
        image = {k: os.path.join(folder, f"w{k}.png") for k in (1, 2)}
        cmd = [sys.executable, "-m", "raytree_core", "render", path, "-q", "-a", "C"]
        for _ in range(1 if quick else RACE_ROUNDS - 1):
            for k in (1, 2):
                t0 = time.perf_counter()
                done = subprocess.run([*cmd, "--workers", str(k), "--out", image[k]])
                seconds[k].append(time.perf_counter() - t0)
                if done.returncode != 0:
                    return {"error": f"raytree_core render --workers {k}: exit {done.returncode}"}
        with open(image[1], "rb") as a, open(image[2], "rb") as b:
            same = a.read() == b.read()
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    one, two = min(seconds[1]), min(seconds[2])
    return {
        "one_worker_seconds": round(one, 3),
        "two_workers_seconds": round(two, 3),
        "speedup": round(one / two, 3),
        "same_pixels": same,
    }


def bench_dask(quick, log=_quiet):
    """A 2-worker Dask LocalCluster (started first: a cluster's workers are already running)
    against 2 local workers on the workers section's render, as ``--workers 2`` has them.
    The cluster's workers run without Dask's statistical profiler and with glibc's memory
    thresholds of a render worker (DASK_CONFIG; docs/performance.md says how to start a
    cluster so)."""
    try:
        import dask
        from dask.distributed import LocalCluster
    except ImportError:
        return {"error": "dask.distributed is not installed (pip install -e '.[cluster]')"}
    with dask.config.set(DASK_CONFIG):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster:
            address = cluster.scheduler_address
            out, (local, dask_s), stats = _race(
                quick, ({"workers": 2}, _new_workers), {"scheduler": address}
            )
    out.update(local_seconds=round(local, 3), dask_seconds=round(dask_s, 3))
    out["warnings"] = stats.get("warnings", [])  # (none: DASK_CONFIG's workers are not slow)
    out["ratio"] = round(dask_s / local, 3)
    log(f"dask: {out}")
    return out


# Dask's statistical profiler samples every thread's stack every 10 ms (the GIL taken each
# time): a render's tasks are numpy work whose profile nobody reads. And Dask's nanny starts
# its workers with MALLOC_TRIM_THRESHOLD_=65536, which also freezes glibc's mmap threshold at
# 128 kB: every numpy temporary larger than that is mapped and unmapped, its pages faulted in
# anew each time (tasks ran twice as long as in a local worker: 11.5k-root tiles of the 70k scan
# 0.41-0.52 s against 0.2 s). The render's workers keep their memory instead (docs/performance.md).
DASK_CONFIG = {
    "distributed.worker.profile.enabled": False,
    # (the local workers' own settings: parallel.WORKER_MALLOC)
    **{
        f"distributed.nanny.pre-spawn-environ.{k}": int(v)
        for k, v in parallel.WORKER_MALLOC.items()
    },
}


# The F12 child is a script of its own: the core never imports bpy, not even in a string.
F12_SCRIPT = os.path.join(ROOT, "scripts", "bench_f12.py")


def bench_blender(quick, log=_quiet):
    """F12 (bpy.ops.render.render through the RayTree engine, bpy 5 in-process) at 1920x1080
    on the default cube (A), with 1 and 2 workers, each in a fresh Blender (bpy) process,
    alternately: Workers set, then F12 at once and F12_PRESSES - 1 more times, as an artist
    would (the first F12 of a session, then the later ones, whose worker waits as a standby
    worker). The best of each; timed from F12 to its end, the image's handoff included. Then
    the same cube with a Subdivision Surface of SUBDIVIDED levels, with C (``subdivided``)."""
    out = _f12_race(quick, 0)
    if "error" not in out:
        out["subdivided"] = _f12_race(quick, SUBDIVIDED)
    log(f"blender: {out}")
    return out


def _f12_race(quick, levels):
    w, h = (960, 540) if quick else (1920, 1080)
    runs = {1: [], 2: []}
    argv = [F12_SCRIPT, str(w), str(h)]
    for _ in range(1 if quick else 2):
        for k in (1, 2):
            more = [str(k), str(F12_PRESSES), str(levels)]
            runs[k].append(_child(sys.executable, None, [*argv, *more]))
    one, two = (report.best(runs[k], "seconds") for k in (1, 2))
    if one is None or two is None:
        return {"error": next(r["error"] for r in runs[1] + runs[2] if "error" in r)}
    first = [min(r["first_seconds"] for r in runs[k]) for k in (1, 2)]
    faces = 6 * 4**levels
    return {
        "scene": f"default cube, A, F12 at {w}x{h}"
        if not levels
        else f"default cube subdivided {levels} times ({faces:,} faces), C, F12 at {w}x{h}",
        "one_worker_seconds": one["seconds"],
        "two_workers_seconds": two["seconds"],
        "speedup": round(one["seconds"] / two["seconds"], 3),
        "first_f12_seconds": first,
        "first_f12_speedup": round(first[0] / first[1], 3),
        "same_pixels": one["digest"] == two["digest"],
        "worker_processes": two["worker_processes"],
    }


SUBDIVIDED = 6  # levels of the heavier F12: 24,576 faces
F12_PRESSES = 4  # per Blender process: the first F12 of a session, and three more


# ---------------------------------------------------------------- image coherence

# The coherence section's renders: A, and B (n = 2, 3, 4) and B-adaptive (n = 8) against it.
VARIANTS = {
    "A": ("A", 1),
    "B2": ("B", 2),
    "B3": ("B", 3),
    "B4": ("B", 4),
    "Bad8": ("B-adaptive", 8),
}
# Render options of every B-based render of the coherence and speckle sections (empty: the
# defaults); where a way of B's coherence is an option rather than the default, it goes here.
B_OPTIONS: dict = {}


def _cpu(scene, algorithm, mesh):
    c0 = time.process_time()
    r = render(scene, algorithm, mesh=mesh, **(B_OPTIONS if algorithm != "A" else {}))
    return time.process_time() - c0, r


# A round's renders: each target's two side by side (A with B n = 4, B n = 2 with B-adaptive
# n = 8), so that a ratio is taken from two renders seconds apart, which see the machine alike.
# The best time of each over the rounds compares renders minutes apart, and on this VM one
# render's processor time moved 2x within an hour (the 2k scan's B n = 4 took 9.1 s alone, then
# 20.3 s as the best of three rounds in a run, while its B-adaptive n = 8, with 10% fewer rays,
# took 11.5 s). Every other round runs each pair in the other order: neither is always first.
PAIRS = (("A", "B4"), ("B2", "Bad8"))


def coherence_row(name, data, repeats):
    """Every variant on one scene, ``repeats`` rounds of the PAIRS (processor seconds: the best
    of each, and each round's ratio of a pair); the max error of B n=3 and of B-adaptive n=8
    against A (linear values, every channel, as the mesh-size comparison measures it)."""
    scene = load_scene(data)
    seconds = {k: [] for k in VARIANTS}
    ratios = {f"{a}/{b}": [] for a, b in PAIRS}
    images, primary = {}, {}

    def run(key):
        s, r = _cpu(scene, *VARIANTS[key])
        seconds[key].append(s)
        images.setdefault(key, r.image)
        primary[key] = r.stats["rays"]["primary"]
        return s

    for k in range(repeats):
        for a, b in PAIRS:
            got = {key: run(key) for key in ((a, b) if k % 2 == 0 else (b, a))}
            ratios[f"{a}/{b}"].append(round(got[a] / got[b], 3))
        if k == 0:
            run("B3")  # only its error is a target's: one render is enough
    cam = scene.camera
    return {
        "scene": name,
        "polygons": len(scene.polygons),
        "image": f"{cam.width}x{cam.height}",
        "seconds": {k: round(min(v), 3) for k, v in seconds.items()},
        "paired": ratios,
        "primary": primary,
        # the fewest primary rays any B n = 4 traces that blends no cell across a change of
        # surface or of signature (coherence.must_trace): how far B n = 4's count could fall
        "bound_n4": coherence.ray_bound(scene, 4),
        "max_error": {k: image_errors(images[k], images["A"])["max"] for k in ("B3", "Bad8")},
    }


def bench_coherence(quick, scenes_dir, log=_quiet):
    """B's speed-up and B-adaptive's error and time on scenes B was never tuned on."""
    rows = []
    # quick: 80x60, as the section renders every scene five ways
    for name, data in held_out_scenes(*((80, 60) if quick else (640, 480)), scenes_dir):
        # Three rounds: on this shared machine one render's processor time moved by a third
        # from round to round (the 2k scan's A 33-43 s, its B n = 4 9-15 s, three rounds in a row).
        rows.append(coherence_row(name, data, 1 if quick else 3))
        log(f"coherence: {rows[-1]}")
    return rows


# B-adaptive's one parameter, from its default down; the frontier stops where B-adaptive traces
# as many primary rays as B n = 2 (a lower tolerance only splits more cells: never fewer rays).
FRONTIER_TOLERANCES = (0.02, 0.01, 0.005, 0.003, 0.002, 0.001)
# The held-out scenes whose A takes seconds (the scan's and the terrain's take a minute)
FRONTIER_SCENES = ("cornell", "boxes", "room variant", "room.json")


def adaptive_frontier(name, data) -> dict:
    """B-adaptive n = 8's max error against A and primary rays at each of FRONTIER_TOLERANCES,
    beside B n = 3's error and B n = 2's rays: whether any tolerance gives B n = 3's error with
    fewer rays than B n = 2 (rays, not time: the count does not depend on the machine)."""
    scene = load_scene(data)
    a = render(scene, "A").image
    b2, b3 = render(scene, "B", mesh=2), render(scene, "B", mesh=3)
    out = {
        "scene": name,
        "B2_primary": b2.stats["rays"]["primary"],
        "B3_primary": b3.stats["rays"]["primary"],
        "B3_max_error": image_errors(b3.image, a)["max"],
        "adaptive": [],
    }
    for tol in FRONTIER_TOLERANCES:
        r = render(scene, "B-adaptive", mesh=8, tolerance=tol)
        rays = r.stats["rays"]["primary"]
        out["adaptive"].append(
            {"tolerance": tol, "primary": rays, "max_error": image_errors(r.image, a)["max"]}
        )
        if rays >= out["B2_primary"]:
            break
    return out


def bench_frontier(quick, scenes_dir, log=_quiet):
    """B-adaptive n = 8's error against its rays as its tolerance goes down (adaptive_frontier)."""
    rows = []
    for name, data in held_out_scenes(*((80, 60) if quick else (640, 480)), scenes_dir):
        if name in FRONTIER_SCENES:
            rows.append(adaptive_frontier(name, data))
            log(f"frontier: {rows[-1]}")
    return rows


# ---------------------------------------------------------------- speckle on the dense mesh


def bench_speckle(quick, log=_quiet):
    """D (B n = 4 over the octree, its cells across surfaces) against C on the 70k scan shaded
    smooth, as a scan is (a flat-shaded mesh has no continuous shading normal for a cell to
    span): primary rays, and the pixels darker than C's by more than 16/255, in all and away
    from edges (coherence.edge_mask: within 1 pixel of a change of surface or of lit lights)."""
    w, h = _size(quick)
    scene = load_scene(scanned_scene(70000, w, h, smooth=True))
    c = render(scene, "C")
    d = render(scene, "D", mesh=4, **B_OPTIONS)
    away = ~coherence.edge_mask(scene)
    dark = coherence.darker_than(c.image, d.image)
    out = {
        "image": f"{w}x{h}",
        "c_primary": c.stats["rays"]["primary"],
        "d_primary": d.stats["rays"]["primary"],
        "c_rays": c.stats["rays"]["total"],
        "d_rays": d.stats["rays"]["total"],
        "darker_all": int(dark.sum()),
        "darker_steady": int((dark & away).sum()),
        "steady_pixels": int(away.sum()),
    }
    log(f"speckle: {out}")
    return out


# ---------------------------------------------------------------- the run


def scaling_growth(scaling, octree: bool) -> float:
    """Growth of time per ray from the 1,000-polygon point to the largest one."""
    lo = [r for r in scaling if r["with_octree"] == octree and 900 < r["polygons"]]
    lo.sort(key=lambda r: r["polygons"])
    return lo[-1]["us_per_ray"] / lo[0]["us_per_ray"]


def sections(only=None, extra=()) -> tuple:
    """The sections to run, in the run's order: ``only``'s (every default one when None) and
    ``extra``'s; ValueError naming the choices for an unknown name."""
    chosen = set(only) if only else set(SECTIONS) - set(OPTIONAL)
    chosen |= set(extra)
    unknown = sorted(chosen - set(SECTIONS))
    if unknown:
        raise ValueError(f"unknown section {', '.join(unknown)} (one of {', '.join(SECTIONS)})")
    return tuple(s for s in SECTIONS if s in chosen)


def _measure(name, quick, scenes_dir, log, pythons):
    table = {
        "memory": lambda: bench_memory(quick, log),
        "inner": lambda: bench_inner_loop(quick, log),
        "threshold": lambda: bench_threshold(quick, log),
        "scaling": lambda: bench_scaling(quick, log),
        "scenes": lambda: bench_scenes(quick, scenes_dir, log),
        "dense": lambda: bench_dense(quick, log, pythons),
        "workers": lambda: bench_workers(quick, log),
        "coherence": lambda: bench_coherence(quick, scenes_dir, log),
        "frontier": lambda: bench_frontier(quick, scenes_dir, log),
        "speckle": lambda: bench_speckle(quick, log),
        "blender": lambda: bench_blender(quick, log),
        "dask": lambda: bench_dask(quick, log),
    }
    return table[name]()


def run(quick: bool, scenes_dir: str, log=_quiet, pythons=(), only=None) -> dict:
    """The sections ``only`` names (``sections()``'s default: all but blender and dask), in
    order; the results dict (benchmark.json) with every target's verdict. ``pythons``: other
    interpreters the dense section runs too (e.g. numpy 2's)."""
    t0 = time.perf_counter()
    chosen = sections(only)
    # Every render of this process with glibc's malloc as a worker's: a fair one-worker
    # baseline, whatever the sections before allocated (parallel.keep_freed_memory). The
    # dense and memory sections' renders run in fresh processes of their own, as a user's.
    malloc = parallel.keep_freed_memory()
    res = {
        "malloc": "as the workers' (parallel.WORKER_MALLOC)" if malloc else "the default",
        "quick": quick,
        "sections": list(chosen),
        "python": sys.executable,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {np.__version__}",
        "load_at_start": [round(x, 2) for x in os.getloadavg()],
        "min_polygons": MIN_POLYGONS,
    }
    for name in chosen:
        s0 = time.perf_counter()
        res[name] = _measure(name, quick, scenes_dir, log, pythons)
        res.setdefault("section_seconds", {})[name] = round(time.perf_counter() - s0, 1)
    if "scaling" in res:
        res["scaling_growth"] = {
            "octree": scaling_growth(res["scaling"], True),
            "brute_force": scaling_growth(res["scaling"], False),
        }
    res["load_at_end"] = [round(x, 2) for x in os.getloadavg()]
    res["total_seconds"] = round(time.perf_counter() - t0, 1)
    res["targets"] = report.all_targets(res)
    res["earlier_targets"] = report.earlier_targets(res)
    return res


def write(res: dict, out: str) -> str:
    """benchmark.json and benchmark.md in ``out``; returns the Markdown."""
    with open(os.path.join(out, "benchmark.json"), "w", encoding="utf-8") as fh:
        json.dump(res, fh, indent=2, default=float)
        fh.write("\n")
    md = report.markdown(res)
    md += f"\nTotal run time {res['total_seconds']} s (by section: {res['section_seconds']}); "
    md += f"load at end {res['load_at_end']}.\n"
    with open(os.path.join(out, "benchmark.md"), "w", encoding="utf-8") as fh:
        fh.write(md)
    return md
