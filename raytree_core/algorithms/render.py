"""``render(scene, algorithm=...)``: the one entry point of every algorithm."""

from __future__ import annotations

import dataclasses
import operator
from dataclasses import dataclass

import numpy as np

from ..accel import MIN_POLYGONS, make_search
from ..accel.brute_force import BruteForce
from ..geometry.scene import Scene, load_scene
from .algorithm_a import render_a
from .context import Deferred, RenderContext
from .limits import check_memory, check_workers
from .stats import Monitor, RenderStats
from .table import NAMES, with_search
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
    memory_limit="auto",
    region=None,
    scheduler: str | None = None,
    search: str | None = None,
    keep_workers: bool = False,
    **options,
):
    """Renders a Scene (or anything load_scene takes) with Algorithm A, B, B-adaptive, C or D.

    ``progress(fraction, phase)`` is called and ``cancel()`` polled between chunks of work; when
    ``cancel()`` returns True the render stops with RenderCancelled. ``workers`` > 1 grows the
    ray trees on that many workers, the caller and ``workers - 1`` processes (parallel.py);
    the image is the same. C and D build
    no octree below ``octree_min_polygons`` polygons (the brute force is faster there);
    ``stats["search"]`` says which search ran. ``region = (row0, row1, col0, col1)`` (half-open,
    row 0 at the top) renders only those pixels of the frame, each exactly as the full render
    has it; the rest of the image is the background, polygon id -1. Before anything large is
    allocated, the memory the render needs is estimated (limits.check_memory) and ResourceError
    raised when it is over ``memory_limit`` (bytes, None for no limit; "auto":
    RAYTREE_MEMORY_LIMIT or the memory the machine has available). ``scheduler`` (a Dask
    scheduler's address, "tcp://host:8786") runs the same tasks on that Dask cluster instead
    (cluster.py). ``search`` ("brute force" or "octree"; None: the algorithm's own, table.py)
    runs the algorithm's image coherence over that search: A over the octree is C, B is D
    (the same image, counts and bits), B-adaptive over the octree has no name of its own.
    ``keep_workers`` leaves the worker processes of a render that ends well idle for the next
    render (standby workers, parallel.py), which then does not wait for their start.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    spec = with_search(algorithm_row(algorithm), search)
    if spec.base == "A" and scene.coherence != "polygon":  # only B's cells use surfaces
        scene = dataclasses.replace(scene, coherence="polygon")
    workers = check_workers(workers)
    if spec.needs_mesh and (
        isinstance(mesh, bool) or not isinstance(mesh, (int, np.integer)) or mesh < 1
    ):
        raise ValueError(f"mesh size must be a whole number >= 1, got {mesh!r}")
    region = _check_region(scene, region)
    octree = spec.search == "octree" and len(scene.polygons) >= octree_min_polygons
    check_memory(scene, workers, octree, memory_limit)
    kw = dict(progress=progress, cancel=cancel, octree_min_polygons=octree_min_polygons)
    kw.update(region=region, scheduler=scheduler)
    early = _start_early(scene, workers, scheduler)
    try:
        return _render(scene, algorithm, spec, (mesh, workers, keep_workers), options, **kw)
    finally:
        if early and not keep_workers:  # started here, and not taken by the render: stopped
            _stop_standby(early)


def _render(
    scene, algorithm, spec, how, options, progress, cancel, octree_min_polygons, region, scheduler
):
    """render() once the arguments are checked; ``how``: (mesh, workers, keep_workers)."""
    mesh, workers, keep_workers = how
    stats = RenderStats(scene, algorithm)
    # Built after the primary visibility, which needs none (the worker processes find visible
    # polygons while the caller builds it): the same search, so the same image.
    search = Deferred(lambda: SEARCHES[spec.search](scene.polygons, octree_min_polygons))
    stats.extra["workers"] = int(workers)
    ctx = RenderContext(scene, search, stats, Monitor(progress, cancel), region=region)
    image, ids = _run(ctx, spec, mesh, (workers, keep_workers), scheduler, options)
    stats.extra["search"] = ctx.search.name
    if hasattr(ctx.search, "info"):
        stats.extra["octree"] = ctx.search.info()
    _blank_outside_region(ctx, image, ids)
    ctx.monitor.progress(1.0, "done")
    return _result(ctx, image, ids)


def _run(ctx, spec, mesh, workers, scheduler, options):
    """The image and polygon ids of the algorithm's base, on worker processes (``workers``:
    how many, and whether to keep them) or a Dask cluster if asked."""
    if workers[0] == 1 and scheduler is None:
        return BASES[spec.base](ctx, spec, mesh, options)
    with _open_pool(ctx.scene, ctx.source, workers, scheduler) as pool:
        ctx.pool = pool
        return BASES[spec.base](ctx, spec, mesh, options)


def _start_early(scene, workers, scheduler) -> set:
    """parallel.start_early for a render on local workers (parallel is imported only then)."""
    if workers == 1 or scheduler is not None:
        return set()
    from .parallel import start_early

    return start_early(scene, workers)


def _stop_standby(pids) -> None:
    from .parallel import stop_standby

    stop_standby(pids)


def _open_pool(scene, search, workers, scheduler):
    """The pool a render runs on: a Dask cluster when ``scheduler`` names one (cluster.py,
    which imports Dask), else local processes (parallel.py; ``workers``: how many, and
    whether they stay as standby workers). Both are imported only when asked for: a render on
    one process starts no pool."""
    if scheduler is not None:
        from .cluster import DaskPool

        return DaskPool(scene, search, scheduler)
    from .parallel import WorkerPool

    count, keep = workers
    return WorkerPool(scene, search, count, keep=keep)


def _result(ctx, image, ids) -> RenderResult:
    """The float32 image, the finished stats and the polygon ids in the input's numbering."""
    scene = ctx.scene
    result_stats = ctx.stats.finish()
    # The scene's (the loader's) and the render's own (a Dask cluster's settings), in order.
    warnings = list(scene.warnings) + result_stats.pop("warnings", [])
    if warnings:
        result_stats["warnings"] = warnings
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


def _blank_outside_region(ctx, image, ids):
    """Background and no polygon outside the render region (B's cells that reach into it
    filled a few pixels more)."""
    if ctx.region is None:
        return
    row0, row1, col0, col1 = ctx.region
    outside = np.ones(ids.shape, dtype=bool)
    outside[row0:row1, col0:col1] = False
    image[outside], ids[outside] = ctx.scene.background, -1
    ctx.stats.extra["region"] = [row0, row1, col0, col1]


def _check_region(scene, region):
    """The region as four ints within the frame, non-empty; None for the whole frame."""
    if region is None:
        return None
    H, W = scene.camera.height, scene.camera.width
    try:
        row0, row1, col0, col1 = (operator.index(v) for v in region)
    except (TypeError, ValueError):
        raise ValueError(f"region must be four whole numbers, got {region!r}") from None
    if not (0 <= row0 < row1 <= H and 0 <= col0 < col1 <= W):
        raise ValueError(
            f"region rows {row0}..{row1}, columns {col0}..{col1} is not a non-empty part of "
            f"the {W} x {H} frame"
        )
    return (row0, row1, col0, col1)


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
