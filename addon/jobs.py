"""What the buttons hand over: a render request the RayTree engine takes, and a background job.

Both exist so that the buttons follow Blender's rules instead of bending them:

* ``EngineRequest``: a button renders *through the RayTree engine* (``bpy.ops.render.render``),
  so it reads Blender's render depsgraph (what F12 renders: ``hide_render``, render modifier
  levels, not viewport visibility), its result lands in Render Result and the render window, and
  Esc in that window stops it as it stops F12. The request says which algorithm (the button's,
  not the scene's F12 setting) or asks for the exported scene only (the comparisons). The engine
  takes it once (``take``) at the start of its next render.
* ``Job``: a thread over plain data (the exported scene, core objects, numpy arrays the thread
  made itself). It never sees bpy, and its owner never lets it outlive the operator: ``cancel``
  sets the flag the core polls between chunks, then joins.

This module imports no bpy: the tests drive it without Blender.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field


class JobCancelled(Exception):
    """Raised inside a job's work when its cancel flag is set (between two units of work)."""


@dataclass
class EngineRequest:
    """One render the engine should do differently from F12: the button's algorithm and mesh
    size, or (``export`` given) no render at all, only ``export(depsgraph)`` on the render
    depsgraph. ``outcome`` is filled by the engine's side."""

    algorithm: str = ""
    mesh: int = 4
    export: object = None  # callable(depsgraph) -> anything, kept in outcome["export"]
    outcome: dict = field(default_factory=dict)


_PENDING: list[EngineRequest] = []
# The bl_idname of every comparison running in the background (the panel says so; tests wait).
ACTIVE: set[str] = set()
# Set by raytree.cancel (Esc in any window, the render window too): every comparison stops.
STOP = threading.Event()


def request(req: EngineRequest) -> EngineRequest:
    """Hand ``req`` to the engine's next render (replacing any request never taken)."""
    _PENDING[:] = [req]
    return req


def take() -> EngineRequest | None:
    """The engine's side: the pending request, once (None for a plain F12)."""
    return _PENDING.pop() if _PENDING else None


def drop(req: EngineRequest | None = None) -> None:
    """Forget a request the engine never took (a render that did not start)."""
    if req is None or req in _PENDING:
        _PENDING.clear()


class Job:
    """``work(progress, cancelled)`` in a daemon thread; the result or the exception kept for
    the main thread. ``progress(fraction, text)`` and ``cancelled()`` are the job's own plain
    objects, so the thread needs nothing from the operator that started it."""

    def __init__(self, work):
        self._work = work
        self._flag = threading.Event()
        self.fraction, self.text = 0.0, ""
        self.result = None
        self.error = None
        self._thread = threading.Thread(target=self._run, daemon=True, name="RayTree job")

    def start(self):
        self._thread.start()
        return self

    def run_here(self):
        """The same work in the calling thread (blocking callers: scripts, background mode)."""
        self._run()
        return self

    def _run(self):
        try:
            self.result = self._work(self._progress, self._flag.is_set)
        except BaseException as exc:  # handed to the main thread, reported there
            self.error = exc

    def _progress(self, fraction, text=""):
        self.fraction, self.text = float(fraction), str(text)
        if self._flag.is_set():
            raise JobCancelled()

    @property
    def running(self):
        return self._thread.is_alive()

    @property
    def cancel_requested(self):
        return self._flag.is_set()

    def cancel(self, wait=True, timeout=None):
        """Ask the work to stop and (``wait``) join the thread: after this returns the thread
        touches nothing of its owner's any more."""
        self._flag.set()
        if wait and self._thread.ident is not None:
            self._thread.join(timeout)
        return not self._thread.is_alive()


# ---------------------------------------------------------------- work in a process
#
# Why a process under the modal comparisons: Blender's interface is Python too (every panel it
# draws, every timer and modal step takes Python's lock, the GIL), and a thread rendering with
# the core holds that lock between numpy calls: in plain Python a main loop then waits up to
# 20 ms for the lock each time (median 2-3 ms; /tmp measurements in docs/addon.md), which a
# redraw of Properties pays once per panel. A plain Python process (the core's worker
# interpreter, algorithms/parallel.py) shares nothing with Blender: no lock, no memory (a crash
# in it cannot take Blender down), and Esc terminates it at once. The job's thread only relays
# its messages, waiting on the pipe without the lock.

POLL_SECONDS = 0.05


def _child(conn, fn, args):
    """The process's life: ``fn(emit, *args)``, its messages and its result sent back."""

    def emit(*message):
        conn.send(message)

    try:
        conn.send(("ok", fn(emit, *args)))
    except BaseException as exc:  # sent back and raised in the parent
        try:
            conn.send(("error", exc))
        except Exception:
            conn.send(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))
    finally:
        conn.close()


def _relay(conn, proc, progress, cancelled, on_message):
    from multiprocessing.connection import wait

    while True:
        if cancelled():
            raise JobCancelled()
        ready = wait([conn, proc.sentinel], timeout=POLL_SECONDS)
        if conn in ready:
            try:
                message = conn.recv()
            except EOFError:
                message = ("error", RuntimeError(f"the process ended (code {proc.exitcode})"))
            if message[0] == "ok":
                return message[1]
            if message[0] == "error":
                raise message[1]
            if message[0] == "progress":
                progress(*message[1:])
            elif on_message is not None:
                on_message(message)
        elif proc.sentinel in ready:
            raise RuntimeError(f"the process ended without a result (code {proc.exitcode})")


def in_process(fn, *args, on_message=None):
    """A job's work that runs ``fn(emit, *args)`` in a spawned plain Python process: ``fn`` is
    a module-level function of a bpy-free module; ``emit("progress", fraction, text)`` reaches
    the job's progress, any other message ``on_message``. A cancel terminates the process; it
    is joined whatever happens."""

    def work(progress, cancelled):
        # Imported here, and with the core's parallel module, which drops the main-module
        # alias multiprocessing makes (Blender 3.4 segfaults at exit on it otherwise).
        from .core import parallel

        parallel.drop_blender_main_alias()
        ctx = parallel.spawn_context()
        conn, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child, args=(child, fn, args), daemon=True)
        parallel.start_without_main(proc)  # never re-run Blender's main module
        child.close()
        try:
            return _relay(conn, proc, progress, cancelled, on_message)
        finally:
            if proc.is_alive():
                proc.terminate()
            proc.join()
            conn.close()

    return work


def compare_mesh_sizes_child(emit, data, sizes, folder, search=None):
    """The mesh-size comparison (the core's), in the job's process: every render's image
    emitted as it comes, the report written into ``folder``; ``search``: its renders' search
    (limits.comparison_search)."""
    from .core import compare
    from .mesh_plot import plot_function

    return compare.compare_mesh_sizes(
        data,
        sizes=sizes,
        out_dir=folder,
        plot=plot_function(),
        progress=lambda fraction, text: emit("progress", fraction, text),
        on_result=lambda alg, n, result: emit("image", alg, n, result.image),
        search=search,
    )


def raytree_renders_child(emit, scenes, mesh, search=None):
    """The Cycles comparison's four RayTree renders, in the job's process (over ``search``,
    limits.comparison_search's choice: the octree on a big scene)."""
    from .cycles_report import render_raytree

    emit("progress", 0.0, "RayTree renders")
    return render_raytree(scenes, mesh, search=search)
