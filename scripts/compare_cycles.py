"""Compare RayTree with Cycles on a .blend: error against run time (docs/cycles.md).

    python scripts/compare_cycles.py SCENE.blend [--samples 1,4,16,64,256] [--out DIR]
        [--reference-samples 1024]                                         # bpy module (5.0)
    blender -b SCENE.blend --python scripts/compare_cycles.py -- [--samples ...] [--out DIR]

Writes DIR/results.json, report.md, error_vs_time.png (when matplotlib is importable),
side_by_side.png and difference.png (addon/cycles_compare.py). The .blend is never saved and
every render setting the comparison changes is put back. Exit status: 0 on success, 2 for bad
input or a failed comparison (one line on stderr, no traceback).
"""

from __future__ import annotations

import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROG = "compare_cycles"


class BadInput(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not a usage block
        raise BadInput(message)


def parse(argv):
    p = _Parser(prog=PROG, description=__doc__.split("\n")[0])
    p.add_argument("blend", nargs="?", help="the .blend (bpy-module mode only)")
    p.add_argument("--samples", default="1,4,16,64,256", help="Cycles sample counts")
    p.add_argument("--reference-samples", type=int, default=1024, help="the converged render")
    p.add_argument("--mesh", type=int, default=4, help="n of Algorithm B")
    p.add_argument("--out", default="cycles_compare", help="report folder")
    return p.parse_args(argv)


def in_blender_binary():
    return "--python" in sys.argv or "-P" in sys.argv


def blend_given_to_blender():
    args = sys.argv[: sys.argv.index("--")] if "--" in sys.argv else sys.argv
    blends = [a for a in args[1:] if a.lower().endswith(".blend")]
    return blends[0] if blends else None


def main():
    if in_blender_binary():
        args = parse(sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else [])
        if args.blend:
            raise BadInput("give the .blend to blender, before --python")
        blend = blend_given_to_blender()
    else:
        args = parse(sys.argv[1:])
        blend = args.blend
    if not blend:
        raise BadInput("no .blend given")
    if not os.path.isfile(blend):
        raise BadInput(f"{blend}: no such file")
    if args.reference_samples < 1 or args.mesh < 2:
        raise BadInput("--reference-samples must be >= 1 and --mesh >= 2")
    out = os.path.abspath(args.out)
    parent = os.path.dirname(out)
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
        raise BadInput(f"--out {args.out}: the folder {parent} does not exist or is not writable")

    import bpy

    if not in_blender_binary():
        try:
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(blend))
        except RuntimeError as exc:
            raise BadInput(f"{blend}: cannot open ({str(exc).strip().splitlines()[-1]})") from None
    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    import addon
    from addon import cycles_compare as cc

    try:
        samples = cc.parse_samples(args.samples)
    except cc.CompareError as exc:
        raise BadInput(f"--{exc}") from None
    addon.register()
    registered_here = not hasattr(bpy.types, "RAYTREE_OT_compare_cycles")
    if registered_here:  # the add-on's __init__ may already register it
        cc.register()
    try:
        results = cc.compare_cycles(
            bpy.context,
            samples,
            out,
            args.reference_samples,
            args.mesh,
            progress=lambda what: print(f"{PROG}: {what}", file=sys.stderr),
        )
    except cc.CompareError as exc:
        raise BadInput(f"{blend}: {exc}") from None
    finally:
        if registered_here:
            cc.unregister()
        addon.unregister()
    for text in results["warnings"]:
        print(f"{PROG}: warning: {text}", file=sys.stderr)
    print(f"{PROG}: {cc.summary_line(results)}", file=sys.stderr)
    print(f"{PROG}: wrote {out}/report.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except BadInput as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        code = 2
    sys.stdout.flush()
    sys.exit(code)
