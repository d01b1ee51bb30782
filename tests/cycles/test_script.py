"""scripts/compare_cycles.py, the command line over the comparison: a small run in each
Blender (bpy 5.0 module, Debian's 3.4 executable) writes the report and leaves the .blend
alone; bad input gives one line on stderr and exit status 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
SCRIPT = os.path.join(REPO, "scripts", "compare_cycles.py")
SAMPLE = os.path.join(REPO, "blend_samples", "cycles_reference.blend")
REPORT = {"results.json", "report.md", "side_by_side.png", "difference.png"}


def _env():
    return dict(os.environ, PYTHONPATH=REPO)


def run_50(*args):
    cmd = [sys.executable, SCRIPT, *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=_env())


def run_34(exe, blend, *args):
    cmd = [exe, "-b", *([blend] if blend else []), "--python", SCRIPT, "--", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def one_line_error(proc, words):
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("compare_cycles:")]
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 1 and "error" in lines[0] and words in lines[0], proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr


def check_report(proc, out, blender_major):
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert REPORT <= set(os.listdir(out))
    results = json.loads((out / "results.json").read_text())
    assert results["blender"].startswith(blender_major)
    assert [r["samples"] for r in results["cycles"]] == [1]
    assert {(r["shading"], r["algorithm"]) for r in results["raytree"]} == {
        ("paper", "A"),
        ("paper", "B n=4"),
        ("calibrated", "A"),
        ("calibrated", "B n=4"),
    }
    assert results["reference"]["samples"] == 2


@pytest.mark.blender
def test_small_comparison_with_bpy_module(tmp_path):
    pytest.importorskip("bpy")
    before = os.stat(SAMPLE).st_mtime_ns
    out = tmp_path / "report"
    proc = run_50(SAMPLE, "--samples", "1", "--reference-samples", "2", "--out", str(out))
    check_report(proc, out, "5.")
    assert os.stat(SAMPLE).st_mtime_ns == before  # never saved


@pytest.mark.blender
def test_bad_input_with_bpy_module(tmp_path):
    pytest.importorskip("bpy")
    one_line_error(run_50(), "no .blend given")
    one_line_error(run_50(str(tmp_path / "none.blend")), "no such file")
    one_line_error(run_50(SAMPLE, "--samples", "1,x"), "--samples")
    one_line_error(run_50(SAMPLE, "--mesh", "1"), "--mesh >= 2")
    one_line_error(run_50(SAMPLE, "--out", str(tmp_path / "no" / "dir")), "does not exist")
    one_line_error(run_50(SAMPLE, "--frobnicate"), "unrecognized arguments")


@pytest.mark.blender_cli
def test_small_comparison_in_blender_34(blender_exe, tmp_path):
    out = tmp_path / "report"
    proc = run_34(
        blender_exe, SAMPLE, "--samples", "1", "--reference-samples", "2", "--out", str(out)
    )
    check_report(proc, out, "3.")


@pytest.mark.blender_cli
def test_bad_input_in_blender_34(blender_exe, tmp_path):
    one_line_error(run_34(blender_exe, None, SAMPLE), "give the .blend to blender")
    one_line_error(run_34(blender_exe, None), "no .blend given")
