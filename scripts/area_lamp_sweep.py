"""Calibrated A against converged Cycles as the area lamps' k x k shadow rays grow.

    python scripts/area_lamp_sweep.py [SCENE.blend] [--k 1,2,4,8,16] [--reference-samples 2048]
        [--png docs/img/area_lamp_k.png]                                     # bpy module (5.0)
    blender -b SCENE.blend --python scripts/area_lamp_sweep.py -- [options]

Renders the reference with Cycles set up as the comparison does (addon/cycles_compare.py),
twice with two seeds (the second gives Cycles' noise floor), then calibrated A at each k
(raytree_core/analysis/area_lamps.py), prints one line per k and writes the plot. The .blend
is never saved. Exit status 2 for bad input (one line on stderr).
"""

from __future__ import annotations

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))  # blender --python adds nothing
from blend_cli import BadInput, arguments, open_blend, parser, run  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PROG = "area_lamp_sweep"


def parse(argv):
    p = parser(PROG, __doc__)
    p.add_argument("--k", default="1,2,4,8,16", help="area lamp samples a side")
    p.add_argument("--reference-samples", type=int, default=2048, help="the converged render")
    p.add_argument("--png", default=os.path.join(REPO, "docs", "img", "area_lamp_k.png"))
    return p.parse_args(argv)


def cycles_image(bpy, cc, scene, depth, samples, seed):
    with tempfile.TemporaryDirectory(prefix="raytree-area-") as folder:
        with cc.SettingsGuard() as guard:
            guard.apply(cc.comparable_settings(scene, depth, samples, os.path.join(folder, "x")))
            scene.cycles.seed = seed
            image, seconds = cc.render_cycles(scene, samples, folder)
    return image, seconds


def main():
    args, blend = arguments(parse)
    try:
        ks = [int(x) for x in args.k.split(",")]
    except ValueError:
        raise BadInput(f"--k {args.k}: expected whole numbers separated by commas") from None
    if min(ks) < 1 or args.reference_samples < 1:
        raise BadInput("--k values and --reference-samples must be >= 1")
    import bpy
    import numpy as np

    open_blend(bpy, blend)
    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    import addon
    from addon import cycles_compare as cc
    from raytree_core.analysis import area_lamps, metrics

    addon.register()
    try:
        _, calibrated = cc.export_both(bpy.context, [])
    finally:
        addon.unregister()
    scene = bpy.context.scene
    n = args.reference_samples
    reference, ref_s = cycles_image(bpy, cc, scene, calibrated.max_depth, n, 0)
    other, _ = cycles_image(bpy, cc, scene, calibrated.max_depth, n, 1)
    ids = area_lamps.render(calibrated, "A").polygon_ids
    # The polygon seen in most pixels (the floor of the sample): where no rough surface
    # reflects another object, so what is left is the lamp's sampling.
    most = int(np.bincount(ids[ids >= 0]).argmax())
    regions = {"the polygon seen most (floor)": ids == most}
    rows = area_lamps.sweep(calibrated, reference, ks, regions=regions)
    noise = metrics.image_errors(other, reference, ~metrics.silhouette_band(ids))["rel_mse"]
    print(f"{PROG}: Cycles {n} spp in {ref_s:.1f} s; two seeds differ by rel. MSE {noise:.2e}")
    for r in rows:
        part = "  ".join(f"{name}: {v:.3e}" for name, v in r["regions"].items())
        print(
            f"{PROG}: k={r['k']:3d}  rel. MSE {r['rel_mse']:.3e}  {part}  {r['seconds']:.3f} s CPU"
        )
    title = f"{os.path.basename(blend)}: Blender {bpy.app.version_string}, Cycles {n} spp"
    area_lamps.plot(rows, args.png, title, noise_floor=noise)
    print(f"{PROG}: wrote {args.png}")
    return 0


if __name__ == "__main__":
    run(main, PROG)
