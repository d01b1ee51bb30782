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
"""

from __future__ import annotations

import os
import re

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
