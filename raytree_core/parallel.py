"""Both processor cores: the ray trees of a render, in tiles, on a pool of worker processes.

Design:

* What is split. A's and B's primary visibility (primary.py) stays in the calling process; the
  ray trees grown from it (A: one per visible pixel; B: one per cell corner) are the bulk of the
  work and are independent of each other, so they are cut into *tiles*: runs of consecutive
  roots (A's pixels are in row order, so a tile is a band of image lines). Every tree is the
  same whichever process grows it, so the image is the one of a single-process render, bit for
  bit, and so are the ray and culling counts, which are summed over the tiles.
* Workers are plain Python processes (the core has no bpy), started with the ``spawn``
  context: no fork of a process that may hold Blender's state or threads. Each receives the
  scene and the search structure (the octree is built once, in the caller) when it starts, then
  tiles one at a time; a free worker takes the next tile, so an uneven image still keeps both
  cores busy.
* The interpreter. ``spawn`` runs ``sys.executable``; inside Blender that is Blender itself, so
  the worker's interpreter is, in order: the ``RAYTREE_PYTHON`` environment variable; else
  ``sys.executable`` if it is a Python; else a ``python3.X`` / ``python3`` found in
  ``sys.base_prefix`` (Blender's bundled Python, ``<blender>/<version>/python/bin``); else
  ``python3`` on the PATH. The worker gets the caller's ``sys.path`` (multiprocessing passes
  it), so it imports this same raytree_core and numpy.
* Failure and cancel. The caller waits on the workers' pipes *and* their process sentinels, so a
  worker that dies (killed, out of memory) is noticed at once: every worker is terminated and
  joined and WorkerError says which one died and how. ``cancel()`` is polled while waiting; on
  a cancel, likewise, every worker is terminated and joined before RenderCancelled is raised.
  Whatever happens, no worker outlives the render (``WorkerPool`` is a context manager whose
  exit terminates and joins them all).
* Statistics. Ray and culling counts and the named counters of the workers are added to the
  render's. Phase seconds are summed over the processes (CPU seconds spent in each phase);
  the render's total stays wall-clock time.
"""

from __future__ import annotations

import glob
import multiprocessing as mp
import os
import shutil
import sys
import types
from multiprocessing.connection import wait

import numpy as np

from .errors import RenderCancelled
from .rays import Rays

POLL_SECONDS = 0.05  # how often cancel() is polled while the workers run
TILES_PER_WORKER = 16
MIN_TILE = 1024  # roots


class WorkerError(RuntimeError):
    """A worker process died or failed while rendering a tile."""


def python_executable() -> str:
    """The Python interpreter worker processes run (see the module's docstring)."""
    env = os.environ.get("RAYTREE_PYTHON")
    if env:
        if not os.access(env, os.X_OK):
            raise WorkerError(f"RAYTREE_PYTHON={env}: not an executable file")
        return env
    exe = sys.executable or ""
    if os.path.basename(exe).lower().startswith("python"):
        return exe
    v = sys.version_info
    for folder in (os.path.join(sys.base_prefix, "bin"), sys.base_prefix):
        for name in (f"python{v.major}.{v.minor}", f"python{v.major}", "python", "python.exe"):
            found = glob.glob(os.path.join(folder, name))
            if found and os.access(found[0], os.X_OK):
                return found[0]
    found = shutil.which(f"python{v.major}.{v.minor}") or shutil.which("python3")
    if found:
        return found
    raise WorkerError(
        f"no Python interpreter for worker processes (sys.executable is {exe}); "
        "set RAYTREE_PYTHON to one"
    )


def _start_without_main(process) -> None:
    """Starts a spawned process that does not re-run the caller's main script.

    ``spawn`` normally re-imports the parent's ``__main__`` in the child (for functions defined
    there). The worker's function lives in this module, so that is never needed, and it is
    harmful: a script without a ``__name__ == "__main__"`` guard would run again in every worker,
    and inside Blender the main module is Blender's own. So, while the process starts, the main
    module is an empty one (the child's preparation data is taken at start).
    """
    saved = sys.modules.get("__main__")
    sys.modules["__main__"] = types.ModuleType("__main__")
    try:
        process.start()
    finally:
        if saved is not None:
            sys.modules["__main__"] = saved


def _worker(conn, scene, search) -> None:
    """A worker's life: trees of tiles until told to stop (None) or the pipe closes."""
    from .raytree import trace
    from .stats import RenderStats

    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        tile_id, origin, direction, poly, t = task
        stats = RenderStats(scene, "worker")
        try:
            colour, signature = trace(
                scene, Rays.make(origin, direction), poly, t, stats, None, search
            )
        except Exception as exc:  # sent back so the caller can name the failure
            conn.send((tile_id, "error", f"{type(exc).__name__}: {exc}"))
            return
        delta = {
            "rays": stats.rays,
            "culling": stats.culling.as_dict(),
            "seconds": stats.seconds,
            "extra": stats.extra,
        }
        conn.send((tile_id, "ok", (colour, signature, delta)))


