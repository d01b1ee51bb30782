"""How soon F12 can notice Esc: the longest time between two of the engine's polls of
``RenderEngine.test_break`` (Blender sets the flag on Esc; the render stops at the next poll).

    blender -b blend_samples/room_mirror.blend --python scripts/esc_latency.py -- \
        [--depth 8] [--size 960x540] [--algorithms A,B]

Prints, per algorithm, the polls, the render's seconds and the longest gap between polls.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import bpy

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)


def main():
    argv = sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="esc_latency")
    p.add_argument("--depth", type=int, default=8)
    p.add_argument("--size", default="960x540")
    p.add_argument("--algorithms", default="A,B")
    args = p.parse_args(argv)
    import addon
    from addon import engine

    addon.register()
    polls = []

    run_core = engine.run_core

    def timed_run_core(scene, algorithm, mesh, progress, cancel, *args):
        def polled():
            polls.append(time.perf_counter())
            return cancel()

        return run_core(scene, algorithm, mesh, progress, polled, *args)

    engine.run_core = timed_run_core  # the engine's own test_break, its every poll timed
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    scene.render.resolution_x, scene.render.resolution_y = map(int, args.size.split("x"))
    scene.render.resolution_percentage = 100
    scene.raytree.max_depth = args.depth
    for algorithm in args.algorithms.split(","):
        scene.raytree.algorithm = algorithm
        polls.clear()
        t0 = time.perf_counter()
        bpy.ops.render.render()
        t1 = time.perf_counter()
        stamps = [t0, *polls, t1]
        gaps = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
        k = max(range(len(gaps)), key=gaps.__getitem__)
        where = "before the first poll" if k == 0 else f"{stamps[k] - t0:.2f} s in"
        where = "after the last poll" if k == len(gaps) - 1 else where
        print(
            f"esc_latency: {algorithm} depth {args.depth} {args.size}: {len(polls)} polls in "
            f"{t1 - t0:.1f} s, the longest gap {gaps[k]:.3f} s ({where}); between polls "
            f"{max(gaps[1:-1], default=0.0):.3f} s, before the first {gaps[0]:.3f} s, after "
            f"the last {gaps[-1]:.3f} s",
            flush=True,
        )
    addon.unregister()


main()
