"""F12s of Blender's default cube through the RayTree engine, for scripts/benchmark.py's
``--blender`` section (raytree_core never touches bpy: this script does, in its own process).

    python scripts/bench_f12.py WIDTH HEIGHT WORKERS [F12S] [LEVELS]  (a Python with bpy 5.0.1)

LEVELS > 0 gives the cube a Subdivision Surface modifier of that many levels (6: 24,576
faces, a heavier F12 of an artist's scene) and renders it with Algorithm C; 0 (the default)
renders the plain cube with A.

Sets Workers (which starts the worker processes in the background, as in the add-on's panel)
and presses F12 at once, then F12S - 1 more times (default 3 in all), as an artist would.
Prints one JSON line: the first F12's seconds, the best of the later ones' (each from F12 to
the image's hand-off to Blender), the worker processes used, and a digest of the image (the
same pixels for any number of workers).
"""

import hashlib
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import bpy  # noqa: E402

import addon  # noqa: E402
from addon import engine  # noqa: E402


def main():
    args = sys.argv[1:]
    if len(args) not in (3, 4, 5) or not all(a.isdigit() for a in args) or "0" in args[:4]:
        print(
            "bench_f12: expected WIDTH HEIGHT WORKERS [F12S] [LEVELS], whole numbers",
            file=sys.stderr,
        )
        sys.exit(2)
    width, height, workers, f12s, levels = (int(a) for a in [*args, "3", "0"][:5])
    addon.register()
    bpy.ops.wm.read_factory_settings(use_empty=False)  # the default cube, camera and light
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.raytree.algorithm = "C" if levels else "A"
    if levels:
        cube = bpy.data.objects["Cube"]
        mod = cube.modifiers.new("Subdivision", "SUBSURF")
        mod.levels = mod.render_levels = levels
    scene.raytree.workers = workers
    seconds, digests = [], set()
    for _ in range(f12s):
        t0 = time.perf_counter()
        bpy.ops.render.render()
        seconds.append(round(time.perf_counter() - t0, 3))
        result = engine.LAST["result"]
        digests.add(hashlib.sha1(result.image.tobytes()).hexdigest())
    out = {
        "first_seconds": seconds[0],
        "seconds": min(seconds[1:] or seconds),
        "all_seconds": seconds,
        "worker_processes": result.stats.get("worker_processes"),
        "digest": digests.pop() if len(digests) == 1 else "differs between F12s",
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
