"""Render a .blend with the RayTree add-on, headless, with the core's command-line flags.

    python scripts/render_blend.py --blender /usr/bin/blender scene.blend --algorithm B \
        --mesh 4 --out out.png [--workers 2 | --scheduler tcp://HOST:8786] [--stats stats.json]
        [--aov-polygon ids.npy]
    python scripts/render_blend.py scene.blend --algorithm B --mesh 4 --out out.png   # bpy module
    blender -b --python scripts/render_blend.py -- scene.blend --out out.png   # the script opens it
    blender -b scene.blend --python scripts/render_blend.py -- --out out.png   # Blender opens it

The render goes through the RayTree render engine exactly as F12 does (Blender's render
depsgraph: render visibility, render modifier levels), with the algorithm and mesh size given
here instead of the ones saved in the file; the .blend itself is never saved. IMAGE by its
extension: .png is written by Blender with the scene's colour management (view transform,
look, exposure, gamma: what F12's saved image holds), .npy is the raw float32 linear data, row
0 at the top. The image is the engine's result, whatever its size (a render region with crop
gives the region's pixels).

Before Blender reads the .blend the file is checked (scripts/blend_header.py): not a .blend,
cut short, or needing a newer Blender is one line. Blender given the .blend itself (the last
form) reads it before any script runs, and quits with status 1 and its own message on stdout
when it cannot: the other forms avoid that.

Exit status: 0 on success, 2 for bad input (one line on stderr, no traceback, no file
written), 1 for a cancelled or failed render (out of memory, a worker that died), 130 on Ctrl-C.
"""

from __future__ import annotations

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # blender --python adds nothing
from blend_cli import (  # noqa: E402
    LINE_LIMIT,
    BadInput,
    arguments,
    one_line,
    open_blend,
    parser,
    run,
    shown_path,
)

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROG = "render_blend"
MAX_WORKERS = 64


class RenderFailed(Exception):
    """The render itself failed (not the input): one line, exit status 1."""


def parse(argv):
    p = parser(PROG, __doc__)
    # Checked against the core's list once the add-on is imported (the core may have more).
    p.add_argument("--algorithm", "-a", default="A", help="A, B, B-adaptive (the core's names)")
    p.add_argument("--mesh", "-n", type=int, default=4, help="mesh size n of Algorithm B")
    p.add_argument("--workers", "-j", type=int, default=1, help="worker processes (>= 1)")
    p.add_argument(
        "--scheduler", default="", help="a Dask scheduler's address (tcp://HOST:8786) to render on"
    )
    p.add_argument("--out", "-o", required=True, help="image: .png or .npy")
    p.add_argument("--stats", help="write the render's statistics as JSON")
    p.add_argument("--aov-polygon", help="write the polygon id seen at each pixel (.npy)")
    p.add_argument("--blender", help="run this Blender executable on the .blend (launcher)")
    return p.parse_args(argv)


