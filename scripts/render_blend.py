"""Render a .blend with the RayTree add-on, headless, with the core's command-line flags.

    blender -b scene.blend --python scripts/render_blend.py -- --algorithm B --mesh 4 \
        --out out.png [--workers 2] [--stats stats.json] [--aov-polygon ids.npy]
    python scripts/render_blend.py scene.blend --algorithm B --mesh 4 --out out.png   # bpy module

The render goes through the RayTree render engine exactly as F12 does (Blender's render
depsgraph: render visibility, render modifier levels), with the algorithm and mesh size given
here instead of the ones saved in the file; the .blend itself is never saved. IMAGE by its
extension: .png (8-bit, sRGB-encoded) or .npy (float32 linear, row 0 at the top), written by the
core's writers. Exit status: 0 on success, 2 for bad input (one line on stderr, no traceback, no
file written), 1 for a cancelled or failed render.
"""

from __future__ import annotations

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # blender --python adds nothing
from blend_cli import BadInput, arguments, in_blender_binary, open_blend, parser, run  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROG = "render_blend"


def parse(argv):
    p = parser(PROG, __doc__)
    # Checked against the core's list once the add-on is imported (the core may have more).
    p.add_argument("--algorithm", "-a", default="A", help="A, B, B-adaptive (the core's names)")
    p.add_argument("--mesh", "-n", type=int, default=4, help="mesh size n of Algorithm B")
    p.add_argument("--workers", "-j", type=int, default=1, help="worker processes (>= 1)")
    p.add_argument("--out", "-o", required=True, help="image: .png or .npy")
    p.add_argument("--stats", help="write the render's statistics as JSON")
    p.add_argument("--aov-polygon", help="write the polygon id seen at each pixel (.npy)")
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
    args, blend = arguments(parse)
    if not 2 <= args.mesh <= 64:  # the panel's Mesh Size range; n = 1 would be A's ray per pixel
        raise BadInput(f"--mesh: must be 2 to 64, got {args.mesh}")
    if not 1 <= args.workers <= 64:  # the panel's Workers range
        raise BadInput(f"--workers: must be 1 to 64, got {args.workers}")
    check_writable(args.out, "--out", (".png", ".npy"))
    if args.stats:
        check_writable(args.stats, "--stats", (".json",))
    if args.aov_polygon:
        check_writable(args.aov_polygon, "--aov-polygon", (".npy",))
    return args, blend


def render(args, blend):
    """Register the add-on, open ``blend`` (bpy module), render it as F12 does: engine.LAST."""
    import bpy

    import addon
    from addon import engine
    from addon.props import ENUM_ALGORITHM

    # Registered before the file is opened (bpy module), so Blender finds the file's engine.
    addon.register()
    try:
        if not in_blender_binary():
            open_blend(bpy, blend)
        if os.path.abspath(bpy.data.filepath) != os.path.abspath(blend):
            raise BadInput(f"{blend}: Blender could not open it")
        scene = bpy.context.scene
        scene.render.engine = "RAYTREE"
        scene.raytree.algorithm = ENUM_ALGORITHM[args.algorithm]
        scene.raytree.mesh = args.mesh
        scene.raytree.workers = args.workers
        try:
            bpy.ops.render.render()
        except RuntimeError as exc:  # Blender 5 raises the engine's ERROR report; LAST has it
            if engine.LAST.get("status") != "error":
                engine.LAST.update(status="error", message=str(exc).strip().splitlines()[-1])
        return dict(engine.LAST)
    finally:
        addon.unregister()


def main():
    args, blend = checked_arguments()
    import bpy  # noqa: F401  first: the bpy module puts Blender's own modules on sys.path

    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    from addon.core import imageio, table

    if args.algorithm not in table.NAMES:
        names = ", ".join(table.NAMES)
        raise BadInput(f"--algorithm: unknown '{args.algorithm}' (one of {names})")
    last = render(args, blend)
    if last.get("status") == "error":
        raise BadInput(f"{blend}: {last['message']}")
    if last.get("status") != "ok":
        print(f"{PROG}: {blend}: the render was {last.get('status') or 'not run'}", file=sys.stderr)
        return 1
    result = last["result"]
    for text in last.get("warnings", []):
        print(f"{PROG}: warning: {text}", file=sys.stderr)
    # What Blender's Render Result holds: the render region alone with "Crop to Render
    # Region", else the full frame with the region in place (engine.LAST).
    imageio.write_image(args.out, last["image"])
    if args.aov_polygon:
        imageio.write_array(args.aov_polygon, last["polygon_ids"])
    if args.stats:
        text = json.dumps(result.stats, indent=2, default=float) + "\n"
        imageio.write_bytes(args.stats, text.encode("utf-8"))
    print(f"{PROG}: wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    run(main, PROG)
