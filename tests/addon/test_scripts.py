"""The scripts a user runs: headless rendering of a .blend in both Blender versions (against the
core's render of the sample's exported JSON), its errors, and the installable zip."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))
RENDER_BLEND = os.path.join(REPO, "scripts", "render_blend.py")
SAMPLE = os.path.join(REPO, "blend_samples", "room_mirror.blend")
SAMPLE_JSON = SAMPLE[:-6] + ".json"


def have_bpy():
    return subprocess.run([sys.executable, "-c", "import bpy"], capture_output=True).returncode == 0


needs_bpy = pytest.mark.skipif(not have_bpy(), reason="the bpy module (Blender 5.0) is missing")


def run_34(blender, blend, *args, expr=None):
    cmd = [blender, "-b"]
    if blend:
        cmd.append(blend)
    cmd += ["--python-expr", expr] if expr else ["--python", RENDER_BLEND, "--", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def run_50(blend, *args):
    cmd = [sys.executable, RENDER_BLEND] + ([blend] if blend else []) + list(args)
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=REPO)


def expected_image(algorithm="A"):
    import raytree_core

    return raytree_core.render(raytree_core.load_scene(SAMPLE_JSON), algorithm).image


def assert_one_line_error(proc, *words, unwritten=()):
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("render_blend:")]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    for word in words:
        assert word in lines[0], lines[0]
    for path in unwritten:
        assert not os.path.exists(path), f"{path} written despite the error"


ORTHO_EXPR = (
    "import bpy, sys; bpy.data.cameras[0].type = 'ORTHO'; "
    "bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])"
)


@pytest.mark.blender_cli
def test_render_blend_in_blender_34(blender_cli, tmp_path):
    out, stats, ids = tmp_path / "a.npy", tmp_path / "a.json", tmp_path / "ids.npy"
    proc = run_34(
        blender_cli,
        SAMPLE,
        "--algorithm",
        "A",
        "--out",
        str(out),
        "--stats",
        str(stats),
        "--aov-polygon",
        str(ids),
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = np.load(out)
    assert np.allclose(got, expected_image(), rtol=1e-6, atol=1e-7)
    assert json.loads(stats.read_text())["rays"]["total"] > 0
    assert np.load(ids).shape == got.shape[:2]
    png = tmp_path / "a.png"
    assert run_34(blender_cli, SAMPLE, "--out", str(png)).returncode == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.blender_cli
def test_render_blend_errors_in_blender_34(blender_cli, tmp_path):
    ortho = tmp_path / "ortho.blend"
    subprocess.run(
        [blender_cli, "-b", SAMPLE, "--python-expr", ORTHO_EXPR, "--", str(ortho)],
        capture_output=True,
        timeout=120,
        check=True,
    )
    out = tmp_path / "x.png"
    assert_one_line_error(
        run_34(blender_cli, str(ortho), "--out", str(out)),
        "orthographic",
        "Camera",
        unwritten=[out],
    )
    bad = tmp_path / "no" / "dir" / "x.png"
    assert_one_line_error(
        run_34(blender_cli, SAMPLE, "--out", str(bad)), "does not exist", unwritten=[bad]
    )
    assert_one_line_error(
        run_34(blender_cli, SAMPLE, "--out", str(tmp_path / "x.jpg")), "unknown extension"
    )
    assert_one_line_error(run_34(blender_cli, None, "--out", str(out)), "no .blend")
    assert_one_line_error(
        run_34(blender_cli, SAMPLE, "--algorithm", "Z", "--out", str(out)), "--algorithm"
    )
    assert not out.exists()


@pytest.mark.blender
@needs_bpy
def test_render_blend_with_bpy_module(tmp_path):
    out, stats = tmp_path / "a.npy", tmp_path / "a.json"
    proc = run_50(SAMPLE, "--algorithm", "A", "--out", str(out), "--stats", str(stats))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert np.allclose(np.load(out), expected_image(), rtol=1e-6, atol=1e-7)
    assert json.loads(stats.read_text())["algorithm"] == "A"


@pytest.mark.blender
@needs_bpy
def test_render_blend_errors_with_bpy_module(tmp_path):
    ortho = tmp_path / "ortho.blend"
    make = subprocess.run(
        [
            sys.executable,
            "-c",
            f"import bpy, sys; bpy.ops.wm.open_mainfile(filepath={SAMPLE!r}); " + ORTHO_EXPR[17:],
            str(ortho),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert make.returncode == 0, make.stderr[-2000:]
    out = tmp_path / "x.png"
    assert_one_line_error(run_50(str(ortho), "--out", str(out)), "orthographic", unwritten=[out])
    assert_one_line_error(
        run_50(str(tmp_path / "missing.blend"), "--out", str(out)), "no such file", unwritten=[out]
    )
    assert_one_line_error(run_50(SAMPLE, "--out", str(tmp_path / "no" / "x.png")), "does not exist")
    assert_one_line_error(
        run_50(SAMPLE, "--mesh", "0", "--algorithm", "B", "--out", str(out)), "--mesh"
    )


def build_zip(*args):
    """Run scripts/build_addon_zip.py; the path it printed."""
    proc = subprocess.run(
        [sys.executable, os.path.join(REPO, "scripts", "build_addon_zip.py"), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


@pytest.fixture(scope="module")
def addon_zip(tmp_path_factory):
    """The Blender 3.4+ zip: everything in one folder, raytree/, with the core vendored."""
    out = tmp_path_factory.mktemp("zip") / "raytree.zip"
    build_zip("--out", str(out))
    import zipfile

    names = zipfile.ZipFile(out).namelist()
    assert "raytree/__init__.py" in names and "raytree/blender_manifest.toml" in names
    assert "raytree/raytree_core/algorithms/render.py" in names, "the core is vendored"
    assert not [n for n in names if "__pycache__" in n]
    return out


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    """The 4.2+ extension built and validated by Blender's own tool (tests/addon/
    test_packaging.py checks what it holds)."""
    import build_addon_zip

    if build_addon_zip.find_blender_ext() is None:
        pytest.skip("Blender's extension tool (blender_ext.py, Blender 4.2+) is not installed")
    return build_zip("--extension", "--out-dir", str(tmp_path_factory.mktemp("extension")))


def install(cmd, tmp_path, env):
    """Run install_zip.py (the command ends with the zip): the steps it went through."""
    report = tmp_path / "report.json"
    proc = subprocess.run(
        [*cmd, str(report)],
        capture_output=True,
        text=True,
        timeout=300,
        env=dict(os.environ, **env),
        cwd=str(tmp_path),
    )
    assert report.exists(), proc.stderr[-2000:]
    result = json.loads(report.read_text())
    assert result["ok"], result.get("error") or proc.stderr[-2000:]
    return result["steps"]


@pytest.mark.blender_cli
def test_zip_installs_from_preferences_in_blender_34(blender_cli, addon_zip, tmp_path):
    script = os.path.join(HERE, "install_zip.py")
    cmd = [blender_cli, "-b", "--factory-startup", "--python", script, "--", str(addon_zip)]
    steps = install(cmd, tmp_path, {"BLENDER_USER_SCRIPTS": str(tmp_path / "scripts")})
    assert "core: raytree.raytree_core" in steps


@pytest.mark.blender
@needs_bpy
@pytest.mark.parametrize("kind", ["addon_zip", "extension_zip"])
def test_zip_installs_as_extension_in_blender_50(kind, request, tmp_path):
    """Both zips install from Get Extensions > Install from Disk: the 3.4 one (Blender finds
    the manifest in its one folder) and the one Blender's tool builds."""
    path = request.getfixturevalue(kind)
    cmd = [sys.executable, os.path.join(HERE, "install_zip.py"), str(path)]
    steps = install(cmd, tmp_path, {"BLENDER_USER_RESOURCES": str(tmp_path / "user")})
    assert "core: bl_ext.user_default.raytree.raytree_core" in steps


