"""Command line: ``python -m raytree_core render SCENE.json --algorithm A --out IMAGE``.

Exit status: 0 on success, 2 for bad input (one line on stderr naming the file, the place and
what is wrong; never a traceback), 130 when interrupted.
"""

from __future__ import annotations

import json
import sys

from ..algorithms.render import render
from ..algorithms.table import NAMES as ALGORITHMS
from ..algorithms.table import algorithm
from ..errors import RenderCancelled, SceneError, WorkerError
from ..geometry.scene import load_scene
from .cliutil import OneLineParser, check_writable, error, progress_printer
from .imageio import FORMATS, write_array, write_bytes, write_image

__all__ = ["OneLineParser", "main"]

PROG = "raytree"


def _parser() -> OneLineParser:
    parser = OneLineParser(prog=PROG, description="RayTree: da Cunha & Freitas (1987) ray tracer")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene JSON file")
    r.add_argument("scene", help="scene file (raytree-scene JSON)")
    r.add_argument("--algorithm", "-a", default="A", choices=ALGORITHMS)
    r.add_argument("--mesh", "-n", type=int, default=4, help="mesh size n of Algorithm B")
    r.add_argument(
        "--workers", "-j", type=int, default=1, help="worker processes for the ray trees"
    )
    r.add_argument("--scheduler", help="a Dask scheduler (tcp://HOST:8786) to render on")
    r.add_argument("--out", "-o", required=True, help="image: .png (8-bit sRGB) or .npy (float32)")
    r.add_argument("--stats", help="write the render's statistics as JSON")
    r.add_argument("--aov-polygon", help="write the int32 face index seen at each pixel (.npy)")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress or warnings")
    r.error = parser.error
    return parser


def _problem(args) -> str | None:
    """The first thing wrong with the options, asked before the scene is read."""
    if algorithm(args.algorithm).needs_mesh and args.mesh < 1:
        return f"--mesh must be at least 1, got {args.mesh}"
    if args.workers < 1:
        return f"--workers must be at least 1, got {args.workers}"
    problems = [check_writable(args.out, "--out", FORMATS)]
    if args.stats:
        problems.append(check_writable(args.stats, "--stats"))
    if args.aov_polygon:
        problems.append(check_writable(args.aov_polygon, "--aov-polygon", (".npy",)))
    return next((p for p in problems if p), None)


def _write(args, result) -> None:
    write_image(args.out, result.image)
    if args.stats:
        write_bytes(args.stats, (json.dumps(result.stats, indent=2) + "\n").encode())
    if args.aov_polygon:
        write_array(args.aov_polygon, result.polygon_ids)
    if args.quiet:
        return
    s = result.stats
    print(
        f"{PROG}: {args.algorithm} {s['image']['width']}x{s['image']['height']}: "
        f"{s['rays']['total']} rays in {s['seconds']['total']:.2f} s -> {args.out}",
        file=sys.stderr,
    )
    if s["non_finite_pixels"]:
        print(
            f"{PROG}: warning: {s['non_finite_pixels']} pixel(s) out of float32 range",
            file=sys.stderr,
        )


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    problem = _problem(args)
    if problem:
        return error(PROG, problem)
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    if not args.quiet:
        for w in scene.warnings:
            print(f"{args.scene}: warning: {w}", file=sys.stderr)
    try:
        result = render(
            scene,
            algorithm=args.algorithm,
            mesh=args.mesh,
            progress=None if args.quiet else progress_printer(sys.stderr, PROG),
            workers=args.workers,
            scheduler=args.scheduler,
        )
    except (KeyboardInterrupt, RenderCancelled):
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except WorkerError as exc:
        return error(PROG, exc, status=1)
    _write(args, result)
    return 0
