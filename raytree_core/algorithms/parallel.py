"""Both processor cores: the ray trees of a render, in tiles, on a pool of worker processes.

Design:

* What is split. The primary visibility (primary.py cuts the image into bands of screen lines,
  each computed alone: with K workers, task k of 4K takes bands k, k + 4K, ...), then the ray
  trees grown from it (A: one per visible pixel; B: one per cell corner), cut into *tiles*:
  runs of consecutive roots (A's pixels are in row order, so a tile is a band of image lines).
  A band or a tree is the same whichever process computes it and whatever roots share its
  tile, so the image is the one of a single-process render, bit for bit, and so are the ray
  and culling counts, which are summed over the tasks.
* Workers are plain Python processes (the core has no bpy), started with the ``spawn``
  context: no fork of a process that may hold Blender's state or threads. Each receives the
  scene and the search structure (the octree is built once, in the caller) through its pipe,
  then tasks one at a time; a free worker takes the next tile, so an uneven image still keeps
  both cores busy. Every task runs ``run_task``, in a worker, in the caller or on a Dask
  cluster (cluster.py) alike.
* Workers start only for a job worth it: the caller runs the first tasks itself, timed, and
  starts them when what is left would take more than GAIN_SECONDS here (for the primary
  visibility, the ray trees that follow count too: they cost at least as much). The caller is
  one of the ``workers``: it starts ``workers - 1`` processes and keeps taking tasks itself, so
  that two workers are two busy processes on two cores, not three, and one scene fewer goes
  through a pipe. The last tiles are smaller (TAIL_SPLIT) so that the processes finish together.
* The interpreter. ``spawn`` runs ``sys.executable``; inside Blender that is Blender itself, or
  (Debian's Blender) whatever ``python3.X`` comes first on the PATH, which may be another
  installation whose numpy does not load. The worker's interpreter is, in order: the
  ``RAYTREE_PYTHON`` environment variable; inside Blender, the Python of ``sys.base_prefix``
  (Blender's bundled ``<blender>/<version>/python/bin/python3.X``, or the system's for a
  distribution's Blender), then ``sys.executable`` if it is a Python; elsewhere
  ``sys.executable`` (if a Python), then the one of ``sys.base_prefix``; last ``python3`` on
  the PATH. The worker gets the caller's ``sys.path`` (multiprocessing passes it), so it
  imports this same raytree_core and numpy.
* Failure, cancel, signals. The caller waits on the workers' pipes *and* their process
  sentinels, so a worker that dies (killed, out of memory) is noticed at once: every worker is
  killed and joined and WorkerError says which one died and how. ``cancel()`` is polled while
  waiting; on a cancel, likewise, every worker is killed before RenderCancelled is raised. A
  worker sends a heartbeat from a thread; one silent for NO_PROGRESS_SECONDS (stopped, say) is
  reported and killed. Workers ignore Ctrl-C (the caller stops them) and die with the caller
  (PR_SET_PDEATHSIG on Linux; a closed pipe everywhere), quietly. Whatever happens, no worker
  outlives the render (``WorkerPool`` is a context manager whose exit stops them all).
* Statistics. Ray and culling counts and the named counters of the workers are added to the
  render's. The ray trees' phase seconds are summed over the processes (CPU seconds spent in
  each phase); the primary visibility counts as the caller's wall time waiting for it; the
  render's total stays wall-clock time.
"""

from __future__ import annotations

import atexit
import copy
import ctypes
import functools
import multiprocessing as mp
import multiprocessing.spawn  # spawn's interpreter, put back after a start (WorkerPool.start)
import os
import pickle
import queue
import shutil
import signal
import sys
import threading
import time
import types
from collections import deque

import numpy as np

from ..errors import WorkerError
from ..geometry.rays import Rays
from .context import Deferred, built

POLL_SECONDS = 0.05  # how often cancel() is polled while the workers run
TILES_PER_WORKER = 4  # the first tiles: a 4 x workers-th of the roots each (at most a chunk)
MIN_TILE = 1024  # roots
PRIMARY_SHARES_PER_WORKER = 4  # tasks of primary visibility per worker
# Tasks a worker holds at once: one, the next handed it by its link's thread as it answers
# (_refill), so that it never waits for the caller's own task to end and the last tiles go
# to whichever process is free (70k scan, two new workers: 1.37 s against 1.41 s with two).
AHEAD = 1
PRIMARY_AFTER = 3.0  # ray trees per primary visibility, at least (3.8 cube 1080p, 16 scan 70k C)
TAIL_SPLIT = 8  # the last tiles are down to this many times smaller (_cut)
GUIDED = 2  # a tile is at most this many times fewer roots per process than are left (_cut)
HEARTBEAT_SECONDS = 0.5  # a worker tells the caller it runs, this often
NO_PROGRESS_SECONDS = 60.0  # silence after which a worker is declared stuck (env overrides)
START_SECONDS = 60.0  # the watchdog's limit for a worker never heard from yet
STOP_SECONDS = 0.5  # a polite stop's wait before SIGKILL
GAIN_SECONDS = 2.0  # workers start only for a job that would take longer in the caller (0: always)
# With standby workers waiting (a render with keep=True before), starting costs only the scene's
# trip through a pipe: worth it for a job of this many seconds.
STANDBY_GAIN_SECONDS = 0.1
# A job at least this big starts its worker processes at the render's start (start_early).
EARLY_PIXELS = 1 << 18
EARLY_POLYGONS = 1 << 14
PR_SET_PDEATHSIG = 1  # linux/prctl.h
# glibc's malloc in a worker process (environment variables read at its start; other C
# libraries ignore them): freed memory is kept for the next numpy temporary instead of going
# back to the system (the default trims the heap's top, and maps temporaries above a threshold
# that starts at 128 kB, so that every tile faulted its pages in anew). F12 at 1080p, 2 kept
# workers, the worker's page faults: 27-50k per render with the defaults, about 1k with these;
# F12 0.395-0.41 s against 0.35-0.36 s. The Dask workers get the same (the benchmark's
# DASK_CONFIG, docs/performance.md). A standby worker gives its memory back (malloc_trim).
WORKER_MALLOC = {"MALLOC_TRIM_THRESHOLD_": str(1 << 30), "MALLOC_MMAP_THRESHOLD_": str(1 << 25)}
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # mallopt's parameters (glibc's malloc.h)


