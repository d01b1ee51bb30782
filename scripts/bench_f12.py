"""One F12 of Blender's default cube through the RayTree engine, for scripts/benchmark.py's
``--blender`` section (raytree_core never touches bpy: this script does, in its own process).

    python scripts/bench_f12.py WIDTH HEIGHT WORKERS      (a Python with bpy 5.0.1)

Prints one JSON line: F12's seconds (the image's hand-off to Blender included), the worker
processes started, and a digest of the image (the same pixels for any number of workers).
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
    if len(args) != 3 or not all(a.isdigit() and int(a) > 0 for a in args):
        print("bench_f12: expected WIDTH HEIGHT WORKERS, three whole numbers", file=sys.stderr)
        sys.exit(2)
    width, height, workers = (int(a) for a in args)
    addon.register()
    bpy.ops.wm.read_factory_settings(use_empty=False)  # the default cube, camera and light
    scene = bpy.context.scene
    scene.render.engine = "RAYTREE"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.raytree.algorithm = "A"
    scene.raytree.workers = workers
    t0 = time.perf_counter()
    bpy.ops.render.render()
    seconds = time.perf_counter() - t0
    result = engine.LAST["result"]
    digest = hashlib.sha1(result.image.tobytes()).hexdigest()
    processes = result.stats.get("worker_processes")
    print(
        json.dumps({"seconds": round(seconds, 3), "worker_processes": processes, "digest": digest})
    )


if __name__ == "__main__":
    main()
