"""``render(scene, algorithm=...)``: the one entry point of every algorithm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .algorithm_a import render_a
from .intersect import BruteForce
from .scene import Scene, load_scene
from .stats import Monitor, RenderStats

ALGORITHMS = ("A", "B", "B-adaptive")


@dataclass
class RenderResult:
    image: np.ndarray  # float32 (H, W, 3), linear RGB, row 0 at the top
    stats: dict
    polygon_ids: np.ndarray  # int32 (H, W): face seen at each pixel (input numbering), -1: none


def render(scene, algorithm: str = "A", mesh: int = 4, progress=None, cancel=None, **options):
    """Renders a Scene (or anything load_scene takes) with Algorithm A, B or B-adaptive.

    ``progress(fraction, phase)`` is called and ``cancel()`` polled between chunks of work; when
    ``cancel()`` returns True the render stops with RenderCancelled.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm '{algorithm}' (one of {', '.join(ALGORITHMS)})")
    monitor = Monitor(progress, cancel)
    stats = RenderStats(scene, algorithm)
    search = BruteForce(scene.polygons)
    if algorithm == "A":
        image, ids = render_a(scene, stats, monitor, search)
    else:
        from .algorithm_b import render_b

        if isinstance(mesh, bool) or not isinstance(mesh, (int, np.integer)) or mesh < 1:
            raise ValueError(f"mesh size must be a whole number >= 1, got {mesh!r}")
        stats.extra["mesh"] = int(mesh)
        image, ids = render_b(
            scene, stats, monitor, search, int(mesh), adaptive=algorithm != "B", **options
        )
    monitor.progress(1.0, "done")
    result_stats = stats.finish()
    if scene.warnings:
        result_stats["warnings"] = list(scene.warnings)
    image32 = image.astype(np.float32)
    over = ~np.isfinite(image32) | (image32 > np.finfo(np.float32).max)
    result_stats["non_finite_pixels"] = int(np.count_nonzero(over.any(axis=-1)))
    face_ids = np.where(ids >= 0, scene.polygons.face_id[np.maximum(ids, 0)], -1)
    return RenderResult(image32, result_stats, face_ids.astype(np.int32))