def keep_freed_memory() -> bool:
    """In a process of RayTree's own (the command line, the benchmark): glibc's malloc as a
    worker's (WORKER_MALLOC), set in the running process (mallopt). Otherwise how fast a
    render runs depends on what the process allocated before: glibc raises its mmap threshold
    only after freeing a mapped block, so a process that once freed a 20 MB block rendered the
    70k scan in 2.28 s, and one that had not in 2.38-2.58 s, with three times the page faults.
    Not done in a process that only calls render() (Blender's): its malloc is its own. Whether
    it took effect (glibc only)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None)
        trim = int(WORKER_MALLOC["MALLOC_TRIM_THRESHOLD_"])
        mmap = int(WORKER_MALLOC["MALLOC_MMAP_THRESHOLD_"])
        return (
            libc.mallopt(M_TRIM_THRESHOLD, trim) == 1 and libc.mallopt(M_MMAP_THRESHOLD, mmap) == 1
        )
    except (OSError, AttributeError):  # no mallopt: another C library
        return False


def _inside_blender() -> bool:
    """True when this Python is embedded in the Blender program (not bpy as a module)."""
    app = getattr(sys.modules.get("bpy"), "app", None)
    binary = getattr(app, "binary_path", "") or ""
    return os.path.basename(binary).lower().startswith("blender")


def drop_blender_main_alias() -> None:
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


drop_blender_main_alias()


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


def spawn_context():
    """multiprocessing's ``spawn`` context with the worker interpreter (python_executable).
    Set every time: the executable is a global of multiprocessing.spawn, so a choice made for
    an earlier pool (another RAYTREE_PYTHON) would otherwise stay."""
    ctx = mp.get_context("spawn")
    ctx.set_executable(python_executable())
    return ctx


def start_without_main(process) -> None:
    """Starts a spawned process that does not re-run the caller's main script, and that is
    born deaf to Ctrl-C.

    ``spawn`` normally re-imports the parent's ``__main__`` in the child (for functions defined
    there). The worker's function lives in this module, so that is never needed, and it is
    harmful: a script without a ``__name__ == "__main__"`` guard would run again in every worker,
    and inside Blender the main module is Blender's own. So, while the process starts, the main
    module is an empty one (the child's preparation data is taken at start).

    Ctrl-C in a terminal interrupts the whole process group. The caller stops its workers
    itself, so a worker must not print a KeyboardInterrupt traceback, not even while it is
    still importing numpy: it is started with SIGINT ignored (an ignored signal stays ignored
    through fork and exec, and Python then installs no handler; a blocked mask would not do,
    multiprocessing's fork_exec clears it). Only the main thread may change a signal's
    handler, so elsewhere (Blender's render thread) the worker ignores SIGINT from its first
    line on. A Ctrl-C in the few milliseconds of a start is ignored by the caller too.
    """
    saved = sys.modules.get("__main__")
    sys.modules["__main__"] = types.ModuleType("__main__")
    main_thread = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main_thread else None
    # The worker's malloc settings (WORKER_MALLOC), in its environment only: spawn's child
    # inherits the caller's at its start; one the user set is left as it is.
    added = [k for k in WORKER_MALLOC if k not in os.environ]
    os.environ.update({k: WORKER_MALLOC[k] for k in added})
    try:
        process.start()
    finally:
        for k in added:
            os.environ.pop(k, None)
        if main_thread and old is not None:  # (None: a handler installed outside Python)
            signal.signal(signal.SIGINT, old)
        if saved is not None:
            sys.modules["__main__"] = saved


# OpenBLAS's entry points, in numpy's wheels (1.26: openblas64_, 2.x: scipy_openblas64_) and in
# a system OpenBLAS; a reference BLAS (Debian's numpy) has none and runs on one thread anyway.
_BLAS_SETTERS = (
    "openblas_set_num_threads64_",
    "scipy_openblas_set_num_threads64_",
    "openblas_set_num_threads",
)


def _loaded_openblas():
    """(set, get) of the thread count of each OpenBLAS this process has loaded (Linux: from
    /proc/self/maps; elsewhere none are found, and nothing changes)."""
    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as fh:
            paths = {line.split()[-1] for line in fh if "openblas" in line.lower()}
    except OSError:
        return []
    found = []
    for path in sorted(p for p in paths if os.path.isabs(p)):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _BLAS_SETTERS:
            setter = getattr(lib, name, None)
            getter = getattr(lib, name.replace("_set_", "_get_"), None)
            if setter is not None and getter is not None:
                found.append((setter, getter))
                break
    return found


def blas_threads(n: int | None):
    """Sets OpenBLAS's threads in this process to ``n`` (None: leaves them); returns the
    previous counts, for ``restore_blas_threads``.

    Why: OpenBLAS starts a thread per core and, after a matrix product, keeps it spinning for a
    while. In one process that costs little (5 % more processor time than wall time on the
    70k scan, the same wall time); with two processes on two cores, each one's spinning thread
    takes the other's core: 2 workers on the 70k scan went from 2.25-2.6 s to 2.06 s with one
    BLAS thread each. The workers (processes of their own) take 1 for good, the caller while
    its pool runs."""
    libs = _loaded_openblas() if n is not None else []
    before = [(setter, int(getter())) for setter, getter in libs]
    for setter, _ in before:
        setter(int(n))
    return before


def restore_blas_threads(before) -> None:
    for setter, count in before:
        setter(count)


def _quiet_child(parent_pid: int) -> None:
    """A worker's first act: Ctrl-C ignored, and death with its caller.

    On Linux the kernel kills the worker when the caller dies (prctl PR_SET_PDEATHSIG: SIGKILL,
    which also ends a stopped process); everywhere, a worker whose pipe closes leaves at once
    and quietly, and the heartbeat finds a closed pipe within HEARTBEAT_SECONDS even in the
    middle of a tile."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no libc to call: the pipe rule alone holds
            pass
    if os.getppid() != parent_pid:  # the caller died before prctl took effect
        os._exit(0)


def _give_memory_back() -> None:
    """A standby worker returns the memory its malloc kept (WORKER_MALLOC) to the system."""
    if sys.platform.startswith("linux"):
        try:
            ctypes.CDLL(None).malloc_trim(0)
        except (OSError, AttributeError):  # not glibc: nothing was kept beyond its default
            pass


def run_task(scene, search, kind, args, model=None, monitor=None, memo=None):
    """One task, in whichever process runs it (a local worker, a Dask worker or the caller):
    ("trace", (origin, direction, poly, t)) gives the colours and signatures of a tile of
    roots (raytree.trace); ("pixels", (pix, poly)) those of the primary rays of pixels;
    ("primary", (k, K, rows)) the visible polygon of the pixels of bands k, k + K, ...
    (primary.visible_polygons; only the screen lines ``rows`` of a render region, or all for
    None) as (pixels, polygon). Returns (result, counts, model): the task's ray and culling
    counts, and the shading model to reuse next time. The caller's own tasks pass its
    ``monitor``, so that a cancel is heard within them too. ``memo``: a dict that the process
    keeps for the render's scene, across its tasks (the primary visibility's screen set-up,
    computed once however many shares of bands it gets)."""
    from .algorithm_a import pixel_roots
    from .context import RenderContext
    from .primary import PAIR_BUDGET, screen_setup, visible_pixels
    from .raytree import trace
    from .stats import Monitor, RenderStats

    stats = RenderStats(scene, "worker")
    ctx = RenderContext(scene, search, stats, monitor or Monitor(), model=model)
    if kind == "trace":
        origin, direction, poly, t = args
        result = trace(ctx, Rays.make(origin, direction), poly, t)
    elif kind == "pixels":
        pix, poly = args
        rays, t = pixel_roots(scene, pix, poly)
        result = trace(ctx, rays, poly, t)
    else:
        k, K, rows = args
        # Bands of a K-th of primary.PAIR_BUDGET, so that every one of the K shares has some.
        budget = max(1, PAIR_BUDGET // K)
        if memo is not None and "screen" not in memo:
            memo["screen"] = screen_setup(scene)
        setup = memo["screen"] if memo is not None else None
        result = visible_pixels(scene, ctx.stats, monitor, (k, K), rows, budget, setup)
    s = ctx.stats
    counts = {"rays": s.rays, "culling": s.culling.as_dict(), "seconds": s.seconds}
    counts["extra"] = s.extra
    return result, counts, ctx.model


BEAT = (-1, "beat", None)


# Messages to a worker besides tasks: (SCENE, scene, search or None), (SEARCH, search),
# (MEMO, entries of the caller's run_task memo), (RELEASE,)
SCENE, SEARCH, MEMO, RELEASE = "scene", "search", "memo", "release"


def _heartbeat(send) -> None:
    """Tells the caller every HEARTBEAT_SECONDS that this process runs, however long its tile;
    a stopped process sends nothing (its threads stop with it)."""
    while True:
        time.sleep(HEARTBEAT_SECONDS)
        try:
            send(BEAT, beat=True)
        except (OSError, ValueError):  # the caller is gone
            os._exit(0)


def _worker(conn, parent_pid: int) -> None:
    """A worker's life: a render's scene and search (SCENE; the search may come later, in
    SEARCH, before the first task that needs it), then its tasks (task_id, kind, args), then
    RELEASE (the scene dropped: the worker waits, idle and silent, for the next render's
    scene) or None (or a closed pipe) to leave. It leaves with os._exit: nothing to flush,
    and no interpreter teardown for the caller to wait for."""
    _quiet_child(parent_pid)
    blas_threads(1)  # (the caller's own process is the other core's: see blas_threads)
    lock = threading.Lock()
    holding = threading.Event()  # a render's scene is held: only then the heartbeat beats

    def send(message, beat=False):
        with lock:  # the heartbeat's thread sends too
            if beat and not holding.is_set():  # idle between renders: nobody listens
                return
            conn.send(message)

    threading.Thread(target=_heartbeat, args=(send,), daemon=True).start()
    try:
        send(BEAT)  # up: Python, numpy and this package are loaded (_Link.up)
        scene = search = model = None
        memo: dict = {}  # (run_task's, for the scene held)
        while (message := _receive(conn)) is not None:
            if message[0] == SCENE:
                (_, scene, search), model, memo = message, None, {}
                holding.set()
                send(BEAT)  # ready: the caller hands tasks only to a worker that holds the scene
            elif message[0] == SEARCH:  # (built by the caller while this worker had tasks)
                search = _attached(message[1], scene)
            elif message[0] == MEMO:  # (the caller's screen set-up: not made twice)
                memo.update(message[1])
            elif message[0] == RELEASE:  # idle until the next SCENE: silent, holding nothing
                scene = search = model = None
                memo = {}
                holding.clear()
                _give_memory_back()
            elif (model := _task(send, scene, search, message, model, memo)) is _FAILED:
                break
    except (EOFError, OSError):  # the caller closed the pipe or died: leave, quietly
        pass
    os._exit(0)


# A scene, a search or a memo (tens of MB of arrays) goes through the pipe as a pickle of its
# structure with the arrays' bytes sent beside it, each from its own memory (pickle protocol 5's
# out-of-band buffers): protocol 4 copied every array into one bytes object, under the GIL, in
# the caller's sender thread (70k scan: the scene 20.5 MB in 13-19 ms, the octree 17.8 MB in
# 11-23 ms, while the caller's own first tasks waited for the GIL), and the worker copied them
# out of it again.
LARGE = "large"  # (LARGE, pickle of the message, byte counts of its buffers), then the buffers
_LARGE_MESSAGES = {SCENE, SEARCH, MEMO}


def _send(conn, message) -> None:
    """conn.send(message), a scene, search or memo with its arrays out of band (LARGE)."""
    if not (isinstance(message, tuple) and message and message[0] in _LARGE_MESSAGES):
        conn.send(message)
        return
    buffers: list = []
    head = pickle.dumps(message, protocol=5, buffer_callback=buffers.append)
    views = [b.raw() for b in buffers]
    conn.send((LARGE, head, [v.nbytes for v in views]))
    for view in views:
        conn.send_bytes(view)


def _receive(conn):
    """conn.recv(), the buffers of a LARGE message received into memory of the worker's own
    (writable, as the arrays of a pickle are)."""
    message = conn.recv()
    if not (isinstance(message, tuple) and message and message[0] == LARGE):
        return message
    _, head, sizes = message
    buffers = [bytearray(n) for n in sizes]
    for buffer in buffers:
        conn.recv_bytes_into(buffer)
    return pickle.loads(head, buffers=buffers)


def _detached(search):
    """The search without its polygons, which the worker has already (its scene's): half the
    bytes through the pipe, and one copy of them in the worker (``_attached``)."""
    search = copy.copy(search)
    search.polygons = None
    return search


def _attached(search, scene):
    search.polygons = scene.polygons
    return search


_FAILED = object()


def _task(send, scene, search, message, model, memo):
    """Runs one task and sends its result; the shading model to reuse next, or _FAILED after
    a failure (sent back so that the caller can name it; the worker then leaves)."""
    task_id, kind, args = message
    try:
        result, counts, model = run_task(scene, search, kind, args, model, memo=memo)
    except Exception as exc:
        send((task_id, "error", f"{type(exc).__name__}: {exc}"))
        return _FAILED
    send((task_id, "ok", (result, counts)))
    return model


def no_progress_seconds() -> float:
    """The watchdog's limit: NO_PROGRESS_SECONDS, or $RAYTREE_WORKER_TIMEOUT."""
    env = os.environ.get("RAYTREE_WORKER_TIMEOUT")
    if not env:
        return NO_PROGRESS_SECONDS
    try:
        value = float(env)
    except ValueError:
        value = -1.0
    if not (0 < value < float("inf")):
        raise WorkerError(f"RAYTREE_WORKER_TIMEOUT={env[:40]!r}: not a number of seconds > 0")
    return value


# ---------------------------------------------------------------- standby workers

# Idle worker processes kept between renders (WorkerPool(keep=True).park, warm_up): each as
# (interpreter, process, pipe, link), holding no scene. They die with this process (daemon
# processes, PR_SET_PDEATHSIG) and are stopped by stop_standby() or at exit.
_STANDBY: list = []
_STANDBY_LOCK = threading.Lock()


def _spawn_worker(exe: str):
    """A new worker process on interpreter ``exe``: (process, pipe, link). spawn's
    interpreter is a global of multiprocessing: put back afterwards, so that a worker
    interpreter chosen here (RAYTREE_PYTHON) never starts anyone else's processes (a Dask
    LocalCluster's, say)."""
    previous = mp.spawn.get_executable()
    ctx = mp.get_context("spawn")
    ctx.set_executable(exe)
    try:
        parent, child = ctx.Pipe()
        process = ctx.Process(target=_worker, args=(child, os.getpid()), daemon=True)
        link = _Link(parent)
        try:
            start_without_main(process)
        except BaseException:
            link.stop()
            parent.close()
            raise
        finally:
            child.close()
    finally:
        mp.spawn.set_executable(previous)
    return process, parent, link


def _take_standby(exe: str, n: int) -> list:
    """Up to ``n`` standby workers of interpreter ``exe`` that still run; any found dead is
    put away."""
    taken, dead = [], []
    with _STANDBY_LOCK:
        for entry in list(_STANDBY):
            if entry[0] != exe or len(taken) == n:
                continue
            _STANDBY.remove(entry)
            alive = entry[1].is_alive() and entry[3].failed is None and entry[3].closed is None
            (taken if alive else dead).append(entry[1:])
    for process, conn, link in dead:
        process.join(timeout=1)
        link.stop()
        conn.close()
    return taken


def standby_workers(exe: str | None = None) -> int:
    """How many standby workers wait (of interpreter ``exe``; None: any)."""
    with _STANDBY_LOCK:
        return sum(1 for entry in _STANDBY if exe is None or entry[0] == exe)


def warm_up(workers: int) -> int:
    """Starts, in the background, the standby processes a render on ``workers`` will take
    (the caller and ``workers - 1`` processes), so that even its first render does not wait
    for Python and numpy to start in them (the add-on calls it when Workers is set above 1).
    Returns how many then wait."""
    exe = python_executable()
    need = int(workers) - 1 - standby_workers(exe)
    fresh = [_spawn_worker(exe) for _ in range(max(0, need))]
    with _STANDBY_LOCK:
        _STANDBY.extend((exe, *entry) for entry in fresh)
    return standby_workers(exe)


def wait_for_standby(timeout: float) -> bool:
    """Waits until every standby worker has loaded Python, numpy and this package (its first
    message), at most ``timeout`` seconds; whether they all have (the benchmark's kept
    workers are timed from then on)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with _STANDBY_LOCK:
            if all(entry[3].up or entry[3].closed is not None for entry in _STANDBY):
                return True
        time.sleep(0.01)
    return False


def start_early(scene, workers: int) -> set[int]:
    """At a render's start, before its octree is built: for a job this big (EARLY_PIXELS
    pixels or EARLY_POLYGONS polygons: seconds of work), the worker processes start now, as
    standby workers, so that Python and numpy load in them while the caller builds the
    octree and finds the first visible polygons. The pids of the processes started."""
    if workers < 2 or not _big(scene):
        return set()
    return warm_up_started(workers)


def warm_up_started(workers: int) -> set[int]:
    """warm_up, and the pids of the processes it started: a render that does not keep its
    workers stops them at its end; whoever warms up for a render that may not happen (the
    command line, before it reads the scene) stops those left with ``stop_standby``."""
    before = _standby_pids()
    warm_up(workers)
    return _standby_pids() - before


def _big(scene) -> bool:
    """A render of seconds at least: EARLY_PIXELS pixels or EARLY_POLYGONS polygons."""
    cam = scene.camera
    return cam.width * cam.height >= EARLY_PIXELS or len(scene.polygons) >= EARLY_POLYGONS


def _standby_pids() -> set[int]:
    with _STANDBY_LOCK:
        return {entry[1].pid for entry in _STANDBY}


def stop_standby(pids=None) -> None:
    """Stops the standby workers (those of ``pids`` only, if given): told to leave, then
    SIGKILL for any still there."""
    with _STANDBY_LOCK:
        entries = [e[1:] for e in _STANDBY if pids is None or e[1].pid in pids]
        _STANDBY[:] = [e for e in _STANDBY if not (pids is None or e[1].pid in pids)]
    if entries:
        _stop(*(list(x) for x in zip(*entries, strict=True)))


def _stop(procs, conns, links, polite: bool = True) -> None:
    """Stops worker processes: told to stop (``polite``), then SIGKILL for any still there
    (SIGTERM stays pending on a stopped process; SIGKILL does not)."""
    if polite:
        for link in links:
            link.put(None)
    started = [p for p in procs if p.pid is not None]
    deadline = time.monotonic() + (STOP_SECONDS if polite else 0.0)
    for p in started:
        p.join(timeout=max(0.0, deadline - time.monotonic()))
    for p in started:
        if p.is_alive():
            p.kill()
    for p in started:
        p.join(timeout=5)
    for link in links:
        link.stop()
    for conn in conns:
        conn.close()


atexit.register(stop_standby)


class TilePool:
    """What every pool of workers shares: the cutting of a job into tasks and the putting
    together of their results. ``_run(tasks, store, ctx, fraction, phase)`` is the pool's own
    (local processes here, a Dask cluster in cluster.py)."""

    workers = 1

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        pass

    def tile_size(self, n: int) -> int:
        from .algorithm_a import roots_per_chunk

        # Many tiles per worker (TILES_PER_WORKER), so that the last ones, handed to whichever
        # worker is free, even out the uneven cost of image regions; not so small that the
        # per-tile cost (a pipe round trip, the search's fixed work per batch) shows.
        per_tile = -(-n // (TILES_PER_WORKER * self.workers))
        return max(MIN_TILE, min(roots_per_chunk(self.scene), per_tile))

    def trace(self, ctx, origin, direction, poly, t, fraction=(0.0, 1.0)):
        """Colours and signatures of roots (as raytree.trace), grown tile by tile; the tasks'
        counts are added to ``ctx.stats``. A root's tree is the same in any tile (its
        signature too), so any cut gives the single-process numbers."""
        origin = np.asarray(origin, dtype=np.float64)
        one_origin = origin.shape == (3,)  # (the eye: sent once per tile, not once per root)

        def task(s, e):
            o = origin if one_origin else origin[s:e]
            return ("trace", (o, direction[s:e], poly[s:e], t[s:e]))

        return self._trees(ctx, len(poly), task, fraction)

    def trace_pixels(self, ctx, pix, poly, fraction=(0.0, 1.0)):
        """As ``trace`` for the primary rays of pixels ``pix`` (flat indices) that hit the
        polygons ``poly``: a task carries only those two, and its process makes the rays
        (algorithm_a.pixel_roots), so that this work is shared too and no direction goes
        through a pipe."""
        return self._trees(ctx, len(poly), lambda s, e: ("pixels", (pix[s:e], poly[s:e])), fraction)

    def _trees(self, ctx, n, task, fraction):
        colour = np.zeros((n, 3))
        signature = np.zeros(n, dtype=np.uint64)
        if n == 0:
            return colour, signature
        tiles = _cut(n, self.tile_size(n), self.workers)

        def store(k, result):
            s, e = tiles[k]
            colour[s:e], signature[s:e] = result

        self._run([task(s, e) for s, e in tiles], store, ctx, fraction, "ray trees")
        return colour, signature

    def primary(self, ctx, rows=None):
        """primary.visible_polygons, its bands shared out as PRIMARY_SHARES_PER_WORKER tasks
        per worker (task k of K: bands k, k + K, ...), on the screen lines ``rows`` only."""
        cam = self.scene.camera
        ids = np.full(cam.height * cam.width, -1, dtype=np.int64)
        K = PRIMARY_SHARES_PER_WORKER * self.workers
        tasks = [("primary", (k, K, rows)) for k in range(K)]

        def store(k, result):
            pix, poly = result  # a pixel is in one band, so in one share
            ids[pix] = poly

        # The ray trees grown from these pixels cost more than finding them (every visible
        # pixel shades, with a shadow ray per lamp): counted when deciding to start.
        self._run(tasks, store, ctx, (0.0, 0.05), "primary rays", after=PRIMARY_AFTER)
        return ids.reshape(cam.height, cam.width)

    def _run(self, tasks, store, ctx, fraction, phase, after=0.0):
        raise NotImplementedError


def _cut(n: int, size: int, workers: int) -> list[tuple[int, int]]:
    """Tiles (start, end) of ``n`` roots, guided: each a GUIDED x ``workers``-th of the roots
    not yet cut, at most ``size`` and at least ``size // TAIL_SPLIT``, so that the last tiles,
    handed to whichever process is free, are small (the processes finish close together) and
    only those are (a small tile costs more per root: 2.9k roots 1.3x 32k's, 70k scan). Any
    cut gives the same image."""
    small = max(1, size // TAIL_SPLIT)
    tiles, s = [], 0
    while s < n:
        e = min(n, s + min(size, max(small, -(-(n - s) // (GUIDED * workers)))))
        tiles.append((s, e))
        s = e
    return tiles


# Set by any link's receiving thread when a message arrives: the caller's loop waits on it.
_ARRIVED = threading.Event()


class _Link:
    """One worker's pipe, sent on and read from threads of its own.

    A send blocks while the pipe is full (a task waits there while the worker finishes the one
    before, and a stopped worker never empties its pipe): the caller's loop, and the other
    workers' sends, must go on meanwhile. A read must not wait for the caller either: a
    tile's result (tens to hundreds of kB) is larger than the pipe's buffer, so a worker whose
    answer nobody reads stands still until the caller has finished its own tile. So every
    message is read at once into ``inbox`` (``closed`` says why reading stopped: the worker
    died or the pipe was closed). ``on_message(message)``, when set, is called there too, as
    soon as a message arrives: the pool hands the worker its next task from it (_refill),
    whatever the caller's own thread is doing."""

    def __init__(self, conn):
        self.conn = conn
        self.failed: BaseException | None = None
        self.closed: BaseException | None = None
        self.on_message = None
        self.up = False  # the worker has sent something: it is past its imports
        self.queue: queue.SimpleQueue = queue.SimpleQueue()
        self.inbox: queue.SimpleQueue = queue.SimpleQueue()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()
        threading.Thread(target=self._read, daemon=True).start()

    def put(self, message) -> None:
        self.queue.put((message,))

    def _loop(self) -> None:
        while (item := self.queue.get()) is not None:
            if self.failed is not None:
                continue
            try:
                _send(self.conn, item[0])
            except Exception as exc:  # a closed pipe, or something that does not pickle
                self.failed = exc

    def _read(self) -> None:
        while True:
            try:
                message = self.conn.recv()
            except (EOFError, OSError) as exc:  # the worker died, or the pipe was closed
                self.closed = exc
                _ARRIVED.set()
                return
            self.up = True
            hook = self.on_message
            if hook is not None:  # (first: the job the message answers is still the current one)
                hook(message)
            self.inbox.put(message)
            _ARRIVED.set()

    def poll(self) -> bool:
        """A message is waiting; EOFError once none is and reading has stopped."""
        if not self.inbox.empty():
            return True
        if self.closed is not None:
            raise EOFError(f"the pipe ended: {self.closed!r}")
        return False

    def stop(self) -> None:
        self.queue.put(None)
        self.thread.join(timeout=2)


class WorkerPool(TilePool):
    """``workers`` that grow the ray trees of tiles of roots (and the bands of primary
    visibility): the caller and ``workers - 1`` local processes (all ``workers`` of them as
    processes when GAIN_SECONDS is 0: every task on a process). They start only when a job
    turns out to be worth it (``_run``). With ``keep``, a render that ends well leaves its
    processes idle for the next one (``park``: standby workers); any other end stops them.

    An executor (concurrent.futures) would do the handing out; this pool is kept for what an
    executor cannot do: stop a running task within a poll (on a cancel, the processes are
    killed), name the worker that died and how, notice a worker that makes no progress (the
    heartbeat watchdog), and keep idle processes that hold no scene between renders."""

    def __init__(self, scene, search, workers: int, keep: bool = False):
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
        self.scene, self.search = scene, search
        self.workers = int(workers)
        self.keep = bool(keep)
        self.timeout = no_progress_seconds()
        self.procs, self.conns = [], []
        self.ready: set[int] = set()  # workers heard from at least once
        self.links: list[_Link] = []
        self.started = False
        self.search_sent = False
        self.blas = None  # the caller's BLAS threads before its pool ran (blas_threads)
        self.caller_shares = True  # the caller takes tasks once the processes run, too
        self.memo: dict = {}  # the caller's run_task memo, for this render's scene
        self.memo_sent: set = set()  # its entries sent to the processes (_send_memo)
        # The job running (_Run), and the lock under which its tasks are taken: by the caller's
        # thread, and by the links' reading threads (_refill) as soon as a worker answers.
        self.current = None
        self.lock = threading.Lock()
        self.search_due: dict = {}  # worker: the search, to go into its pipe with its next task

    def __exit__(self, exc_type, *exc):
        if exc_type is None and self.keep:
            self.park()
        else:
            self.close()

    def _processes(self) -> int:
        return self.workers - 1 if GAIN_SECONDS > 0 else self.workers

    def gain_seconds(self) -> float:
        """The start rule's threshold: GAIN_SECONDS for processes still to be started, the
        much smaller STANDBY_GAIN_SECONDS when standby workers wait (only the scene to send)."""
        waiting = len(self.procs) + standby_workers(python_executable())  # (preload's too)
        standby = waiting >= self._processes()
        return min(GAIN_SECONDS, STANDBY_GAIN_SECONDS) if standby else GAIN_SECONDS

    def start(self) -> None:
        """Starts the processes (once), standby ones first; each gets the scene and the search
        through its pipe, so that the caller can go on working while they import numpy."""
        if self.started:
            return
        self.started = True
        self.caller_shares = GAIN_SECONDS > 0
        self.blas = blas_threads(1)
        self._take()

    def preload(self) -> None:
        """Before a job's first task: standby workers enough for the pool take the scene of a
        big render (start_early's size) now, while the caller times its first task; whether
        they get tasks is still the start rule's (``_run``)."""
        if self.procs or self.started or GAIN_SECONDS <= 0 or not _big(self.scene):
            return
        if standby_workers(python_executable()) >= self._processes():
            self._take()

    def _take(self) -> None:
        """The processes (standby ones first, then new ones), each sent the scene, once."""
        if self.procs:
            return
        try:
            exe = python_executable()
            for process, conn, link in _take_standby(exe, self._processes()):
                self._adopt(process, conn, link)
            while len(self.procs) < self._processes():
                self._adopt(*_spawn_worker(exe))
            search = self.search.built if isinstance(self.search, Deferred) else self.search
            self.search_sent = search is not None
            for link in self.links:
                link.put((SCENE, self.scene, search))
        except OSError as exc:  # e.g. the interpreter exited at once: the pipe broke
            self.close()
            raise WorkerError(
                f"cannot start a worker process with {python_executable()}: {exc}"
            ) from None
        except BaseException:
            self.close()
            raise

    def _restore_blas(self) -> None:
        if self.blas is not None:
            restore_blas_threads(self.blas)
            self.blas = None

    def _adopt(self, process, conn, link) -> None:
        link.on_message = functools.partial(self._refill, len(self.procs))
        self.procs.append(process)
        self.conns.append(conn)
        self.links.append(link)

    def park(self) -> None:
        """After a render that ended well: each process is told to drop the scene (RELEASE)
        and waits, idle, as a standby worker for the next render (of any scene, with the same
        interpreter). Nothing is waited for: a process still starting (importing numpy) is
        parked too, and its pipe keeps the order (RELEASE, then the next render's scene)."""
        self._restore_blas()
        exe = python_executable()
        kept, stop = [], []
        for entry in zip(self.procs, self.conns, self.links, strict=True):
            alive = entry[0].is_alive() and entry[2].failed is None
            (kept if alive else stop).append(entry)
            entry[2].on_message = None  # (a standby worker belongs to no pool)
            if alive:
                entry[2].put((RELEASE,))
        if stop:
            _stop(*(list(x) for x in zip(*stop, strict=True)), polite=False)
        self.procs, self.conns, self.links = [], [], []
        self.ready = set()
        with _STANDBY_LOCK:
            _STANDBY.extend((exe, *entry) for entry in kept)

    def close(self, polite: bool = True) -> None:
        """Stops every worker of the pool; none is left (``_stop``)."""
        self._restore_blas()
        _stop(self.procs, self.conns, self.links, polite)
        self.procs, self.conns, self.links = [], [], []
        self.ready = set()

    def _run(self, tasks, store, ctx, fraction, phase, after=0.0):
        """Hands the tasks out until all are done; ``store(k, result)`` takes the result of
        task k, the counts go to ``ctx.stats``. Polls ``cancel`` (``ctx.monitor``) and watches
        for dead and silent workers all the while.

        The processes start only when the job is worth it: until then the caller runs the tasks
        itself, timing them, and starts the workers once the tasks left would take more than
        GAIN_SECONDS here (``after``: the work that follows, as a multiple of this job's, counts
        too); the processes of a big render, preloaded, start at once. While they start
        (importing numpy, receiving the scene) and afterwards the caller goes on with tasks of
        its own; a worker is handed its next task by its link's thread as it answers (_refill),
        so that none waits for the caller's task to end."""
        run = _Run(self, tasks, store, ctx, fraction, phase)
        run.after = after
        self.preload()
        self._follow(run)
        try:
            if self.procs and not self.started:
                # Preloaded: the processes of a big render already hold its scene, so starting
                # them costs nothing more, and timing a first task would only keep them idle.
                self.start()
                # Processes past their imports take tasks at once: the caller builds the search
                # meanwhile. Ones still starting take 0.2 s or so: the caller's first task
                # comes first then, and its screen set-up reaches them before any task of theirs
                # (_send_memo); the search is built after it (70k scan, two workers, the best of
                # six: kept ones 1.80x this way against 1.76x, new ones 1.66x against 1.63x).
                if all(link.up for link in self.links):
                    self._send_search(run)
            while run.done < len(tasks):
                ctx.monitor.check()
                if self.started:
                    self._hand_out(run)
                if run.pending and self._caller_works(run):
                    k = self._take_own(run)
                    if k is not None:  # (None: a worker's answer took the last one meanwhile)
                        run.local(k)
                    if self.started:
                        self._send_memo()
                        self._send_search(run)
                elif not self.started:
                    self.start()
                    self._send_memo()
                    self._send_search(run)
                    continue
                else:
                    _ARRIVED.wait(POLL_SECONDS)  # (a worker's death is seen in _listen)
                _ARRIVED.clear()  # (before _listen reads: a later message sets it again)
                if self.started:
                    self._listen(run)
        except BaseException:
            self._follow(None)
            self.close(polite=False)
            raise
        self._follow(None)
        ctx.stats.extra["worker_processes"] = len(self.procs) if self.started else 0

    def _follow(self, run) -> None:
        """Makes ``run`` the job whose tasks the links' threads hand out (None: no job)."""
        with self.lock:
            self.current = run

    def _refill(self, w: int, message) -> None:
        """On the reading thread of worker ``w``'s link, as a message arrives: an answer frees
        a place in the worker's queue, and a first message says that it is ready; either way it
        gets its next tasks at once, not when the caller's own task ends (which may be a
        tile of ray trees, or the search's build)."""
        with self.lock:
            run = self.current
            if run is None or not self.started or len(message) != 3:
                return
            if message[1] != "beat":
                run.out[w] -= 1
            run.heard[w] = True
            self._give(run, w, AHEAD)

    def _send_search(self, run) -> None:
        """A search still to be built (render.py's Deferred) is built now and sent: the
        primary visibility needs none, so the processes find visible polygons meanwhile, each
        handed its next task by its link's thread as it answers, or says it is ready
        (_refill)."""
        if self.search_sent:
            return
        detached = _detached(built(self.search))
        with self.lock:
            # A worker with a task goes on with it while the search is pickled, and takes the
            # search after it: it goes into the pipe behind the worker's next task (_give). One
            # without a task (still starting) takes it now.
            self.search_due = {w: detached for w in range(len(self.links)) if run.out[w]}
            for w, link in enumerate(self.links):
                if w not in self.search_due:
                    link.put((SEARCH, detached))
        self.search_sent = True

    def _send_memo(self) -> None:
        """What the caller's tasks put in its memo (the screen set-up of the primary
        visibility: 60 ms for 70k polygons, 8.5 MB to send) goes, once, to the processes still
        starting, so that they do not make it again: they have taken no task yet (a worker's
        first message hands it its first, _refill). One already up has made its own in its
        first task. Under the lock, so that it goes before any task handed out afterwards."""
        new = {k: v for k, v in self.memo.items() if k not in self.memo_sent}
        if not new:
            return
        with self.lock:
            for link in self.links:
                if not link.up:
                    link.put((MEMO, new))
            self.memo_sent.update(new)

    def _caller_works(self, run) -> bool:
        if GAIN_SECONDS <= 0:  # every task on the workers (the tests use it)
            return False
        if not self.started:
            spent, done = run.local_seconds, run.done
            left = len(run.pending) + run.after * len(run.tasks)
            if run.gain is None:  # (asked once per job: standby workers do not come and go)
                run.gain = self.gain_seconds()
            return done == 0 or spent / done * left < run.gain
        return self.caller_shares or len(self.ready) < len(self.procs)

    def _hand_out(self, run) -> None:
        # A worker still starting gets none while the caller works: a task waiting in its pipe
        # is one the caller could have done, and would wait for at the end. Its first message
        # hands it its first tasks (_refill).
        with self.lock:
            for w in range(len(self.procs)):
                if self.caller_shares and not run.heard[w]:
                    continue
                self._give(run, w, AHEAD)

    def _take_own(self, run):
        """The next task for the caller itself, or None if none is left."""
        with self.lock:
            return run.pending.popleft() if run.pending else None

    def _give(self, run, w: int, up_to: int) -> None:
        """Tasks for worker ``w`` until it holds ``up_to`` (or none are left); under
        ``self.lock``, so that the tasks and the search go into the pipe in order."""
        while run.pending and run.out[w] < up_to:
            k = run.pending.popleft()
            run.out[w] += 1
            kind = run.tasks[k][0]
            search = self.search_due.pop(w, None) if kind != "primary" else None
            if search is not None:  # (a task that needs it: the search first)
                self.links[w].put((SEARCH, search))
            self.links[w].put((k, *run.tasks[k]))
            if w in self.search_due:  # (behind a primary task: taken once it is done)
                self.links[w].put((SEARCH, self.search_due.pop(w)))

    def _listen(self, run) -> None:
        now = time.monotonic()
        # Silence counts only while this loop runs: a caller that was itself stopped
        # (Ctrl-Z, then fg) must not blame its workers for the time it was away.
        dt, run.last = min(now - run.last, 1.0), now
        for w, proc in enumerate(self.procs):
            heard = False
            while self._poll(w):
                message = self.links[w].inbox.get_nowait()
                heard = True
                run.answer(w, message)
            if self.links[w].failed is not None or not proc.is_alive():
                raise self._died(w)
            run.silent[w] = 0.0 if heard else run.silent[w] + dt
            if heard:
                self.ready.add(w)
                run.heard[w] = True
            # A worker not yet heard from is still starting (Python, numpy, the scene): the
            # heartbeat runs from then on, and a slow start is not a stuck worker.
            limit = self.timeout if w in self.ready else max(self.timeout, START_SECONDS)
            if run.silent[w] > limit:
                raise WorkerError(
                    f"worker process {w + 1} (pid {proc.pid}) made no progress for "
                    f"{run.silent[w]:.0f} s (stopped or starved; RAYTREE_WORKER_TIMEOUT "
                    f"sets the limit, {self.timeout:g} s)"
                )

    def _poll(self, w) -> bool:
        try:
            return self.links[w].poll()
        except EOFError:  # closed, or reset by a dying worker
            raise self._died(w) from None

    def _died(self, w: int) -> WorkerError:
        p = self.procs[w]
        p.join(timeout=1)
        code = p.exitcode
        if code is None:  # alive, but its pipe failed
            why = self.links[w].failed if w < len(self.links) else None
            return WorkerError(f"worker process {w + 1} (pid {p.pid}) cannot be reached: {why}")
        how = f"killed by signal {-code}" if code < 0 else f"exit code {code}"
        return WorkerError(f"worker process {w + 1} (pid {p.pid}) died while rendering ({how})")


class _Run:
    """The state of one job on a WorkerPool: tasks pending, tasks out per worker, progress."""

    def __init__(self, pool, tasks, store, ctx, fraction, phase):
        self.pool, self.tasks, self.store, self.ctx = pool, tasks, store, ctx
        self.fraction, self.phase = fraction, phase
        self.pending = deque(range(len(tasks)))
        self.out = [0] * pool.workers  # tasks given and not answered, per the link's thread
        # A message came from the worker during this job, or it was ready before (_refill)
        self.heard = [w in pool.ready for w in range(pool.workers)]
        self.silent = [0.0] * pool.workers
        self.done = 0
        self.local_seconds = 0.0
        self.gain: float | None = None  # the start rule's threshold (WorkerPool.gain_seconds)
        self.last = time.monotonic()

    def local(self, k: int) -> None:
        """Task k, run by the caller itself (the same function as in a worker)."""
        # CPU time of this thread: what the task costs, the same on a busy machine (where wall
        # time would start workers for a small job that a second process cannot speed up).
        t0 = time.thread_time()
        kind, args = self.tasks[k]
        pool, ctx = self.pool, self.ctx
        search = None if kind == "primary" else built(pool.search)  # (primary needs none)
        result, counts, _ = run_task(
            pool.scene, search, kind, args, ctx.model, ctx.monitor, pool.memo
        )
        self.local_seconds += time.thread_time() - t0
        self.finish(k, result, counts)

    def answer(self, w: int, message) -> None:
        k, status, payload = message
        if status == "beat":  # (perhaps one from before the last RELEASE: harmless)
            return
        if status != "ok":
            raise WorkerError(f"worker process {w + 1} failed: {payload}")
        self.finish(k, *payload)

    def finish(self, k: int, result, counts) -> None:
        self.store(k, result)
        _merge(self.ctx.stats, counts)
        self.done += 1
        f0, f1 = self.fraction
        self.ctx.monitor.progress(f0 + (f1 - f0) * self.done / len(self.tasks), self.phase)


def _merge(stats, delta: dict) -> None:
    for k, v in delta["rays"].items():
        stats.rays[k] += v
    for k, v in delta["culling"].items():
        setattr(stats.culling, k, getattr(stats.culling, k) + v)
    for k, v in delta["seconds"].items():
        stats.seconds[k] += v
    for k, v in delta["extra"].items():
        stats.count(k, v)
