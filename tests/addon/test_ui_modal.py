"""Blender 3.4's real interface under Xvfb (tests/addon/ui_driver.py): button renders cancelled
with Esc in the render window, the two comparisons running in the background and stopped with
Esc, the confirm dialog with its estimate. No timing is asserted (the driver records it)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))


@pytest.mark.blender_cli
def test_modal_renders_and_comparisons_in_the_real_interface(blender_cli, tmp_path):
    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run is not installed (apt-get install xvfb)")
    proc = subprocess.run(
        [
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1600x1000x24",
            blender_cli,
            "--factory-startup",
            "--enable-event-simulate",
            "--python",
            os.path.join(HERE, "ui_driver.py"),
            "--",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=str(tmp_path),
    )
    text = proc.stdout + proc.stderr
    report = json.loads((tmp_path / "ui.json").read_text())
    assert proc.returncode == 0 and "error" not in report, (report.get("error"), text[-3000:])
    assert "Traceback" not in text, text[-3000:]
    # Every button render ended (cancelled, or done when Esc came after its end) and the next
    # one started: no crash, no render left running, none refused.
    assert len(report["renders"]) == 3, report
    assert all(r["status"] in ("ok", "cancelled") for r in report["renders"]), report
    assert all(r["windows"] == 2 for r in report["renders"]), "shown in the render window"
    # Both comparisons were running in the background (the modal operator returned at once)
    # and ended (stopped by Esc, unless done before it); the Cycles one put the engine back.
    assert "mesh_compare" in report and "cycles_compare" in report, report
    assert report["cycles_compare"]["engine_after"] == "RAYTREE"
    # One that finished before its Esc was seen is reported as finished, with its report (a
    # cancelled one writes none, unless the Esc came between the report's writing and its end).
    if report["mesh_compare"]["finished"]:
        assert (tmp_path / "report" / "results.json").exists(), report["mesh_compare"]


@pytest.mark.blender_cli
def test_installed_addon_and_a_script_copy_exit_cleanly(blender_cli, tmp_path):
    """The add-on installed in the user's config (a temporary one) and the repository's copy
    registered by scripts/render_blend.py: both renders work and Blender exits with no
    traceback (it used to print "unregister_class ... missing bl_rna" for each class)."""
    repo = os.path.dirname(os.path.dirname(HERE))
    zip_path = tmp_path / "raytree.zip"
    subprocess.run(
        [
            sys.executable,
            os.path.join(repo, "scripts", "build_addon_zip.py"),
            "--out",
            str(zip_path),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    env = dict(
        os.environ,
        BLENDER_USER_CONFIG=str(tmp_path / "config"),
        BLENDER_USER_SCRIPTS=str(tmp_path / "scripts"),
    )
    install = (
        f"import bpy; bpy.ops.preferences.addon_install(filepath={str(zip_path)!r}); "
        "bpy.ops.preferences.addon_enable(module='raytree'); bpy.ops.wm.save_userpref()"
    )
    subprocess.run(
        [blender_cli, "-b", "--python-expr", install], env=env, check=True, capture_output=True
    )
    sample = os.path.join(repo, "blend_samples", "room_mirror.blend")
    runs = [
        [blender_cli, "-b", sample, "-E", "RAYTREE", "-o", str(tmp_path / "f_"), "-f", "1"],
        [
            blender_cli,
            "-b",
            sample,
            "--python",
            os.path.join(repo, "scripts", "render_blend.py"),
            "--",
            "--out",
            str(tmp_path / "x.png"),
        ],
    ]
    for cmd in runs:
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        text = proc.stdout + proc.stderr
        assert proc.returncode == 0, text[-3000:]
        assert "Traceback" not in text and "unregister" not in text, text[-3000:]
    assert (tmp_path / "f_0001.png").exists() and (tmp_path / "x.png").exists()