def check_writable(path, what, extensions):
    folder = os.path.dirname(os.path.abspath(path))
    ext = os.path.splitext(path)[1].lower()
    if ext not in extensions:
        raise BadInput(
            f"{path}: {what}: unknown extension {ext or '(none)'} (use {' or '.join(extensions)})"
        )
    if not os.path.isdir(folder):
        raise BadInput(f"{path}: {what}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise BadInput(f"{path}: {what}: the folder {folder} is not writable")


def checked_arguments():
    """The command line and the .blend, checked before Blender loads anything."""
    args, blend = arguments(parse, script_opens=True)
    if not 2 <= args.mesh <= 64:  # the panel's Mesh Size range; n = 1 would be A's ray per pixel
        raise BadInput(f"--mesh: must be 2 to 64, got {args.mesh}")
    # The core's rule (raytree_core/algorithms/limits.py, MAX_WORKERS), written out here: the
    # arguments are checked before Blender starts, in any Python (the --blender launcher), where
    # the core's numpy may not import; tests/addon/test_packaging.py keeps the two equal.
    if not 1 <= args.workers <= MAX_WORKERS:
        raise BadInput(f"--workers: must be 1 to {MAX_WORKERS}, got {args.workers}")
    check_writable(args.out, "--out", (".png", ".npy"))
    if args.stats:
        check_writable(args.stats, "--stats", (".json",))
    if args.aov_polygon:
        check_writable(args.aov_polygon, "--aov-polygon", (".npy",))
    return args, blend


def render(args, blend):
    """Register the add-on, open ``blend`` (unless Blender did), render it as F12 does; the
    engine's record of it (engine.LAST), with ``bad_input`` telling an export failure apart."""
    import bpy

    import addon
    from addon import engine, rendering
    from addon.props import ENUM_ALGORITHM

    # Registered before the file is opened, so Blender finds the file's engine.
    addon.register()
    try:
        open_blend(bpy, blend)
        if not bpy.data.filepath or not os.path.samefile(bpy.data.filepath, blend):
            raise BadInput(f"{blend}: Blender could not open it")
        scene = bpy.context.scene
        scene.render.engine = "RAYTREE"
        scene.raytree.algorithm = ENUM_ALGORITHM[args.algorithm]
        scene.raytree.mesh = args.mesh
        scene.raytree.workers = args.workers
        scene.raytree.scheduler = args.scheduler
        try:
            bpy.ops.render.render()
        except RuntimeError as exc:  # Blender 5 raises the engine's ERROR report; LAST has it
            if engine.LAST.get("status") != "error":
                engine.LAST.update(status="error", message=str(exc).strip().splitlines()[-1])
        last = dict(engine.LAST)
        if last.get("status") == "error":
            # The engine reports export and render failures alike: exporting again tells
            # them apart (bad input fails to export; a render that failed exports fine).
            try:
                rendering.prepare(bpy.context.evaluated_depsgraph_get(), [])
                last["bad_input"] = False
            except rendering.RenderFailed:
                last["bad_input"] = True
        return last
    finally:
        addon.unregister()


def failure_line(blend, message):
    """The one line of a render that failed (at most LINE_LIMIT characters with the program's
    prefix): what ran out, and what to try."""
    name = shown_path(blend)
    budget = LINE_LIMIT - len(f"{PROG}: error: {name}: ")
    lowered = message.lower()
    if "memory" in lowered or "unable to allocate" in lowered or not message.strip():
        hint = "; try a lower resolution %, a smaller Tree Depth or fewer Workers"
        head = "the render ran out of memory ("
        what = one_line(message or "MemoryError", budget - len(head) - len(hint) - 1)
        return f"{name}: {head}{what}){hint}"
    head = "the render failed: "
    return f"{name}: {head}{one_line(message, budget - len(head))}"


def write_png(path, image):
    """``image`` (H, W, 3) linear, row 0 at the top, saved by Blender as F12's output is: the
    pixels in a float image, ``save_render`` with the scene (view transform, look, exposure,
    gamma, dither, the scene's PNG settings). Blender writes into a private temporary folder;
    the bytes then reach ``path`` whole or not at all (the core's writer)."""
    import shutil
    import tempfile

    import bpy

    from addon.core import imageio
    from addon.rendering import to_rgba_bottom_up

    h, w = image.shape[:2]
    scene = bpy.context.scene
    settings = scene.render.image_settings
    old_format = settings.file_format
    folder = tempfile.mkdtemp(prefix="render_blend-")
    img = bpy.data.images.new("render_blend output", w, h, alpha=True, float_buffer=True)
    try:
        img.pixels.foreach_set(to_rgba_bottom_up(image).ravel())
        settings.file_format = "PNG"  # as `blender -F PNG` does; put back below
        tmp = os.path.join(folder, "out.png")
        img.save_render(tmp, scene=scene)
        with open(tmp, "rb") as fh:
            data = fh.read()
    finally:
        settings.file_format = old_format
        bpy.data.images.remove(img)
        shutil.rmtree(folder, ignore_errors=True)
    imageio.write_bytes(path, data)


def write_outputs(args, last):
    """What Blender's Render Result holds (engine.LAST), at the size the engine produced it,
    never the scene's frame: the render region alone with "Crop to Render Region", else the
    full frame with the region in place."""
    from addon.core import imageio

    if args.out.lower().endswith(".png"):
        write_png(args.out, last["image"])
    else:
        imageio.write_array(args.out, last["image"].astype("float32"))
    if args.aov_polygon:
        imageio.write_array(args.aov_polygon, last["polygon_ids"])
    if args.stats:
        text = json.dumps(last["result"].stats, indent=2, default=float) + "\n"
        imageio.write_bytes(args.stats, text.encode("utf-8"))


def render_main():
    args, blend = checked_arguments()
    if args.blender:
        raise BadInput("--blender: only outside Blender (it starts Blender)")
    import bpy  # noqa: F401  first: the bpy module puts Blender's own modules on sys.path

    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    from addon.core import table

    if args.algorithm not in table.NAMES:
        names = ", ".join(table.NAMES)
        raise BadInput(f"--algorithm: unknown '{args.algorithm}' (one of {names})")
    last = render(args, blend)
    for text in last.get("warnings", []):
        print(f"{PROG}: warning: {text}", file=sys.stderr)
    if last.get("status") == "error":
        if last["bad_input"]:
            raise BadInput(f"{shown_path(blend)}: {last['message']}")
        raise RenderFailed(failure_line(blend, last["message"]))
    if last.get("status") != "ok":
        print(f"{PROG}: {blend}: the render was {last.get('status') or 'not run'}", file=sys.stderr)
        return 1
    write_outputs(args, last)
    print(f"{PROG}: wrote {args.out}", file=sys.stderr)
    return 0


def main():
    launcher = any(a == "--blender" or a.startswith("--blender=") for a in sys.argv)
    try:
        if launcher and "--python" not in sys.argv:
            import blend_launch

            return blend_launch.launch(PROG, parse, checked_arguments)
        return render_main()
    except RenderFailed as exc:
        print(one_line(f"{PROG}: error: {exc}"), file=sys.stderr)
        return 1


if __name__ == "__main__":
    run(main, PROG)
