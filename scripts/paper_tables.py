"""The paper's Tables 1, 2 and 3 (da Cunha & Freitas 1987) measured on this renderer:

    python scripts/paper_tables.py [--scale 0.25] [--out DIR] [--scenes 1,4] [--table1-scene K]
                                   [--repeat N] [--scenes-dir DIR]

renders each scene of blend_samples/paper_scene_<k>.json (made by scripts/make_paper_scenes.py)
at 1024x768 times ``--scale`` with Algorithm A and with Algorithm B (n = 4), and prints beside
the paper's numbers: Table 3 (A's and B's primary rays and seconds, rays_A/rays_B, T_A/T_B),
the growth of A's time with polygons, lights and depth, Table 2 (scene 4's phases as shares of
the total) and the analogue of Table 1 (A's and B's colours at eight pixels of one scene and
their difference in %). Writes DIR/paper_tables.md and DIR/paper_tables.json (default DIR:
out/paper_tables/), and per scene A's and B's images (PNG) and A's polygon ids (.npy), so that
the ray counts can be checked against the covered pixels. The work is
raytree_core/analysis/paper_tables.py's; this is its command line.

"Rays" are primary rays, as in the paper (its rays_B is rays_A / 4 rounded up, in every row):
for A one per pixel where a polygon is seen, for B the corner rays of the cells plus the pixels
B traces one by one. Seconds are this machine's wall-clock time of one render each (the fastest
of ``--repeat`` renders); only the ratios measured in the same run are comparable with the
paper's Burroughs A10F. What matches the paper and what does not: docs/paper-tables.md.
"""

from __future__ import annotations

import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

from raytree_core import SceneError  # noqa: E402
from raytree_core.analysis.paper_tables import (  # noqa: E402
    DEFAULT_TABLE1_SCENE,
    build_report,
    check_options,
    write_report,
)
from raytree_core.io.cliutil import OneLineParser, UsageError, error, logger, os_error  # noqa: E402

PROG = "paper_tables.py"
DEFAULT_SCENES_DIR = os.path.join(REPO, "blend_samples")
DEFAULT_OUT = os.path.join(REPO, "out", "paper_tables")


def _parser() -> OneLineParser:
    p = OneLineParser(
        description="Render the paper's eight scenes with A and B and print Tables 1-3 beside "
        "the paper's numbers."
    )
    p.add_argument("--scale", type=float, default=1.0, help="image scale (1 = 1024x768)")
    p.add_argument("--out", default=DEFAULT_OUT, help="output folder (default out/paper_tables/)")
    p.add_argument("--scenes", default="", help="comma-separated scene numbers (default all)")
    p.add_argument(
        "--table1-scene",
        type=int,
        default=DEFAULT_TABLE1_SCENE,
        help=f"scene of the Table 1 analogue (default {DEFAULT_TABLE1_SCENE})",
    )
    p.add_argument(
        "--scenes-dir", default=DEFAULT_SCENES_DIR, help="folder of paper_scene_<k>.json"
    )
    p.add_argument(
        "--repeat", type=int, default=1, help="renders per algorithm and scene; the fastest counts"
    )
    return p


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        scenes = check_options(
            args.scale, args.repeat, args.scenes, args.table1_scene, args.scenes_dir
        )
        report = build_report(
            args.scale,
            scenes,
            args.table1_scene,
            args.scenes_dir,
            args.out,
            args.repeat,
            log=logger("paper_tables"),
        )
        sys.stdout.write(write_report(report, args.out))
        return 0
    except (UsageError, SceneError) as exc:
        return error(PROG, exc)
    except OSError as exc:
        return os_error(PROG, exc)


if __name__ == "__main__":
    sys.exit(main())
