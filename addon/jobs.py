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
