"""Command line: ``python -m raytree_core render SCENE.json --algorithm A --out IMAGE``.

Exit status: 0 on success; 2 for bad input, a render refused as too large for the memory, or an
output that cannot be written (one line on stderr naming the file, the place and what is wrong;
never a traceback); 1 when the render itself fails (a worker died, memory ran out all the same);
130 when interrupted (SIGINT, Ctrl-C) and 143 when terminated (SIGTERM): both stop the render or
the write with "raytree: interrupted", and an output being written is never left half-written.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import threading
from argparse import ArgumentTypeError

from ..algorithms.limits import (
    MEMORY_LIMIT_VARIABLE,
    check_memory,
    check_workers,
    estimate_time,
    memory_limit,
    parse_size,
)
from ..algorithms.render import render, with_search
from ..algorithms.table import NAMES as ALGORITHMS
from ..algorithms.table import algorithm
from ..errors import (
    RenderCancelled,
    ResourceError,
    SceneError,
    WorkerError,
    one_line,
    shown,
    shown_path,
)
from ..geometry.scene import load_scene
from .cliutil import OneLineParser, UsageError, check_writable, error, progress_printer
from .imageio import FORMATS, write_array, write_bytes, write_image

__all__ = ["OneLineParser", "main"]

PROG = "raytree"
SEARCH_OPTIONS = {"brute-force": "brute force", "octree": "octree"}  # spelling -> table.py's


def _size(text: str):
    if text == "auto":
        return text
    try:
        return parse_size(text)
    except ValueError as exc:
        raise ArgumentTypeError(f"{shown(text)}: {exc}") from None


def _parser() -> OneLineParser:
    parser = OneLineParser(prog=PROG, description="RayTree: da Cunha & Freitas (1987) ray tracer")
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a scene JSON file")
    r.add_argument("scene", help="scene file (raytree-scene JSON)")
    r.add_argument("--algorithm", "-a", default="A", choices=ALGORITHMS)
    r.add_argument("--mesh", "-n", type=int, default=4, help="mesh size n of Algorithm B")
    r.add_argument(
        "--workers",
        "-j",
        type=int,
        default=1,
        help="workers for the ray trees: this process and K - 1 more",
    )
    r.add_argument("--scheduler", help="a Dask scheduler (tcp://HOST:8786) to render on")
    r.add_argument(
        "--search",
        choices=tuple(SEARCH_OPTIONS),
        help="the search for hits: brute-force (A and B's) or octree (C and D's; A with "
        "octree is C, B is D); default the algorithm's own",
    )
    r.add_argument("--out", "-o", required=True, help="image: .png (8-bit sRGB) or .npy (float32)")
    r.add_argument("--stats", help="write the render's statistics as JSON")
    r.add_argument("--aov-polygon", help="write the int32 face index seen at each pixel (.npy)")
    r.add_argument("--quiet", "-q", action="store_true", help="no progress or warnings")
    r.add_argument(
        "--memory-limit",
        type=_size,
        default="auto",
        metavar="SIZE",
        help=f"refuse a render estimated to need more (e.g. 8G, 512M, none); default "
        f"{MEMORY_LIMIT_VARIABLE} or the memory available",
    )
    r.error = parser.error
    return parser


def _outputs(args) -> list[tuple[str, str]]:
    """(option, path) of every output the command line will write, in writing order."""
    named = [("--out", args.out), ("--stats", args.stats), ("--aov-polygon", args.aov_polygon)]
    return [(option, path) for option, path in named if path]


def _same_file(a: str, b: str) -> bool:
    """Whether two paths name one file: the same real path (symlinks, "./x" and ".." resolved)
    or, where both exist, the same file (a hard link, a case-insensitive file system)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def _collision(args) -> str | None:
    """An output that would replace the scene or another output, asked before the render."""
    outputs = _outputs(args)
    for k, (option, path) in enumerate(outputs):
        if _same_file(path, args.scene):
            return f"{shown_path(path)}: {option} is the scene file itself (it would be replaced)"
        for other, earlier in outputs[:k]:
            if _same_file(path, earlier):
                return f"{shown_path(path)}: {option} and {other} are the same file"
    return None


def _problem(args) -> str | None:
    """The first thing wrong with the options, asked before the scene is read."""
    if algorithm(args.algorithm).needs_mesh and args.mesh < 1:
        return f"--mesh must be at least 1, got {args.mesh}"
    try:
        check_workers(args.workers)  # the rule render() applies (limits.py)
    except ValueError as exc:
        return f"--{exc}"
    if args.memory_limit == "auto":
        try:
            memory_limit()  # a bad RAYTREE_MEMORY_LIMIT is bad input, said before the render
        except ValueError as exc:
            return str(exc)
    extensions = {"--out": FORMATS, "--aov-polygon": (".npy",)}
    for option, path in _outputs(args):
        problem = check_writable(path, option, extensions.get(option))
        if problem:
            return problem
    return _collision(args)


