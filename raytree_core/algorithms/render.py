"""``render(scene, algorithm=...)``: the one entry point of every algorithm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..accel.brute_force import BruteForce
from ..accel.octree import MIN_POLYGONS, make_search
from ..geometry.scene import Scene, load_scene
from .algorithm_a import render_a
from .context import RenderContext
from .limits import check_workers
from .stats import Monitor, RenderStats
from .table import NAMES
from .table import algorithm as algorithm_row

ALGORITHMS = NAMES


@dataclass
class RenderResult:
    image: np.ndarray  # float32 (H, W, 3), linear RGB, row 0 at the top
    stats: dict
    polygon_ids: np.ndarray  # int32 (H, W): face seen at each pixel (input numbering), -1: none


def render(
    scene,
    algorithm: str = "A",
    mesh: int = 4,
    progress=None,
    cancel=None,
    workers: int = 1,
    octree_min_polygons: int = MIN_POLYGONS,
    scheduler: str | None = None,
    **options,
):
    """Renders a Scene (or anything load_scene takes) with Algorithm A, B, B-adaptive, C or D.

    ``progress(fraction, phase)`` is called and ``cancel()`` polled between chunks of work; when
    ``cancel()`` returns True the render stops with RenderCancelled. ``workers`` > 1 grows the
    ray trees on that many worker processes (parallel.py); the image is the same. C and D build
    no octree below ``octree_min_polygons`` polygons (the brute force is faster there);
    ``stats["search"]`` says which search ran. ``scheduler`` (a Dask scheduler's address,
    "tcp://host:8786") runs the same tasks on that Dask cluster instead (cluster.py).
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    spec = algorithm_row(algorithm)
    workers = check_workers(workers)
    if spec.needs_mesh and (
        isinstance(mesh, bool) or not isinstance(mesh, (int, np.integer)) or mesh < 1
    ):
        raise ValueError(f"mesh size must be a whole number >= 1, got {mesh!r}")
    monitor = Monitor(progress, cancel)
    stats = RenderStats(scene, algorithm)
    search = SEARCHES[spec.search](scene.polygons, octree_min_polygons)
    stats.extra["search"] = search.name
    if hasattr(search, "info"):
        stats.extra["octree"] = search.info()
    stats.extra["workers"] = int(workers)
    ctx = RenderContext(scene, search, stats, monitor)
    if workers > 1 or scheduler is not None:
        from .parallel import open_pool

        with open_pool(scene, search, int(workers), scheduler) as pool:
            ctx.pool = pool
            image, ids = BASES[spec.base](ctx, spec, mesh, options)
    else:
        image, ids = BASES[spec.base](ctx, spec, mesh, options)
    monitor.progress(1.0, "done")
    result_stats = stats.finish()
    if scene.warnings:
        result_stats["warnings"] = list(scene.warnings)
    with np.errstate(over="ignore"):  # values beyond float32 are counted just below
        image32 = image.astype(np.float32)
    finite = np.isfinite(image32)  # (a value beyond float32's range became inf)
    result_stats["non_finite_pixels"] = (
        0 if finite.all() else int(np.count_nonzero(~finite.all(axis=-1)))
    )
    # Internal polygon index to the face's input number; -1 (no polygon) indexes the -1 put
    # last (so a scene whose faces are all degenerate, every id -1, needs no special case).
    face_of = np.append(scene.polygons.face_id, -1).astype(np.int32)
    return RenderResult(image32, result_stats, face_of[ids])


def _render_a(ctx, spec, mesh, options):
    return render_a(ctx)


def _render_b(ctx, spec, mesh, options):
    from .algorithm_b import render_b

    ctx.stats.extra["mesh"] = int(mesh)
    return render_b(ctx, int(mesh), adaptive=spec.adaptive, **options)


# The table's ``base`` and ``search`` columns (table.py) -> what runs them.
BASES = {"A": _render_a, "B": _render_b}
SEARCHES = {
    "brute force": lambda polygons, min_polygons: BruteForce(polygons),
    "octree": make_search,
}
