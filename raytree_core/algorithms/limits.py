"""Limits that every entry point shares (the core's render(), the CLI, scripts/render_blend.py
and the add-on's settings), so that one rule holds everywhere.

Workers: each worker process holds its own copy of the scene and the search (about 40 MB for a
small scene, more for a large one) and the machine has a handful of cores; 64 is far beyond any
gain and still well inside what a machine can start.

Memory: ``render()`` estimates what a render needs (``estimate_memory``) before it allocates
anything large, and refuses with ResourceError when that is over the limit (``memory_limit``):
the memory the machine has available, or ``RAYTREE_MEMORY_LIMIT``. The estimate is a sum of
parts, each an upper bound of what was measured (tracemalloc peaks of every bundled scene with
every algorithm, 320x240 to 1920x1080, docs/reliability.md):

* ``PIXEL_BYTES`` per pixel: the float64 colour, the polygon ids, the visible pixels' indices,
  the roots' colours and signatures, the float32 result and, afterwards, the PNG encoding's
  float64 temporaries (measured at most 203 bytes per pixel, B-adaptive; A about 85);
* ``WORKER_PIXEL_BYTES`` more per pixel with workers: the roots' directions, polygons and
  distances the caller cuts into tiles;
* ``TREE_BYTES`` per process: the ray trees of one chunk of roots (algorithm_a.roots_per_chunk
  keeps a chunk's tree to a few times 2^15 nodes) with the shadow rays and the search's
  batches (measured at most about 100 MB);
* the scene: ``POLYGON_BYTES`` per polygon and ``VERTEX_BYTES`` per vertex (the polygons'
  arrays and the culling buckets), times ``OCTREE_FACTOR`` for C and D (the octree's cells and
  their lists of polygons);
* per worker process ``WORKER_BYTES`` (an interpreter with numpy), its copy of the scene and
  the search, and its own ``TREE_BYTES``.

A tree that really branches at every hit down to a depth beyond 8 can need more than its
chunk's share; a MemoryError that still happens is reported as such (exit status 1 in the CLI).

Time: before a brute-force render (A, B, B-adaptive) that looks long (``LONG_PAIRS`` pixel x
polygon products or more), ``estimate_time`` times the search on a sample of the camera's rays
and multiplies by the rays the render will shoot (the covered share of the pixels, a shadow ray
per lamp, the reflected and transmitted rays of the hits that have them); when that is over
``LONG_SECONDS`` it times the octree the same way (its build included), so that the CLI and
the add-on can say, as an estimate, how long A would take and what C or D would take instead.
"""

from __future__ import annotations

import os
import re
import time
from dataclasses import dataclass

import numpy as np

from ..errors import ResourceError

MAX_WORKERS = 64

PIXEL_BYTES = 256
WORKER_PIXEL_BYTES = 64
TREE_BYTES = 128 << 20
POLYGON_BYTES = 256
VERTEX_BYTES = 128
OCTREE_FACTOR = 4
WORKER_BYTES = 64 << 20
MEMORY_LIMIT_VARIABLE = "RAYTREE_MEMORY_LIMIT"
_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def check_workers(workers) -> int:
    """``workers`` as an int in 1..MAX_WORKERS; ValueError saying the rule otherwise."""
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)):
        raise ValueError(f"workers must be a whole number from 1 to {MAX_WORKERS}, got {workers!r}")
    if not 1 <= workers <= MAX_WORKERS:
        raise ValueError(f"workers must be from 1 to {MAX_WORKERS}, got {int(workers)}")
    return int(workers)


def estimate_memory(scene, workers: int = 1, octree: bool = False) -> int:
    """Bytes a render of ``scene`` needs at its peak, from the scene's sizes (module doc)."""
    cam = scene.camera
    pixels = int(cam.width) * int(cam.height)
    polygons = scene.polygons
    geometry = POLYGON_BYTES * len(polygons) + VERTEX_BYTES * len(polygons.vertices)
    if octree:
        geometry *= OCTREE_FACTOR
    total = pixels * PIXEL_BYTES + TREE_BYTES + geometry
    if workers > 1:
        total += pixels * WORKER_PIXEL_BYTES + workers * (WORKER_BYTES + TREE_BYTES + geometry)
    return total


def parse_size(text: str) -> int | None:
    """A size such as ``8G``, ``512M``, ``1.5g`` or ``123456789`` (bytes) as bytes; ``none``
    (or ``off``) as None: no limit. ValueError otherwise."""
    t = str(text).strip().lower()
    if t in ("none", "off"):
        return None
    m = re.fullmatch(r"(\d+(?:\.\d*)?)\s*([kmgt]?)i?b?", t)
    if not m or float(m.group(1)) <= 0:
        raise ValueError("not a size (use e.g. 8G, 512M, a number of bytes, or none)")
    return int(float(m.group(1)) * _UNITS[m.group(2)])


