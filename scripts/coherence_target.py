"""B's cells across surfaces against A on a dense scanned-like mesh, the coherence target.

    .venv/bin/python scripts/coherence_target.py [POLYGONS] [WIDTH] [HEIGHT]

Defaults 70000 640 480: analysis/scenes.scanned_scene(..., smooth=True), D n = 4 with the
"polygon" and the "surface" cells against C (the octree; its image is A's). Prints the primary
rays and the pixels darker than C's by more than 16/255, everywhere and away from edges
(analysis/coherence.py), as JSON.
"""

from __future__ import annotations

import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from raytree_core.analysis.coherence import measure  # noqa: E402
from raytree_core.analysis.scenes import scanned_scene  # noqa: E402


def main(argv) -> int:
    try:
        polygons, width, height = (int(a) for a in (argv + ["70000", "640", "480"][len(argv) :]))
    except ValueError:
        print("usage: coherence_target.py [POLYGONS] [WIDTH] [HEIGHT] (whole numbers)")
        return 2
    data = scanned_scene(polygons, width, height, smooth=True)
    print(json.dumps(measure(data), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
