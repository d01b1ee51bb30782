"""Both processor cores: the ray trees of a render, in tiles, on a pool of worker processes.

Design:

* What is split. The primary visibility (primary.py cuts the image into bands of screen lines,
  each computed alone: worker k of K takes bands k, k + K, ...), then the ray trees grown from
  it (A: one per visible pixel; B: one per cell corner), cut into *tiles*: runs of consecutive
  roots (A's pixels are in row order, so a tile is a band of image lines). A band or a tree is
  the same whichever process computes it, so the image is the one of a single-process render,
  bit for bit, and so are the ray and culling counts, which are summed over the tasks.
* Workers are plain Python processes (the core has no bpy), started with the ``spawn``
  context: no fork of a process that may hold Blender's state or threads. Each receives the
  scene and the search structure (the octree is built once, in the caller) when it starts, and
  builds its own RenderContext from them (context.py; its shading model chosen from the scene
  there, so nothing more crosses the pipe), then tiles one at a time; a free worker takes the
  next tile, so an uneven image still keeps both cores busy.
* The interpreter. ``spawn`` runs ``sys.executable``; inside Blender that is Blender itself, or
  (Debian's Blender) whatever ``python3.X`` comes first on the PATH, which may be another
  installation whose numpy does not load. The worker's interpreter is, in order: the
  ``RAYTREE_PYTHON`` environment variable; inside Blender, the Python of ``sys.base_prefix``
  (Blender's bundled ``<blender>/<version>/python/bin/python3.X``, or the system's for a
  distribution's Blender), then ``sys.executable`` if it is a Python; elsewhere
  ``sys.executable`` (if a Python), then the one of ``sys.base_prefix``; last ``python3`` on
  the PATH. The worker gets the caller's ``sys.path`` (multiprocessing passes it), so it
  imports this same raytree_core and numpy.
* Failure and cancel. The caller waits on the workers' pipes *and* their process sentinels, so a
  worker that dies (killed, out of memory) is noticed at once: every worker is terminated and
  joined and WorkerError says which one died and how. ``cancel()`` is polled while waiting; on
  a cancel, likewise, every worker is terminated and joined before RenderCancelled is raised.
  Whatever happens, no worker outlives the render (``WorkerPool`` is a context manager whose
  exit terminates and joins them all).
* Statistics. Ray and culling counts and the named counters of the workers are added to the
  render's. The ray trees' phase seconds are summed over the processes (CPU seconds spent in
  each phase); the primary visibility counts as the caller's wall time waiting for it; the
  render's total stays wall-clock time.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import shutil
import sys
import types
from multiprocessing.connection import wait

import numpy as np

from ..errors import RenderCancelled, WorkerError
from ..geometry.rays import Rays

POLL_SECONDS = 0.05  # how often cancel() is polled while the workers run
TILES_PER_WORKER = 16
MIN_TILE = 1024  # roots


def _inside_blender() -> bool:
    """True when this Python is embedded in the Blender program (not bpy as a module)."""
    app = getattr(sys.modules.get("bpy"), "app", None)
    binary = getattr(app, "binary_path", "") or ""
    return os.path.basename(binary).lower().startswith("blender")


def _drop_blender_main_alias() -> None:
    """Keeps Blender from crashing at exit after a render with workers.

    multiprocessing's first import aliases the current main module as
    ``sys.modules["__mp_main__"]``. Blender runs a ``--python`` script (or a text block) in a
    temporary main module that it frees afterwards, and Blender 3.4 then segfaults at exit,
    in addon_utils.disable_all, when it walks sys.modules and meets the dangling alias. The
    alias is only needed in a *child* process (where spawn re-creates it), never in the
    caller, so inside Blender it is dropped.
    """
    if _inside_blender() and sys.modules.get("__mp_main__") is sys.modules.get("__main__"):
        sys.modules.pop("__mp_main__", None)


_drop_blender_main_alias()


def _prefix_python() -> str | None:
    """The interpreter installed with this Python's standard library (``sys.base_prefix``):
    for Blender, its bundled Python (or, for a distribution's Blender, the system's), the one
    whose compiled modules (numpy) fit the ``sys.path`` the worker inherits."""
    v = sys.version_info
    for folder in (os.path.join(sys.base_prefix, "bin"), sys.base_prefix):
        for name in (f"python{v.major}.{v.minor}", f"python{v.major}", "python", "python.exe"):
            path = os.path.join(folder, name)
            if os.path.isfile(path) and os.access(path, os.X_OK):
                return path
    return None


def python_executable() -> str:
    """The Python interpreter worker processes run (see the module's docstring)."""
    env = os.environ.get("RAYTREE_PYTHON")
    if env:
        if not (os.path.isfile(env) and os.access(env, os.X_OK)):
            raise WorkerError(f"RAYTREE_PYTHON={env}: not an executable file")
        return env
    exe = sys.executable or ""
    is_python = os.path.basename(exe).lower().startswith("python")
    # Inside Blender sys.executable is Blender, or a "python3.X" found on the PATH that may be
    # another installation (a pyenv shim, say) whose numpy does not load: the prefix's first.
    if _inside_blender():
        candidates = [_prefix_python(), exe if is_python else None]
    else:
        candidates = [exe if is_python else None, _prefix_python()]
    v = sys.version_info
    candidates.append(shutil.which(f"python{v.major}.{v.minor}") or shutil.which("python3"))
    for found in candidates:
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
    """A worker's life: tasks until told to stop (None) or the pipe closes. A task is
    ("trace", roots) for the trees of a tile of roots, or ("primary", (k, K)) for a share of
    the primary visibility's bands. The worker's own RenderContext holds the scene and search
    it received; the shading model is chosen from the scene once, here."""
    from .context import RenderContext
    from .primary import visible_polygons
    from .raytree import trace
    from .stats import RenderStats

    model = None
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        task_id, kind, args = task
        ctx = RenderContext(scene, search, RenderStats(scene, "worker"), model=model)
        model = ctx.model
        stats = ctx.stats
        try:
            if kind == "trace":
                origin, direction, poly, t = args
                result = trace(ctx, Rays.make(origin, direction), poly, t)
            else:  # timed by the caller, whose phase "shooting_rays" waits for it
                result = visible_polygons(scene, stats, None, band_share=args[:2], rows=args[2])
        except Exception as exc:  # sent back so the caller can name the failure
            conn.send((task_id, "error", f"{type(exc).__name__}: {exc}"))
            return
        delta = {
            "rays": stats.rays,
            "culling": stats.culling.as_dict(),
            "seconds": stats.seconds,
            "extra": stats.extra,
        }
        conn.send((task_id, "ok", (result, delta)))


class WorkerPool:
    """``workers`` processes that grow the ray trees of tiles of roots."""

    def __init__(self, scene, search, workers: int):
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
        self.scene = scene
        self.workers = int(workers)
        ctx = mp.get_context("spawn")
        exe = python_executable()
        # Always set: the executable is a global of multiprocessing.spawn, so a choice made for
        # an earlier pool (another RAYTREE_PYTHON) would otherwise stay.
        ctx.set_executable(exe)
        self.procs, self.conns = [], []
        try:
            for _ in range(self.workers):
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_worker, args=(child, scene, search), daemon=True)
                self.procs.append(p)
                self.conns.append(parent)
                _start_without_main(p)
                child.close()
        except OSError as exc:  # e.g. the interpreter exited at once: the pipe broke
            self.close()
            raise WorkerError(f"cannot start a worker process with {exe}: {exc}") from None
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
        started = [p for p in self.procs if p.pid is not None]
        for p in started:
            p.join(timeout=0.5)
        for p in started:
            if p.is_alive():
                p.terminate()
        for p in started:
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

    def trace(self, ctx, origin, direction, poly, t, fraction=(0.0, 1.0)):
        """Colours and signatures of roots (as raytree.trace), grown by the workers tile by
        tile; the workers' counts are added to ``ctx.stats``."""
        n = len(poly)
        colour = np.zeros((n, 3))
        signature = np.zeros(n, dtype=np.uint64)
        if n == 0:
            return colour, signature
        origin = np.broadcast_to(np.asarray(origin, dtype=np.float64), (n, 3))
        size = self.tile_size(n)
        tiles = [(s, min(n, s + size)) for s in range(0, n, size)]
        tasks = [("trace", (origin[s:e], direction[s:e], poly[s:e], t[s:e])) for s, e in tiles]

        def store(k, result):
            s, e = tiles[k]
            colour[s:e], signature[s:e] = result

        self._run(tasks, store, ctx, fraction, "ray trees")
        return colour, signature

    def primary(self, ctx, rows=None):
        """primary.visible_polygons, its bands shared among the workers (k, k + K, ...)."""
        cam = self.scene.camera
        ids = np.full((cam.height, cam.width), -1, dtype=np.int64)
        K = self.workers
        tasks = [("primary", (k, K, rows)) for k in range(K)]

        def store(k, result):
            mine = result >= 0  # a pixel is in one band, so in one share
            ids[mine] = result[mine]

        self._run(tasks, store, ctx, (0.0, 0.05), "primary rays")
        return ids

    def _run(self, tasks, store, ctx, fraction, phase):
        """Hands the tasks to free workers until all are done; ``store(k, result)`` takes the
        result of task k, the workers' counts go to ``ctx.stats``. Polls ``cancel`` (through
        ``ctx.monitor``) and watches for dead workers all the while."""
        stats, monitor = ctx.stats, ctx.monitor
        pending = list(range(len(tasks)))[::-1]
        busy = {}  # worker index -> task
        done = 0
        f0, f1 = fraction
        try:
            while done < len(tasks):
                for w in range(self.workers):
                    if w not in busy and pending:
                        k = pending.pop()
                        try:
                            self.conns[w].send((k, *tasks[k]))
                        except OSError:  # the worker is gone (it may have died starting)
                            raise self._died(w) from None
                        busy[w] = k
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
                        except (EOFError, OSError):  # closed, or reset by a dying worker
                            raise self._died(w) from None
                        if status != "ok":
                            raise WorkerError(f"worker process {w + 1} failed: {payload}")
                        store(k, payload[0])
                        _merge(stats, payload[1])
                        del busy[w]
                        done += 1
                        monitor.progress(f0 + (f1 - f0) * done / len(tasks), phase)
                    elif proc.sentinel in ready:
                        raise self._died(w)
        except (RenderCancelled, WorkerError, KeyboardInterrupt, OSError):
            self.close()
            raise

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