def _meminfo_available() -> int | None:
    try:
        with open("/proc/meminfo", "rb") as fh:
            for line in fh:
                if line.startswith(b"MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _cgroup_available() -> int | None:
    """What the process's cgroup (v2: memory.max less memory.current) still allows, if set."""
    try:
        with open("/proc/self/cgroup") as fh:
            path = next(line.split("::", 1)[1].strip() for line in fh if line.startswith("0::"))
        folder = "/sys/fs/cgroup" + path
        with open(os.path.join(folder, "memory.max")) as fh:
            top = fh.read().strip()
        if top == "max":
            return None
        with open(os.path.join(folder, "memory.current")) as fh:
            return max(0, int(top) - int(fh.read().strip()))
    except (OSError, ValueError, StopIteration):
        return None


def machine_available() -> int | None:
    """Memory available to a new render: MemAvailable (/proc/meminfo), else the free physical
    pages (os.sysconf), and no more than the cgroup allows; None where nothing tells."""
    found = _meminfo_available()
    if found is None:
        try:
            found = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (AttributeError, ValueError, OSError):
            found = None
    group = _cgroup_available()
    known = [x for x in (found, group) if x is not None]
    return min(known) if known else None


def memory_limit() -> tuple[int | None, str]:
    """(bytes, where it comes from): ``RAYTREE_MEMORY_LIMIT`` if set, else the memory the
    machine has available; None when there is no limit. ValueError for a bad variable."""
    text = os.environ.get(MEMORY_LIMIT_VARIABLE)
    if text is not None and text.strip():
        try:
            return parse_size(text), MEMORY_LIMIT_VARIABLE
        except ValueError as exc:
            raise ValueError(f"{MEMORY_LIMIT_VARIABLE}={text[:40]!r}: {exc}") from None
    return machine_available(), f"the memory available now; {MEMORY_LIMIT_VARIABLE} sets another"


def _gb(n: int) -> str:
    return f"{n / (1 << 30):.1f} GiB" if n >= 1 << 30 else f"{n / (1 << 20):.0f} MiB"


def check_memory(scene, workers: int = 1, octree: bool = False, limit="auto") -> int:
    """The estimate (``estimate_memory``); ResourceError, one line naming it and the limit, when
    it is over ``limit`` (bytes; None: no limit; "auto": ``memory_limit()``)."""
    need = estimate_memory(scene, workers, octree)
    source = "the limit given"
    if isinstance(limit, str) and limit == "auto":
        limit, source = memory_limit()
    if limit is not None and need > limit:
        cam = scene.camera
        raise ResourceError(
            f"a {cam.width} x {cam.height} render with {workers} worker(s) needs about "
            f"{_gb(need)} of memory, over the limit of {_gb(limit)} ({source})"
        )
    return need


LONG_SECONDS = 60.0  # a brute-force render estimated longer than this is announced
LONG_PAIRS = 10**8  # pixels x polygons below this: seconds at most, no estimate (issue figures)
SAMPLE_PAIRS = 8_000_000  # ray x polygon pairs of the brute force's timed sample
SAMPLE_RAYS = (16, 2048)  # the fewest and the most sampled rays of the brute force
OCTREE_SAMPLE_RAYS = 8192  # the octree's sample: its cost per ray falls with the batch
B_ROOTS = 0.9  # B's rays against A's where it is estimated: dense meshes (0.93 measured, 10k)
# The sample's seconds per ray against a whole render's (CPU time, scanned_scene 3k-70k
# polygons, 160x120 to 640x480): random rays cost more than a render's coherent chunks, whose
# primary visibility is found on the screen, not by rays.
CALIBRATION = {"brute force": 1 / 3.0, "octree": 1 / 1.8}


@dataclass
class TimeEstimate:
    """An estimate, in seconds, of a render's time on ``workers`` processes (``octree``: what
    the octree variant would take, None when it was not timed)."""

    algorithm: str
    polygons: int
    workers: int
    seconds: float
    octree: float | None = None
    octree_algorithm: str = "C"

    def line(self) -> str:
        text = (
            f"{self.algorithm} on {self.polygons:,} polygons: about "
            f"{duration(self.seconds)} on {self.workers} worker(s) (an estimate)"
        )
        if self.octree is not None:
            text += (
                f"; {self._octree_name()} would take about {duration(self.octree)}: {self.advice()}"
            )
        return text

    def _octree_name(self) -> str:
        name = self.octree_algorithm
        return name if " " in name else f"{name} (octree)"

    def advice(self) -> str:
        """The option that runs the octree variant: its letter, or (B-adaptive, which has
        none) the search option."""
        if " " in self.octree_algorithm:
            return "--search octree"
        return f"--algorithm {self.octree_algorithm}"


def duration(seconds: float) -> str:
    """``seconds`` as a person says it: 15 s, 4 min, 2 h."""
    if seconds < 90:
        return f"{max(1, round(seconds))} s"
    if seconds < 90 * 60:
        return f"{round(seconds / 60)} min"
    return f"{seconds / 3600:.1f} h".replace(".0 h", " h")


def _sample_rays(scene, count: int):
    from ..geometry.rays import Rays

    cam = scene.camera
    rng = np.random.default_rng(1987)  # the same sample every time: the same estimate
    flat = rng.integers(0, cam.width * cam.height, size=count)
    rows, cols = np.divmod(flat, cam.width)
    return Rays.make(cam.eye, cam.directions(rows, cols))


def _seconds_per_ray(search, rays, scene) -> tuple[float, np.ndarray]:
    """Seconds per ray of ``search``: the sample's nearest hits, then a shadow ray from each
    hit to every lamp (most of a render's rays, and most of its time, are shadow rays)."""
    from ..accel.culling import CullingCounters
    from ..geometry.rays import Rays

    counters = CullingCounters()
    t0 = time.process_time()  # CPU time: the same on a busy machine as on a quiet one
    poly, t = search.intersect(rays, counters)
    hit = poly >= 0
    point = rays.origin[hit] + rays.direction[hit] * t[hit, None]
    kt = scene.materials.kt[scene.polygons.material]
    shot = len(rays)
    for light in scene.lights:
        to_light = light.position - point
        dist = np.linalg.norm(to_light, axis=1)
        d = to_light / np.maximum(dist, 1e-12)[:, None]
        search.transmittance(Rays.make(point, d, dist, skip=poly[hit]), kt, counters)
        shot += len(point)
    return (time.process_time() - t0) / shot, poly


def _rays_per_pixel(scene, hit_polygons: np.ndarray) -> float:
    """Rays per pixel: the primary ray where a polygon is seen, a shadow ray per lamp, and a
    reflected or transmitted ray per level of depth where the material has ks or kt."""
    hits = hit_polygons[hit_polygons >= 0]
    if len(hits) == 0:
        return 1.0
    mat = scene.polygons.material[hits]
    m = scene.materials
    branching = (m.ks[mat] > 0).astype(float) + (m.kt[mat] > 0)
    deeper = 1.0 + float(branching.mean()) * max(0, scene.max_depth - 1)
    return len(hits) / len(hit_polygons) * (1 + len(scene.lights)) * deeper


def estimate_time(scene, spec, mesh: int = 4, workers: int = 1, long=None):
    """A TimeEstimate of a brute-force render (``spec``: table.Algorithm) or None when the
    render is short (under LONG_PAIRS, or estimated under ``long`` seconds, LONG_SECONDS by
    default) or not a brute
    force. Timed: a sample of the camera's rays on the brute force, then, for a long one, on
    the octree (module doc)."""
    from ..accel import MIN_POLYGONS, make_search
    from ..accel.brute_force import BruteForce
    from .table import TABLE

    cam = scene.camera
    n, pixels = len(scene.polygons), int(cam.width) * int(cam.height)
    if spec.search != "brute force" or n * pixels < LONG_PAIRS:
        return None
    lo, hi = SAMPLE_RAYS
    rays = _sample_rays(scene, int(np.clip(SAMPLE_PAIRS // max(1, n), lo, hi)))
    per_ray, poly = _seconds_per_ray(BruteForce(scene.polygons), rays, scene)
    share = B_ROOTS if spec.base == "B" and mesh > 1 else 1.0
    total = pixels * share * _rays_per_pixel(scene, poly)
    seconds = total * per_ray * CALIBRATION["brute force"] / workers
    if seconds < (LONG_SECONDS if long is None else long):
        return None
    if n < MIN_POLYGONS:  # C and D run this same brute force here: nothing else to offer
        return TimeEstimate(spec.name, n, workers, seconds)
    t0 = time.process_time()
    octree = make_search(scene.polygons, MIN_POLYGONS)
    build = time.process_time() - t0
    per_ray_octree, _ = _seconds_per_ray(octree, _sample_rays(scene, OCTREE_SAMPLE_RAYS), scene)
    same = [
        a.name
        for a in TABLE
        if a.search == "octree" and (a.base, a.adaptive) == (spec.base, spec.adaptive)
    ]
    other = same[0] if same else f"{spec.name} over the octree"  # (B-adaptive: no letter)
    octree_seconds = build + total * per_ray_octree * CALIBRATION["octree"] / workers
    return TimeEstimate(spec.name, n, workers, seconds, octree_seconds, other)


# Comparisons (mesh sizes, Cycles) over the octree above this many polygons: brute force takes
# twice C's time there and grows with the count (A/C, CPU time, scanned_scene at 160x120: 0.35
# at 109 polygons, 0.59 at 301, 1.9 at 973; 4.5 at 3,073 and 14 at 10,093, docs/performance.md).
COMPARE_OCTREE_POLYGONS = 1000


def comparison_search(scene) -> str | None:
    """The search a comparison's renders use: "octree" (A is then C, B is D) on a scene of more
    than COMPARE_OCTREE_POLYGONS polygons, None (the paper's brute force) otherwise."""
    return "octree" if len(scene.polygons) > COMPARE_OCTREE_POLYGONS else None


def comparison_note(scene, search) -> str:
    """The line a comparison says about its search."""
    n = len(scene.polygons)
    if search == "octree":
        return (
            f"{n:,} polygons: A and B over the octree (that is C and D), brute force would be "
            f"slow above {COMPARE_OCTREE_POLYGONS:,}"
        )
    return f"{n:,} polygons: A and B by brute force, as the paper"
