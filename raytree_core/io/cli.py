"""Command line: ``python -m raytree_core render SCENE.json --algorithm A --out IMAGE``.

Exit status: 0 on success, 2 for bad input (one line on stderr naming the file, the place and
what is wrong; never a traceback), 130 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from ..algorithms.render import render
from ..algorithms.table import NAMES as ALGORITHMS
from ..algorithms.table import algorithm
from ..errors import RenderCancelled, SceneError, WorkerError
from ..geometry.scene import load_scene
from .imageio import FORMATS, write_array, write_bytes, write_image


class OneLineParser(argparse.ArgumentParser):
    """argparse with bad arguments reported in one line (what and why) and exit status 2,
    rather than a usage block; shared by the scripts in scripts/."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def _progress_printer(stream, delay: float = 2.0, every: float = 1.0):
    """Progress on stderr, only for renders longer than ``delay`` seconds."""
    start = time.perf_counter()
    last = [start]

    def show(fraction: float, phase: str) -> None:
        now = time.perf_counter()
        if now - start >= delay and now - last[0] >= every:
            last[0] = now
            stream.write(f"raytree: {fraction * 100:5.1f}% {phase} ({now - start:.1f} s)\n")
            stream.flush()

    return show


def _check_writable(path: str, what: str, extensions=None) -> str | None:
    folder = os.path.dirname(os.path.abspath(path))
    if extensions and os.path.splitext(path)[1].lower() not in extensions:
        ext = os.path.splitext(path)[1] or "(none)"
        return f"{path}: {what}: unknown extension {ext} (use {' or '.join(extensions)})"
    if not os.path.isdir(folder):
        return f"{path}: {what}: the folder {folder} does not exist"
    if not os.access(folder, os.W_OK):
        return f"{path}: {what}: the folder {folder} is not writable"
    return None


def main(argv=None) -> int:
    parser = OneLineParser(
        prog="raytree", description="RayTree: da Cunha & Freitas (1987) ray tracer"
    )
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene JSON file")
    r.add_argument("scene", help="scene file (raytree-scene JSON)")
    r.add_argument("--algorithm", "-a", default="A", choices=ALGORITHMS)
    r.add_argument("--mesh", "-n", type=int, default=4, help="mesh size n of Algorithm B")
    r.add_argument(
        "--workers", "-j", type=int, default=1, help="worker processes for the ray trees"
    )
    r.add_argument("--out", "-o", required=True, help="image: .png (8-bit sRGB) or .npy (float32)")
    r.add_argument("--stats", help="write the render's statistics as JSON")
    r.add_argument("--aov-polygon", help="write the int32 face index seen at each pixel (.npy)")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress or warnings")
    r.error = parser.error
    args = parser.parse_args(argv)

    if algorithm(args.algorithm).needs_mesh and args.mesh < 1:
        print(f"raytree: error: --mesh must be at least 1, got {args.mesh}", file=sys.stderr)
        return 2
    if args.workers < 1:
        print(f"raytree: error: --workers must be at least 1, got {args.workers}", file=sys.stderr)
        return 2
    problems = [_check_writable(args.out, "--out", FORMATS)]
    if args.stats:
        problems.append(_check_writable(args.stats, "--stats"))
    if args.aov_polygon:
        problems.append(_check_writable(args.aov_polygon, "--aov-polygon", (".npy",)))
    for p in problems:
        if p:
            print(f"raytree: error: {p}", file=sys.stderr)
            return 2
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
            progress=None if args.quiet else _progress_printer(sys.stderr),
            workers=args.workers,
        )
    except (KeyboardInterrupt, RenderCancelled):
        print("raytree: interrupted", file=sys.stderr)
        return 130
    except WorkerError as exc:
        print(f"raytree: error: {exc}", file=sys.stderr)
        return 1
    write_image(args.out, result.image)
    if args.stats:
        write_bytes(args.stats, (json.dumps(result.stats, indent=2) + "\n").encode())
    if args.aov_polygon:
        write_array(args.aov_polygon, result.polygon_ids)
    if not args.quiet:
        s = result.stats
        print(
            f"raytree: {args.algorithm} {s['image']['width']}x{s['image']['height']}: "
            f"{s['rays']['total']} rays in {s['seconds']['total']:.2f} s -> {args.out}",
            file=sys.stderr,
        )
        if s["non_finite_pixels"]:
            print(
                f"raytree: warning: {s['non_finite_pixels']} pixel(s) out of float32 range",
                file=sys.stderr,
            )
    return 0
