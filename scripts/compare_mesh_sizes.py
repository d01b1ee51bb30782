"""Error against run time for Algorithm B's mesh sizes n.

    python scripts/compare_mesh_sizes.py SCENE.json [--sizes 2,3,4,5,6,7,8] [--out DIR]
        [--width W --height H] [--repeats K] [--no-adaptive] [--search auto|brute-force|octree]

Renders A once and B and B-adaptive for each n, and writes DIR/results.json, DIR/report.md,
DIR/error_vs_time.png (matplotlib) and a difference heat map per render. On a scene of more
than limits.COMPARE_OCTREE_POLYGONS polygons (``--search auto``) the renders run over the octree
(A is then C, B is D), and the script says so.
"""

from __future__ import annotations

import json
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from raytree_core import SceneError, load_scene  # noqa: E402
from raytree_core.algorithms.limits import comparison_note, comparison_search  # noqa: E402
from raytree_core.analysis.compare import DEFAULT_SIZES, compare_mesh_sizes  # noqa: E402
from raytree_core.io.cliutil import OneLineParser, UsageError, error  # noqa: E402

PROG = "compare_mesh_sizes"


def _plot_runs(ax, recs_all, metric, floor) -> None:
    """B's points and labels above, B-adaptive's below, so that equal points stay readable."""
    for alg, style, offset in (("B", "o-", (4, 4)), ("B-adaptive", "s--", (4, -11))):
        recs = [r for r in recs_all if r["algorithm"] == alg]
        if not recs:
            continue
        xs = [r["seconds"] for r in recs]
        ys = [max(r["errors"][metric], floor) for r in recs]
        ax.plot(xs, ys, style, label=alg)
        for r, x, y in zip(recs, xs, ys, strict=True):
            exact = r["errors"][metric] == 0
            ax.annotate(
                f"n={r['mesh']}" + (" (exact)" if exact else ""),
                (x, y),
                textcoords="offset points",
                xytext=offset,
                fontsize=8,
            )


def plot_error_vs_time(results: dict, path: str, metric: str = "rmse") -> None:
    """Error (log scale) against seconds, one labelled point per render."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=110)
    ref = results["records"][0]
    ax.axvline(ref["seconds"], color="grey", ls="--", lw=1)
    ax.annotate(
        "A (reference)",
        (ref["seconds"], 0.02),
        xycoords=("data", "axes fraction"),
        rotation=90,
        ha="right",
        va="bottom",
        fontsize=8,
        color="grey",
    )
    # A log axis cannot show an error of 0 (B with n = 2 traces every pixel, so it is exactly
    # A): such points are drawn on a floor line a decade below the smallest positive error and
    # labelled "exact", rather than silently falling off the plot.
    recs_all = [r for r in results["records"] if r["algorithm"] != "A"]
    positive = [r["errors"][metric] for r in recs_all if r["errors"][metric] > 0]
    floor = min(positive) / 10 if positive else 1e-6
    _plot_runs(ax, recs_all, metric, floor)
    ax.axhline(floor, color="grey", ls=":", lw=1)
    ax.annotate(
        "error 0 (exact)",
        (0.01, floor),
        xycoords=("axes fraction", "data"),
        va="bottom",
        fontsize=8,
        color="grey",
    )
    ax.set_yscale("log")
    ax.set_ylim(bottom=floor / 2)
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel(f"{metric.upper()} against A (linear)")
    img = results["image"]
    ax.set_title(f"Error against time, {img['width']}x{img['height']}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _parser() -> OneLineParser:
    p = OneLineParser(description="error against run time of B's mesh sizes")
    p.add_argument("scene")
    p.add_argument("--sizes", default=",".join(map(str, DEFAULT_SIZES)))
    p.add_argument("--out", default="out/mesh_sizes")
    p.add_argument("--width", type=int)
    p.add_argument("--height", type=int)
    p.add_argument("--repeats", type=int, default=1, help="time each render K times, keep the best")
    p.add_argument("--no-adaptive", action="store_true")
    p.add_argument(
        "--search",
        choices=("auto", "brute-force", "octree"),
        default="auto",
        help="the renders' search: auto (the octree on big scenes), brute-force, octree",
    )
    return p


def _sizes(text: str) -> list[int]:
    try:
        sizes = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise UsageError(f"--sizes: not a list of integers: {text}") from None
    if not sizes or min(sizes) < 1:
        raise UsageError("--sizes: mesh sizes must be >= 1")
    return sizes


def _scene(args):
    """The scene, at --width x --height when given (the field of view kept)."""
    if not (args.width or args.height):
        return load_scene(args.scene)
    with open(args.scene) as fh:
        data = json.load(fh)
    data["camera"]["width"] = args.width or data["camera"]["width"]
    data["camera"]["height"] = args.height or data["camera"]["height"]
    scene = load_scene(data)
    scene.source = args.scene
    return scene


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        sizes = _sizes(args.sizes)
    except UsageError as exc:
        return error(PROG, exc)
    try:
        scene = _scene(args)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f"{args.scene}: error: cannot read the scene ({exc})", file=sys.stderr)
        return 2
    try:
        import matplotlib  # noqa: F401

        plot = plot_error_vs_time
    except ImportError:
        print(f"{PROG}: matplotlib is not installed: no error_vs_time.png", file=sys.stderr)
        plot = None

    search = {"auto": comparison_search(scene), "octree": "octree"}.get(args.search)
    print(f"{PROG}: {comparison_note(scene, search)}", file=sys.stderr)

    def progress(f, what):
        print(f"{PROG}: {f * 100:5.1f}% {what}", file=sys.stderr)

    compare_mesh_sizes(
        scene,
        sizes,
        args.out,
        adaptive=not args.no_adaptive,
        repeats=args.repeats,
        plot=plot,
        progress=progress,
        search=search,
    )
    with open(os.path.join(args.out, "report.md")) as fh:
        print(fh.read())
    print(
        f"wrote {args.out}/results.json, report.md" + (", error_vs_time.png" if plot else ""),
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
