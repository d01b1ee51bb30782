"""Runs every check of checks.py inside Debian's Blender 3.4:

    blender -b --factory-startup --python tests/addon/cli_driver.py -- OUT.json [NAME ...]

and writes {name: {"outcome": "passed"|"failed"|"skipped", "message": ...}} to OUT.json.
"""

import json
import os
import sys
import tempfile
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path[:0] = [REPO, HERE]

import checks  # noqa: E402

import addon  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1 :]
out_path, wanted = argv[0], argv[1:]
addon.register()
outcomes = {}
for name, fn in checks.CHECKS.items():
    if wanted and name not in wanted:
        continue
    checks.reset()
    with tempfile.TemporaryDirectory() as tmp:
        try:
            fn(tmp) if checks.needs_tmp(fn) else fn()
            outcomes[name] = {"outcome": "passed", "message": ""}
        except checks.Skip as exc:
            outcomes[name] = {"outcome": "skipped", "message": str(exc)}
        except Exception:
            outcomes[name] = {"outcome": "failed", "message": traceback.format_exc()}
with open(out_path, "w", encoding="utf-8") as fh:
    json.dump(outcomes, fh, indent=1)
