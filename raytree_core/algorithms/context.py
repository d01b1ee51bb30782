"""What every step of a render works with, in one object: ``RenderContext``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from ..shading.model import ShadingModel
from ..shading.table import shading_model
from .stats import Monitor, RenderStats

if TYPE_CHECKING:
    from ..geometry.scene import Scene
    from .parallel import WorkerPool


class Deferred:
    """A search structure built at its first use (``get``), once, by ``build()``. The primary
    visibility needs none: the worker processes find the visible polygons while the caller
    builds it (parallel.py)."""

    def __init__(self, build):
        self.build, self.built = build, None

    def get(self):
        if self.built is None:
            self.built = self.build()
        return self.built

    @property
    def ready(self) -> bool:
        return self.built is not None


def built(search):
    """The search itself: a Deferred's, built now if it is not yet."""
    return search.get() if isinstance(search, Deferred) else search


@dataclass
class RenderContext:
    """The scene, its search structure (``search``, from ``source``; accel: ``intersect(rays,
    counters)`` and ``transmittance(rays, kt_of_polygon, counters)``), the render's statistics,
    its monitor (progress and cancel), the worker processes (parallel.WorkerPool, or None: this
    process) and the shading model, chosen once from ``scene.shading`` unless given.

    A worker process builds its own from the scene and search it received (parallel.py)."""

    scene: Scene
    source: object  # the search (accel.brute_force.BruteForce or accel.octree's), or a Deferred
    stats: RenderStats
    monitor: Monitor = field(default_factory=Monitor)
    pool: WorkerPool | None = None
    model: ShadingModel | None = None
    # A render region (Blender's Render Region): the pixels (row0, row1, col0, col1), half-open,
    # of the full frame to render, in the frame's own pixel grid; None renders them all.
    region: tuple | None = None

    def __post_init__(self):
        if self.model is None:
            self.model = shading_model(self.scene)

    @property
    def search(self):
        """The search structure, built at its first use when ``source`` is a Deferred."""
        return built(self.source)

    def rows(self, margin=0):
        """The screen lines the render needs: the region's, ``margin`` more each side."""
        if self.region is None:
            return None
        return (self.region[0] - margin, self.region[1] + margin)
