"""What the engine, the operators and the headless script share: export + core render, and
RayTree's own result images."""

from __future__ import annotations

import threading
import time

import bpy
import numpy as np

from .core import core
from .export import ExportError, export_scene
from .props import CORE_ALGORITHM, needs_mesh

# Set to cancel the render in progress (Esc in the modal operator; tests). Cleared when a
# render ends, so a stale request never cancels the next one.
CANCEL = threading.Event()
# Callables (fraction, phase) told of every render's progress, e.g. a script's progress bar.
PROGRESS_HOOKS: list = []

# The marker RayTree puts on the images it makes, so it never writes into an image of the user's.
IMAGE_MARKER = "raytree_image"


class RenderFailed(Exception):
    """Export or scene validation failed: ``str(e)`` is the one line to show the user."""


def prepare(depsgraph, warnings):
    """Export the evaluated scene and validate it with the core: (scene dict, core Scene)."""
    try:
        data = export_scene(depsgraph, warnings)
        scene = core.load_scene(data)
    except (ExportError, core.SceneError) as exc:
        raise RenderFailed(str(exc)) from None
    warnings.extend(scene.warnings)
    return data, scene


def run_core(scene, algorithm, mesh, progress=None, cancel=None, workers=1):
    """core.render with RayTree's cancel flag and progress hooks; the algorithm as the enum
    identifier ('A', 'B', 'B_ADAPTIVE'). ``workers`` > 1 renders on that many worker
    processes (plain Python processes: the core never needs bpy, algorithms/parallel.py)."""

    def on_progress(fraction, phase):
        if progress is not None:
            progress(fraction, phase)
        for hook in list(PROGRESS_HOOKS):
            hook(fraction, phase)

    def should_cancel():
        return CANCEL.is_set() or (cancel is not None and bool(cancel()))

    kwargs = {"progress": on_progress, "cancel": should_cancel}
    if int(workers) > 1:
        kwargs["workers"] = int(workers)
    if needs_mesh(algorithm):
        kwargs["mesh"] = int(mesh)
    t0 = time.perf_counter()
    try:
        result = core.render(scene, CORE_ALGORITHM[algorithm], **kwargs)
    finally:
        CANCEL.clear()
    result.stats.setdefault("wall_seconds", time.perf_counter() - t0)
    return result


def total_rays(stats):
    rays = stats.get("rays", {})
    return int(rays.get("total", sum(v for v in rays.values() if isinstance(v, int))))


def total_seconds(stats):
    seconds = stats.get("seconds", {})
    return float(seconds.get("total", stats.get("wall_seconds", 0.0)))


def to_rgba_bottom_up(image):
    """The core's (H, W, 3) image, row 0 at the top -> Blender's RGBA rows, row 0 at the bottom."""
    h, w = image.shape[:2]
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[:, :, :3] = image[::-1]
    return rgba


def find_own_image(name):
    for img in bpy.data.images:
        if img.get(IMAGE_MARKER) == name:
            return img
    return None


def write_own_image(name, image):
    """Write ``image`` into RayTree's image called ``name`` (float buffer, linear), created or
    reused; an image of the user's with that name is never touched (Blender then names ours
    "name.001")."""
    h, w = image.shape[:2]
    img = find_own_image(name)
    if img is not None and tuple(img.size) != (w, h):
        bpy.data.images.remove(img)
        img = None
    if img is None:
        img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
        img[IMAGE_MARKER] = name
    img.pixels.foreach_set(to_rgba_bottom_up(image).ravel())
    img.update()
    return img
