"""Builds the hand-made sample scenes of blend_samples/ as scene JSON (no Blender needed).

    python scripts/make_sample_scenes.py            # writes blend_samples/room.json

room.json: a room (floor, back and left walls) with a mirror on the left wall, a transparent
sheet, a box and a hexagonal prism (n-gon caps), under a point lamp and a spot lamp
(raytree_core/analysis/scenes.py builds it).
"""

from __future__ import annotations

import json
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from raytree_core.analysis.scenes import room  # noqa: E402
from raytree_core.io.cliutil import OneLineParser  # noqa: E402

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "blend_samples")


def main(argv=None) -> int:
    p = OneLineParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=OUT)
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "room.json")
    with open(path, "w") as fh:
        json.dump(room(), fh, indent=1)
        fh.write("\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
