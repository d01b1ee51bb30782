"""The Cycles checks (cycles_checks.py) in Debian's Blender 3.4, driven as `blender -b`.

Blender 3.4's Cycles multiplies a spot's edge by cos(angle from the axis) (4.0 dropped it);
the add-on exports ``axis_cosine`` for 3.x, and check_spot_cone_edge_on_the_same_pixels expects
each version's own formula.
"""

from __future__ import annotations

import json
import os
import subprocess

import pytest
from test_bpy import NAMES

HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.fixture(scope="session")
def cli_outcomes(blender_exe, tmp_path_factory):
    out = tmp_path_factory.mktemp("cycles_cli") / "outcomes.json"
    proc = subprocess.run(
        [
            blender_exe,
            "-b",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python",
            os.path.join(HERE, "cli_driver.py"),
            "--",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0 and out.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(out.read_text())


@pytest.mark.blender_cli
@pytest.mark.parametrize("name", NAMES)
def test_check(cli_outcomes, name):
    assert cli_outcomes["blender"].startswith("3."), cli_outcomes["blender"]
    outcome = cli_outcomes[name]
    assert outcome["outcome"] == "passed", outcome["message"]
