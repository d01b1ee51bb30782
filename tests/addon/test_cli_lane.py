"""Every check of checks.py in Debian's Blender 3.4, driven as `blender -b --factory-startup`."""

from __future__ import annotations

import json
import os
import subprocess

import pytest
from checklist import check_names

HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.fixture(scope="session")
def cli_outcomes(blender_cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "outcomes.json"
    driver = os.path.join(HERE, "cli_driver.py")
    proc = subprocess.run(
        [
            blender_cli,
            "-b",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python",
            driver,
            "--",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0 and out.exists(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(out.read_text())


@pytest.mark.blender_cli
@pytest.mark.parametrize("name", check_names())
def test_check(cli_outcomes, name):
    outcome = cli_outcomes[name]
    if outcome["outcome"] == "skipped":
        pytest.skip(outcome["message"])
    assert outcome["outcome"] == "passed", outcome["message"]
