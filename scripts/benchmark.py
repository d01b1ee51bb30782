"""Speed and scale of RayTree's core, measured on this machine in one run.

    .venv/bin/python scripts/benchmark.py [--quick] [--out DIR] [--python OTHER_PYTHON]

Writes DIR/benchmark.json, DIR/benchmark.md (the tables) and DIR/scaling.png (time per ray
against the polygon count, log-log). Sections:

* scenes: time and rays per second of A, B (n = 4), C and D on the bundled scenes
  (blend_samples/*.json, their own sizes) and the paper's eight scenes (paper_scene_*.json, at
  their 1024x768; missing ones are skipped);
* threshold: C with and without the tree on small scenes, the crossover behind
  octree.MIN_POLYGONS;
* scaling: microseconds per ray for 100, 1,000, 10,000 and 100,000 polygons with the octree (C)
  and without (A). Without the tree 100,000 polygons are measured on a small image only (time
  per ray does not depend on the image size there: each ray tests every polygon), and the line
  through the 1,000 and 10,000 points is extended to 100,000 and labelled as an extrapolation;
* inner loop: ray-polygon pair tests per second (brute force and octree) against a numpy
  roofline measured here: a vectorized multiply-add over arrays of as many elements;
* workers: the same render with 1 and 2 worker processes;
* memory: peak resident memory of a 1920x1080 render of 1,000 polygons, in a fresh process;
* dense meshes: C on the 18-polygon Cornell box and on scanned-like meshes of 70,000 and
  1,000,000 triangles at 640x480, each in a fresh process (time, peak memory), and also in
  every ``--python`` interpreter, alternately (e.g. a venv with numpy 2:
  ``python3.11 -m venv /tmp/np2 && /tmp/np2/bin/pip install numpy``, then
  ``--python /tmp/np2/bin/python``).

Timings are of ``render()`` on a loaded scene (the JSON parse is not counted; C's tree build is).
``--quick`` shrinks every image (and so the run, to under about two minutes); its figures are
for checking the script, the full run's are the ones to quote. The measurements are
raytree_core/analysis/benchmark.py's; this script runs them, plots and writes.
"""

from __future__ import annotations

import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from raytree_core.analysis import benchmark  # noqa: E402
from raytree_core.io.cliutil import OneLineParser, error, logger  # noqa: E402


def plot(rows, path):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return "matplotlib is not installed: no plot"
    tree = [r for r in rows if r["with_octree"]]
    brute = [r for r in rows if not r["with_octree"]]
    fig, ax = plt.subplots(figsize=(6, 4.2))
    ax.loglog(
        [r["polygons"] for r in tree], [r["us_per_ray"] for r in tree], "o-", label="C (octree)"
    )
    ax.loglog(
        [r["polygons"] for r in brute],
        [r["us_per_ray"] for r in brute],
        "s-",
        label="A (brute force), 100k on a small image",
    )
    by_n = {r["polygons"]: r["us_per_ray"] for r in brute}
    ns = sorted(by_n)
    if len(ns) >= 3:
        # straight line through the 1,000 and 10,000 points, extended: an extrapolation
        x0, x1 = ns[1], ns[2]
        slope = np.log(by_n[x1] / by_n[x0]) / np.log(x1 / x0)
        xe = ns[-1]
        ye = by_n[x1] * (xe / x1) ** slope
        ax.loglog([x1, xe], [by_n[x1], ye], "k:", label=f"A extrapolated (slope {slope:.2f})")
    ax.set_xlabel("polygons")
    ax.set_ylabel("microseconds per ray (whole render)")
    ax.set_title("Time per ray against the polygon count")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return None


def main(argv=None) -> int:
    ap = OneLineParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small images: a check in ~2 minutes")
    ap.add_argument("--out", default=".", help="folder for benchmark.json/.md and scaling.png")
    ap.add_argument(
        "--python",
        action="append",
        default=[],
        help="another interpreter (e.g. with numpy 2) for the dense-mesh renders; repeatable",
    )
    args = ap.parse_args(argv)
    if not os.path.isdir(args.out):
        return error("benchmark", f"--out {args.out}: not a folder")
    for p in args.python:
        if not (os.path.isfile(p) and os.access(p, os.X_OK)):
            return error("benchmark", f"--python {p}: not an executable file")
    res = benchmark.run(
        args.quick, os.path.join(ROOT, "blend_samples"), logger("benchmark"), args.python
    )
    problem = plot(res["scaling"], os.path.join(args.out, "scaling.png"))
    if problem:
        res["plot"] = problem
    print(benchmark.write(res, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
