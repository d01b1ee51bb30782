"""What the engine, the operators and the headless script share: export + core render, and
RayTree's own result images."""

from __future__ import annotations

import threading
import time

import bpy
import numpy as np

from .core import core, limits, table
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


def run_core(
    scene,
    algorithm,
    mesh,
    progress=None,
    cancel=None,
    workers=1,
    region=None,
    search=None,
    scheduler=None,
):
    """core.render with RayTree's cancel flag and progress hooks; the algorithm as the enum
    identifier ('A', 'B', 'B_ADAPTIVE'). ``workers`` > 1 renders on that many worker
    processes (plain Python processes: the core never needs bpy, algorithms/parallel.py).
    ``region`` (row0, row1, col0, col1), e.g. border_region's, renders only those pixels;
    ``search`` ("octree": the setting "Octree for A and B") replaces the algorithm's own;
    ``scheduler`` (the setting "Dask Scheduler", a Dask scheduler's address) runs the render's
    tasks on that cluster instead of local workers (core.render's ``scheduler``)."""

    def on_progress(fraction, phase):
        if progress is not None:
            progress(fraction, phase)
        for hook in list(PROGRESS_HOOKS):
            hook(fraction, phase)

    def should_cancel():
        return CANCEL.is_set() or (cancel is not None and bool(cancel()))

    kwargs = {"progress": on_progress, "cancel": should_cancel}
    if scheduler:
        kwargs["scheduler"] = scheduler
    elif int(workers) > 1:
        # Kept between renders: the next F12 takes them, started, instead of waiting for
        # their Python and numpy (parallel.py's standby workers).
        kwargs["workers"], kwargs["keep_workers"] = int(workers), True
    if needs_mesh(algorithm):
        kwargs["mesh"] = int(mesh)
    if search is not None:
        kwargs["search"] = search
    if region is not None and tuple(region) != (0, scene.camera.height, 0, scene.camera.width):
        kwargs["region"] = tuple(region)
    t0 = time.perf_counter()
    try:
        result = core.render(scene, CORE_ALGORITHM[algorithm], **kwargs)
    finally:
        CANCEL.clear()
    result.stats.setdefault("wall_seconds", time.perf_counter() - t0)
    return result


def long_render_note(scene, algorithm, mesh, workers=1, search=None):
    """The core's estimate line (limits.estimate_time) for a brute-force render that will take
    long, e.g. "A on 70,000 polygons: about 16 min ...; C (octree) would take about 12 s";
    None for any other render."""
    spec = table.with_search(table.algorithm(CORE_ALGORITHM[algorithm]), search)
    found = limits.estimate_time(scene, spec, int(mesh), max(1, int(workers)))
    if found is None:
        return None
    line = found.line().replace(": --search octree", ": turn on Octree for A and B")
    return line.replace(": --algorithm ", ": F12 Algorithm ")


def border_region(render, camera):
    """Blender's Render Region (``render.use_border``, ``border_min_x`` ..) in the core's pixels:
    (row0, row1, col0, col1), half-open, row 0 at the top; the whole frame without a region.

    Blender's own rounding (render_init_from_main): each border coordinate, a float32, times
    the frame's size in pixels, in float32, truncated; its y runs bottom-up."""
    width, height = int(camera["width"]), int(camera["height"])
    if not render.use_border:
        return (0, height, 0, width)
    f32 = np.float32

    def pixels(value, size):
        return int(f32(value) * f32(size))

    x0, x1 = pixels(render.border_min_x, width), pixels(render.border_max_x, width)
    y0, y1 = pixels(render.border_min_y, height), pixels(render.border_max_y, height)
    if x1 <= x0 or y1 <= y0:  # (Blender itself refuses this as "Image too small")
        raise RenderFailed(
            f"the render region is {max(0, x1 - x0)} x {max(0, y1 - y0)} pixels of the "
            f"{width} x {height} frame: nothing to render"
        )
    return (height - y1, height - y0, x0, x1)


def blender_result(result, region, render):
    """What Blender's Render Result holds after a render in ``region``: {"image", "polygon_ids"},
    rows top-down. With "Crop to Render Region" the region alone; without, the full frame
    with the region in place and black (id -1) around it, as Blender composes it."""
    row0, row1, col0, col1 = region
    if region == (0, result.image.shape[0], 0, result.image.shape[1]):  # the whole frame
        return {"image": result.image, "polygon_ids": result.polygon_ids}  # (no copy)
    if render.use_border and render.use_crop_to_border:
        return {
            "image": result.image[row0:row1, col0:col1],
            "polygon_ids": result.polygon_ids[row0:row1, col0:col1],
        }
    image = np.zeros_like(result.image)
    ids = np.full_like(result.polygon_ids, -1)
    image[row0:row1, col0:col1] = result.image[row0:row1, col0:col1]
    ids[row0:row1, col0:col1] = result.polygon_ids[row0:row1, col0:col1]
    return {"image": image, "polygon_ids": ids}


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
