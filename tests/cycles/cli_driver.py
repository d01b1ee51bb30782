"""Runs every check of cycles_checks.py inside Debian's Blender 3.4:

    blender -b --factory-startup --python tests/cycles/cli_driver.py -- OUT.json

and writes {name: {"outcome": "passed"|"failed", "message": ...}} to OUT.json.
"""

import json
import os
import sys
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path[:0] = [REPO, HERE]

import bpy  # noqa: E402
import cycles_checks  # noqa: E402

import addon  # noqa: E402
from addon import cycles_compare  # noqa: E402

out_path = sys.argv[sys.argv.index("--") + 1]
addon.register()
if not hasattr(bpy.types, "RAYTREE_OT_compare_cycles"):
    cycles_compare.register()
outcomes = {"blender": bpy.app.version_string}
for name, fn in cycles_checks.CHECKS.items():
    cycles_checks.reset()
    try:
        fn()
        outcomes[name] = {"outcome": "passed", "message": ""}
    except Exception:
        outcomes[name] = {"outcome": "failed", "message": traceback.format_exc()}
with open(out_path, "w", encoding="utf-8") as fh:
    json.dump(outcomes, fh, indent=1)
