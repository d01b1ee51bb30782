"""The command line: exit codes, one-line errors naming file, place and problem, outputs."""

import json
import subprocess
import sys

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core.io.imageio import read_png

GOOD = scene(
    [quad("floor", [(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)])],
    [material()],
    [point_light((2, -2, 5))],
    width=16,
    height=12,
)


def run(*args, cwd=None):
    p = subprocess.run(
        [sys.executable, "-m", "raytree_core", *args], capture_output=True, text=True, cwd=cwd
    )
    return p.returncode, p.stdout, p.stderr


def write(tmp_path, data, name="scene.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_01_render_writes_png_npy_stats_and_aov(tmp_path):
    path = write(tmp_path, GOOD)
    code, _, err = run(
        "render",
        str(path),
        "--out",
        str(tmp_path / "a.png"),
        "--stats",
        str(tmp_path / "s.json"),
        "--aov-polygon",
        str(tmp_path / "ids.npy"),
    )
    assert code == 0, err
    png = read_png(tmp_path / "a.png")
    assert png.shape == (12, 16, 3)
    stats = json.loads((tmp_path / "s.json").read_text())
    assert stats["image"] == {"width": 16, "height": 12}
    ids = np.load(tmp_path / "ids.npy")
    assert ids.dtype == np.int32 and ids.shape == (12, 16)
    assert set(np.unique(ids)) <= {-1, 0} and (ids == 0).sum() == stats["rays"]["primary"]
    code, _, err = run("render", str(path), "--out", str(tmp_path / "a.npy"), "-q")
    assert code == 0 and err == ""
    img = np.load(tmp_path / "a.npy")
    assert img.dtype == np.float32 and img.shape == (12, 16, 3)


def bad(mutate):
    s = json.loads(json.dumps(GOOD))
    mutate(s)
    return s


CASES = [
    ('{"format": "raytree-scene", "version": 1,', "line 1 column 42", "invalid JSON"),
    (bad(lambda s: s.pop("camera")), "(top level)", "missing required key 'camera'"),
    (bad(lambda s: s["camera"].update(width=0)), "camera.width", "out of range"),
    (bad(lambda s: s["camera"].update(height=-3)), "camera.height", "out of range"),
    (bad(lambda s: s["camera"].update(fov_deg=180)), "camera.fov_deg", "out of range"),
    (bad(lambda s: s["camera"].update(fov_deg=0)), "camera.fov_deg", "out of range"),
    (bad(lambda s: s["camera"].update(eye="here")), "camera.eye", "expected a list of 3"),
    (
        bad(lambda s: s["meshes"][0]["faces"].append([0, 1, 40])),
        "meshes[0].faces[1]",
        "vertex index 40 out of range (mesh has 4 vertices)",
    ),
    (
        bad(lambda s: s["meshes"][0].update(material=3)),
        "meshes[0].material",
        "material index 3 out of range",
    ),
    (bad(lambda s: s["lights"][0].update(type="laser")), "lights[0].type", "unknown light"),
    (bad(lambda s: s["materials"][0].update(kt=1.5)), "materials[0].kt", "out of range"),
    (bad(lambda s: s.update(max_depth=0)), "max_depth", "out of range"),
    (bad(lambda s: s.update(format="obj")), "format", "expected 'raytree-scene'"),
]


@pytest.mark.parametrize("data, where, what", CASES)
def test_02_bad_scene_exits_2_with_one_line(tmp_path, data, where, what):
    path = write(tmp_path, data)
    out = tmp_path / "x.png"
    code, _, err = run("render", str(path), "--out", str(out))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"{path}: {where}: "), lines[0]
    assert what in lines[0]
    assert "Traceback" not in err
    assert not out.exists()


def test_03_nan_and_infinity_are_refused(tmp_path):
    text = json.dumps(GOOD).replace('"fov_deg": 50.0', '"fov_deg": NaN')
    code, _, err = run("render", str(write(tmp_path, text)), "--out", str(tmp_path / "x.png"))
    assert code == 2 and "NaN" in err and len(err.strip().splitlines()) == 1
    text = json.dumps(GOOD).replace("[2, -2, 5]", "[2, -2, Infinity]")
    code, _, err = run("render", str(write(tmp_path, text)), "--out", str(tmp_path / "x.png"))
    assert code == 2 and "Infinity" in err


def test_04_missing_file_unwritable_output_and_bad_arguments(tmp_path):
    code, _, err = run("render", str(tmp_path / "none.json"), "--out", str(tmp_path / "x.png"))
    assert code == 2 and "none.json" in err and "cannot read" in err
    path = write(tmp_path, GOOD)
    code, _, err = run("render", str(path), "--out", str(tmp_path / "no" / "x.png"))
    assert code == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1
    code, _, err = run("render", str(path), "--out", str(tmp_path / "x.tiff"))
    assert code == 2 and "unknown extension" in err
    code, _, err = run("render", str(path), "--out", str(tmp_path / "x.png"), "--algorithm", "Z")
    assert code == 2 and len(err.strip().splitlines()) == 1
    code, _, err = run("render", str(path), "--out", str(tmp_path / "x.png"), "-a", "B", "-n", "0")
    assert code == 2 and "--mesh" in err
