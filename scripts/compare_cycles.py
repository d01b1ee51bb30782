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

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # blender --python adds nothing
from blend_cli import BadInput, arguments, open_blend, parser, run  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROG = "compare_cycles"


def parse(argv):
    p = parser(PROG, __doc__)
    p.add_argument("--samples", default="1,4,16,64,256", help="Cycles sample counts")
    p.add_argument("--reference-samples", type=int, default=1024, help="the converged render")
    p.add_argument("--mesh", type=int, default=4, help="n of Algorithm B")
    p.add_argument("--out", default="cycles_compare", help="report folder")
    return p.parse_args(argv)


def main():
    args, blend = arguments(parse)
    if args.reference_samples < 1 or args.mesh < 2:
        raise BadInput("--reference-samples must be >= 1 and --mesh >= 2")
    out = os.path.abspath(args.out)
    parent = os.path.dirname(out)
    if not os.path.isdir(parent) or not os.access(parent, os.W_OK):
        raise BadInput(f"--out {args.out}: the folder {parent} does not exist or is not writable")

    import bpy

    open_blend(bpy, blend)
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
    # What was compared, a line each: the target, then every RayTree run against the
    # converged reference and Cycles after the same time (never a winner where it had no image).
    from addon.cycles_report import verdict_lines

    for line in verdict_lines(results):
        print(f"{PROG}: {line}", file=sys.stderr)
    print(f"{PROG}: wrote {out}/report.md", file=sys.stderr)
    return 0


if __name__ == "__main__":
    run(main, PROG)