class WorkerPool:
    """``workers`` processes that grow the ray trees of tiles of roots."""

    def __init__(self, scene, search, workers: int):
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
        self.scene = scene
        self.workers = int(workers)
        ctx = mp.get_context("spawn")
        exe = python_executable()
        if exe != sys.executable:
            ctx.set_executable(exe)
        self.procs, self.conns = [], []
        try:
            for _ in range(self.workers):
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_worker, args=(child, scene, search), daemon=True)
                _start_without_main(p)
                child.close()
                self.procs.append(p)
                self.conns.append(parent)
        except BaseException:
            self.close()
            raise

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Stops every worker: a polite stop, then terminate, then join; none is left."""
        for conn in self.conns:
            try:
                conn.send(None)
            except (OSError, ValueError):
                pass
        for p in self.procs:
            p.join(timeout=0.5)
        for p in self.procs:
            if p.is_alive():
                p.terminate()
        for p in self.procs:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join()
        for conn in self.conns:
            conn.close()
        self.procs, self.conns = [], []

    def tile_size(self, n: int) -> int:
        from .algorithm_a import roots_per_chunk

        # Many tiles per worker (TILES_PER_WORKER), so that the last ones, handed to whichever
        # worker is free, even out the uneven cost of image regions; not so small that the
        # per-tile cost (a pipe round trip, the search's fixed work per batch) shows.
        per_tile = -(-n // (TILES_PER_WORKER * self.workers))
        return max(MIN_TILE, min(roots_per_chunk(self.scene), per_tile))

    def trace(self, origin, direction, poly, t, stats, monitor, fraction=(0.0, 1.0)):
        """Colours and signatures of roots (as raytree.trace), grown by the workers tile by
        tile; the workers' counts are added to ``stats``."""
        n = len(poly)
        colour = np.zeros((n, 3))
        signature = np.zeros(n, dtype=np.uint64)
        if n == 0:
            return colour, signature
        origin = np.broadcast_to(np.asarray(origin, dtype=np.float64), (n, 3))
        size = self.tile_size(n)
        tiles = [(s, min(n, s + size)) for s in range(0, n, size)]
        pending = list(range(len(tiles)))[::-1]
        busy = {}  # worker index -> tile
        done = 0
        f0, f1 = fraction
        try:
            while done < len(tiles):
                for w in range(self.workers):
                    if w not in busy and pending:
                        k = pending.pop()
                        s, e = tiles[k]
                        self.conns[w].send((k, origin[s:e], direction[s:e], poly[s:e], t[s:e]))
                        busy[w] = k
                if monitor is not None:
                    monitor.check()
                ready = wait(
                    [self.conns[w] for w in busy] + [self.procs[w].sentinel for w in busy],
                    timeout=POLL_SECONDS,
                )
                for w in list(busy):
                    conn, proc = self.conns[w], self.procs[w]
                    if conn in ready or (proc.sentinel in ready and conn.poll()):
                        try:
                            k, status, payload = conn.recv()
                        except EOFError:
                            raise self._died(w) from None
                        if status != "ok":
                            raise WorkerError(f"worker process {w + 1} failed: {payload}")
                        s, e = tiles[k]
                        colour[s:e], signature[s:e] = payload[0], payload[1]
                        _merge(stats, payload[2])
                        del busy[w]
                        done += 1
                        if monitor is not None:
                            monitor.progress(f0 + (f1 - f0) * done / len(tiles), "ray trees")
                    elif proc.sentinel in ready:
                        raise self._died(w)
        except (RenderCancelled, WorkerError, KeyboardInterrupt, OSError):
            self.close()
            raise
        return colour, signature

    def _died(self, w: int) -> WorkerError:
        p = self.procs[w]
        p.join(timeout=1)
        code = p.exitcode
        how = f"killed by signal {-code}" if code is not None and code < 0 else f"exit code {code}"
        return WorkerError(f"worker process {w + 1} (pid {p.pid}) died while rendering ({how})")


def _merge(stats, delta: dict) -> None:
    for k, v in delta["rays"].items():
        stats.rays[k] += v
    for k, v in delta["culling"].items():
        setattr(stats.culling, k, getattr(stats.culling, k) + v)
    for k, v in delta["seconds"].items():
        stats.seconds[k] += v
    for k, v in delta["extra"].items():
        stats.count(k, v)
