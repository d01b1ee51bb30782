"""Speed and scale of RayTree's core, measured on this machine in one run.

    .venv/bin/python scripts/benchmark.py [--quick] [--out DIR] [--only SECTION,...]
        [--python OTHER_PYTHON] [--blender] [--dask]

Writes DIR/benchmark.json, DIR/benchmark.md (every target as "target: measured (met / not
met)", then the tables) and the curves DIR/scaling.png (the terrain: time per ray against the
polygon count), DIR/dense_time.png and DIR/dense_memory.png (the Cornell box and the
scanned-like meshes: time per ray and peak memory against the polygon count, C and A, log-log).

Sections (raytree_core/analysis/benchmark.py says what each measures): memory, inner,
threshold, scaling, scenes, dense, workers, coherence, frontier, speckle, and two run only
when asked:
blender (``--blender``: F12 at 1920x1080 through bpy 5, 1 and 2 workers; a few minutes) and
dask (``--dask``: a 2-worker LocalCluster against 2 local workers; needs the ``cluster``
extra). ``--only dense,workers`` runs just those (``--blender`` and ``--dask`` add theirs).
``--python`` (repeatable) runs the dense section's 70k and 1M renders in another interpreter
too, alternately, e.g. a venv with numpy 2: ``python3.11 -m venv /tmp/np2 &&
/tmp/np2/bin/pip install numpy``, then ``--python /tmp/np2/bin/python``.

Timings are of ``render()`` on a loaded scene (the JSON parse is not counted; C's tree build is).
Two variants compared run alternately, the best of the runs kept. ``--quick`` shrinks every
image (a check in a few minutes); its figures check the script, the full run's (about 20-30
minutes on an idle 2-core machine) are the ones to quote.
"""

from __future__ import annotations

import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from raytree_core.analysis import benchmark  # noqa: E402
from raytree_core.io.cliutil import OneLineParser, error, logger  # noqa: E402


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    return plt


def _save(fig, ax, path, xlabel, ylabel, title):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_scaling(plt, rows, path, note=""):
    """The terrain: C's and A's time per ray against the polygon count, A extrapolated."""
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
    title = "Terrain: time per ray against the polygon count" + note
    _save(fig, ax, path, "polygons", "microseconds per ray (whole render)", title)
    plt.close(fig)


def plot_dense(plt, rows, python, out, note=""):
    """The Cornell box and the scans (fresh processes): processor time per ray and peak memory
    against the polygon count, C and A (A on smaller images, named in the legend)."""
    mine = [r for r in rows if "error" not in r and r["python"] == python]
    paths = []
    for key, label, name in (
        ("us_per_ray", "processor microseconds per ray", "dense_time.png"),
        ("peak_rss_mb", "peak resident memory, MB", "dense_memory.png"),
    ):
        fig, ax = plt.subplots(figsize=(6, 4.2))
        for alg, style in (("C", "o-"), ("A", "s--")):
            rs = sorted((r for r in mine if r["algorithm"] == alg), key=lambda r: r["polygons"])
            if rs:
                images = ", ".join(sorted({r["image"] for r in rs}))
                what = "octree" if alg == "C" else "brute force"
                xs, ys = [r["polygons"] for r in rs], [r[key] for r in rs]
                ax.loglog(xs, ys, style, label=f"{alg} ({what}), {images}")
                for x, y in zip(xs, ys, strict=True):  # the values: log axes have few ticks
                    ax.annotate(f"{y:.3g}", (x, y), textcoords="offset points", xytext=(4, 4))
        ax.margins(0.12)  # room for the values' labels
        title = "Cornell box and scans, depth 2, two lights" + note
        _save(fig, ax, os.path.join(out, name), "polygons", label, title)
        plt.close(fig)
        paths.append(name)
    return paths


def plot(res, out):
    """Every curve the sections run allow; a line saying why not when matplotlib is missing."""
    plt = _pyplot()
    if plt is None:
        return "matplotlib is not installed: no plot"
    note = " (quick run)" if res["quick"] else ""
    if "scaling" in res:
        plot_scaling(plt, res["scaling"], os.path.join(out, "scaling.png"), note)
    if "dense" in res:
        plot_dense(plt, res["dense"], res["python"], out, note)
    return None


def main(argv=None) -> int:
    ap = OneLineParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small images: a check in minutes")
    ap.add_argument("--out", default=".", help="folder for benchmark.json/.md and the plots")
    ap.add_argument("--only", help="comma-separated sections: " + ", ".join(benchmark.SECTIONS))
    ap.add_argument("--blender", action="store_true", help="also F12 at 1080p through bpy")
    ap.add_argument("--dask", action="store_true", help="also a 2-worker Dask LocalCluster")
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
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    extra = [name for name, on in (("blender", args.blender), ("dask", args.dask)) if on]
    try:
        chosen = benchmark.sections(only, extra)
    except ValueError as exc:
        return error("benchmark", f"--only: {exc}")
    res = benchmark.run(
        args.quick, os.path.join(ROOT, "blend_samples"), logger("benchmark"), args.python, chosen
    )
    problem = plot(res, args.out)
    if problem:
        res["plot"] = problem
    print(benchmark.write(res, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