def _write_one(option: str, path: str, write, value) -> None:
    """One output, written whole or not at all (imageio); an OSError becomes UsageError naming
    the option and the file (an earlier file of that name is kept as it was)."""
    try:
        write(path, value)
    except OSError as exc:
        why = exc.strerror or str(exc)
        raise UsageError(
            f"{shown_path(path)}: {option}: cannot write it: {why} (nothing written)"
        ) from None


def _write(args, result, said=0) -> None:
    """The outputs, then the summary line and the render's warnings after the ``said`` first
    (the scene's, said before it rendered)."""
    _write_one("--out", args.out, write_image, result.image)
    if args.stats:
        data = (json.dumps(result.stats, indent=2) + "\n").encode()
        _write_one("--stats", args.stats, write_bytes, data)
    if args.aov_polygon:
        _write_one("--aov-polygon", args.aov_polygon, write_array, result.polygon_ids)
    if args.quiet:
        return
    s = result.stats
    print(
        f"{PROG}: {args.algorithm} {s['image']['width']}x{s['image']['height']}: "
        f"{s['rays']['total']} rays in {s['seconds']['total']:.2f} s -> {shown_path(args.out)}",
        file=sys.stderr,
    )
    for w in s.get("warnings", [])[said:]:
        print(one_line(f"{PROG}: warning: {w}"), file=sys.stderr)
    if s["non_finite_pixels"]:
        print(
            f"{PROG}: warning: {s['non_finite_pixels']} pixel(s) out of float32 range",
            file=sys.stderr,
        )


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an exception so that it unwinds like Ctrl-C: the workers are stopped
    (parallel.py) and a temporary output file is removed (imageio._write_named)."""


def _raise_terminated(signum, frame):
    raise Terminated()


# A scene file this big holds about parallel.EARLY_POLYGONS polygons or more (the 70k-polygon
# scan is 3.8 MB), so its render starts its worker processes at its first line anyway; started
# before the file is read instead, they load Python and numpy (0.4-0.5 s) while it is read.
EARLY_SCENE_BYTES = 1 << 20


def _warm_up_for(args) -> set[int]:
    """The worker processes of a big scene's render on local workers, started now
    (parallel.warm_up_started): their pids."""
    if args.workers < 2 or args.scheduler:
        return set()
    try:
        if os.path.getsize(args.scene) < EARLY_SCENE_BYTES:
            return set()
    except OSError:  # (load_scene says what is wrong with the file)
        return set()
    from ..algorithms import parallel

    try:
        return parallel.warm_up_started(args.workers)
    except (OSError, WorkerError):  # the render starts them again, and says why it cannot
        return set()


def _render_and_write(args) -> int:
    problem = _problem(args)
    if problem:
        return error(PROG, problem)
    early = _warm_up_for(args)
    try:
        return _load_render_write(args)
    finally:
        if early:  # those the render did not take (it stops its own): a refusal, bad input
            from ..algorithms.parallel import stop_standby

            stop_standby(early)


def _load_render_write(args) -> int:
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    search = SEARCH_OPTIONS.get(args.search)
    if not args.quiet:
        for w in scene.warnings:
            print(one_line(f"{shown_path(args.scene)}: warning: {w}"), file=sys.stderr)
        _say_estimate(scene, args, search)
    result = render(
        scene,
        algorithm=args.algorithm,
        mesh=args.mesh,
        progress=None if args.quiet else progress_printer(sys.stderr, PROG),
        workers=args.workers,
        memory_limit=args.memory_limit,
        scheduler=args.scheduler,
        search=search,
    )
    _write(args, result, len(scene.warnings))
    return 0


def _say_estimate(scene, args, search) -> None:
    """Before a brute-force render that will take long: how long, as an estimate, and what the
    octree variant would take (limits.estimate_time)."""
    spec = with_search(algorithm(args.algorithm), search)
    # A render refused for its memory is said so alone (render() checks it again).
    check_memory(scene, args.workers, spec.search == "octree", args.memory_limit)
    found = estimate_time(scene, spec, args.mesh, args.workers)
    if found is not None:
        print(f"{PROG}: {found.line()}", file=sys.stderr)


def _out_of_memory(args) -> str:
    return (
        f"out of memory while rendering with {args.algorithm} and {args.workers} worker(s): "
        "try a smaller image, fewer --workers, a lower --memory-limit to be refused up front, "
        "or C or D (the octree) for a large mesh"
    )


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    from ..algorithms.parallel import keep_freed_memory

    keep_freed_memory()  # (this process is the command's own: malloc as a worker's)
    # SIGTERM as an exception, while main runs (only the main thread may set a handler).
    in_main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGTERM, _raise_terminated) if in_main else None
    try:
        return _render_and_write(args)
    except (KeyboardInterrupt, RenderCancelled) as exc:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 128 + signal.SIGTERM if isinstance(exc, Terminated) else 130
    except (UsageError, ResourceError) as exc:
        return error(PROG, exc)
    except WorkerError as exc:
        return error(PROG, exc, status=1)
    except MemoryError:
        return error(PROG, _out_of_memory(args), status=1)
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, old)
