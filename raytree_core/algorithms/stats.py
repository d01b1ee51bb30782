"""Statistics of a render, and the monitor through which a render reports progress and hears a
cancel.

Phases are named as in the paper's Table 2:

* ``shooting_rays``: finding where primary rays go (envelopes, containment), spawning reflected
  and transmitted rays and searching their nearest hits;
* ``intersections_colour_shadows``: hit points, the local (partial) colour and the shadow rays;
* ``reflected_transmitted_contribution``: the post-order combination of the ray tree.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

from ..accel.culling import CullingCounters
from ..errors import RenderCancelled

PHASES = ("shooting_rays", "intersections_colour_shadows", "reflected_transmitted_contribution")
RAY_KINDS = ("primary", "reflected", "transmitted", "shadow")
HEARTBEAT_SECONDS = 1.0  # a long step repeats the last progress report this often


class RenderStats:
    def __init__(self, scene, algorithm: str):
        self.algorithm = algorithm
        self.image = {"width": scene.camera.width, "height": scene.camera.height}
        self.polygons = len(scene.polygons)
        self.lights = len(scene.lights)
        self.degenerate = scene.polygons.n_degenerate
        self.split = scene.polygons.n_split
        self.rays = dict.fromkeys(RAY_KINDS, 0)
        self.culling = CullingCounters()
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self.extra: dict = {}
        self._start = time.perf_counter()
        self.total_seconds = 0.0

    @contextmanager
    def phase(self, name: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] += time.perf_counter() - t0

    def count(self, key: str, n: int = 1) -> None:
        self.extra[key] = self.extra.get(key, 0) + int(n)

    def finish(self) -> dict:
        self.total_seconds = time.perf_counter() - self._start
        rays = dict(self.rays)
        rays["total"] = sum(self.rays.values())
        return {
            "algorithm": self.algorithm,
            "image": dict(self.image),
            "polygons": self.polygons,
            "degenerate_faces_skipped": self.degenerate,
            "non_planar_faces_split": self.split,
            "lights": self.lights,
            "rays": rays,
            "culling": self.culling.as_dict(),
            "seconds": {**self.seconds, "total": self.total_seconds},
            **self.extra,
        }


class Monitor:
    """Progress and cancel callbacks of a render.

    ``progress(fraction, phase)`` is reported between chunks of work; ``check()`` (and ``tick``
    inside a loop, e.g. per light) polls cancel and, when the last report is more than
    HEARTBEAT_SECONDS old, repeats it with what the loop is doing: a step that lasts long
    (10,000 lights over one chunk, workers growing a tile) still shows that it is alive, and a
    cancel is heard within one pass of the loop."""

    def __init__(self, progress=None, cancel=None):
        self._progress = progress
        self._cancel = cancel
        self._last = (0.0, "starting")
        self._shown = time.perf_counter()

    def check(self) -> None:
        self.tick()

    def tick(self, done: int = 0, total: int = 0, what: str = "") -> None:
        """``check()`` from within a loop over ``total`` items (``done`` so far): the repeated
        report names "what done of total"; cheap (a clock read) unless a report is due."""
        if self._cancel is not None and self._cancel():
            raise RenderCancelled("render cancelled")
        if self._progress is not None and time.perf_counter() - self._shown >= HEARTBEAT_SECONDS:
            fraction, phase = self._last
            detail = f"{phase}, {what} {done} of {total}" if what else phase
            self._shown = time.perf_counter()
            self._progress(fraction, detail)

    def progress(self, fraction: float, phase: str) -> None:
        if self._progress is not None:
            fraction = min(1.0, max(0.0, float(fraction)))
            self._last = (fraction, phase)
            self._shown = time.perf_counter()
            self._progress(fraction, phase)