@pytest.mark.blender_cli
def test_real_interface_under_xvfb(blender_cli, tmp_path):
    """Blender 3.4's real interface: the RayTree panels draw without an error, the "Render A"
    button's modal path (the core in a thread) finishes with its image, and a screenshot is
    saved (docs/img/render_panel.png is made by the same script)."""
    import shutil

    if shutil.which("xvfb-run") is None:
        pytest.skip("xvfb-run is not installed (apt-get install xvfb)")
    shot = tmp_path / "shot.png"
    proc = subprocess.run(
        [
            "xvfb-run",
            "-a",
            "-s",
            "-screen 0 1600x1200x24",
            blender_cli,
            "--factory-startup",
            "--python",
            os.path.join(REPO, "scripts", "screenshot_ui.py"),
            "--",
            "--out",
            str(shot),
        ],
        capture_output=True,
        text=True,
        timeout=180,
        cwd=str(tmp_path),
    )
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0 and shot.exists(), text[-3000:]
    assert "Traceback" not in text and "screenshot_ui: error" not in text, text[-3000:]
    assert "screenshot_ui: RayTree A:" in text and " rays, " in text, text[-3000:]
    head = shot.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    assert int.from_bytes(head[16:20], "big") == 1600 and int.from_bytes(head[20:24], "big") == 1200
