"""Bad input, hostile files and killed writes: one line and exit status 2, never a traceback,
never a hang, never a stray file. Each case is one a hardening review found
(docs/reliability.md)."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import warnings

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core import load_scene, render
from raytree_core.errors import LINE_LIMIT, SceneError, shown
from raytree_core.io import imageio
from raytree_core.io.cli import main

GOOD = scene(
    [quad("floor", [(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)])],
    [material(ks=0.5, kt=0.5, ior=1.5)],
    [point_light((2, -2, 5))],
    width=16,
    height=12,
)
TEXT = json.dumps(GOOD)
FOV = '"fov_deg": 50.0'
assert FOV in TEXT


def bad(mutate):
    s = json.loads(TEXT)
    mutate(s)
    return json.dumps(s).encode()


def cam(**keys):
    return bad(lambda s: s["camera"].update(**keys))


def mat(**keys):
    return bad(lambda s: s["materials"][0].update(**keys))


def vertex(value):
    return bad(lambda s: s["meshes"][0]["vertices"][1].__setitem__(2, value))


DEEP = ("[" * 1000 + "]" * 1000).encode()
# name: (file bytes, text the one line must hold)
CASES = {
    "non_utf8_byte": (TEXT.replace("floor", "fl\xf6or").encode("latin-1"), "not UTF-8 text"),
    "utf16_file": (TEXT.encode("utf-16"), "UTF-16"),
    "utf16_without_bom": (TEXT.encode("utf-16-le"), "UTF-16"),
    "utf32_file": (TEXT.encode("utf-32"), "UTF-16 or UTF-32"),
    "json_nested_1000_deep": (
        (TEXT[:-1] + ', "extra": ' + DEEP.decode() + "}").encode(),
        "nested too deeply",
    ),
    "whole_file_nested_100000_deep": (b"[" * 100_000, "nested too deeply"),
    "integer_literal_over_4300_digits": (
        TEXT.replace(FOV, '"fov_deg": 1' + "0" * 4400).encode(),
        "too many digits",
    ),
    "integer_beyond_float_in_fov": (
        TEXT.replace(FOV, '"fov_deg": 1' + "0" * 400).encode(),
        "camera.fov_deg: an integer of about 401 digits is beyond",
    ),
    "integer_beyond_float_in_colour": (mat(color=[0.5, 10**400, 0.5]), "materials[0].color[1]"),
    "integer_beyond_float_in_vertices": (vertex(10**400), "meshes[0].vertices[1][2]: an integer"),
    "height_1e308": (cam(height=1e308), "camera.height: 1e+308 is out of range (must be <= 65536)"),
    "width_1e9": (cam(width=10**9), "camera.width"),
    "fov_1e_300": (
        cam(fov_deg=1e-300),
        "camera.fov_deg: 1e-300 is out of range (must be >= 1e-06)",
    ),
    "shift_1e308": (cam(shift=[1e308, 0]), "camera.shift: 1e+308 is out of range"),
    "ks_1e308": (mat(ks=1e308), "materials[0].ks: 1e+308 is out of range (must be <= 1000)"),
    "kd_1e308": (mat(kd=1e308), "materials[0].kd"),
    "mirror_1e308": (mat(mirror=[1e308] * 3), "materials[0].mirror[0]"),
    "ior_1e_300": (mat(ior=1e-300), "materials[0].ior: 1e-300 is out of range (must be >= 0.001)"),
    "ior_1e308": (mat(ior=1e308), "materials[0].ior: 1e+308 is out of range (must be <= 1000)"),
    "intensity_1e308": (
        bad(lambda s: s["lights"][0].update(intensity=1e308)),
        "lights[0].intensity",
    ),
    "background_1e308": (bad(lambda s: s.update(background=[1e308] * 3)), "background[0]"),
    "vertex_as_string": (vertex("5"), 'meshes[0].vertices[1][2]: expected a number, got "5"'),
    "vertex_as_boolean": (vertex(True), "meshes[0].vertices[1][2]: expected a number, got true"),
    "newline_in_value": (bad(lambda s: s.update(shading="a\nb")), r'unknown model "a\nb"'),
    "escape_sequence_in_value": (
        bad(lambda s: s.update(format="\x1b[2J\x1b[31m")),
        r'got "\u001b[2J\u001b[31m"',
    ),
    "100000_character_value": (
        bad(lambda s: s["lights"][0].update(type="x" * 100_000)),
        'unknown light type "xxxx',
    ),
    "4000_digit_vertex_index": (
        bad(lambda s: s["meshes"][0]["faces"][0].__setitem__(0, 10**4000)),
        "meshes[0].faces[0]: vertex index 1000",
    ),
}


def assert_one_line(line: str) -> None:
    assert "\n" not in line.rstrip("\n") and "\r" not in line, repr(line)
    assert len(line.rstrip("\n")) <= LINE_LIMIT, len(line)
    assert line.rstrip("\n").isprintable(), repr(line)


@pytest.mark.parametrize("name", CASES)
def test_01_each_case_raises_scene_error_in_one_short_line(tmp_path, name):
    data, what = CASES[name]
    path = tmp_path / "bad.json"
    path.write_bytes(data)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    line = str(info.value)
    assert_one_line(line)
    assert line.startswith(f"{path}: "), line
    assert what in line, line


@pytest.mark.parametrize("name", CASES)
def test_02_each_case_through_the_cli_exits_2_with_one_line_and_writes_nothing(
    tmp_path, capsys, name
):
    path = tmp_path / "bad.json"
    path.write_bytes(CASES[name][0])
    out = tmp_path / "x.png"
    assert main(["render", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and CASES[name][1] in err, err
    assert_one_line(err)
    assert os.listdir(tmp_path) == ["bad.json"]


def run_cli(*args, timeout=60):
    p = subprocess.run(
        [sys.executable, "-m", "raytree_core", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    return p.returncode, p.stderr


@pytest.mark.parametrize(
    "name", ["non_utf8_byte", "utf16_file", "json_nested_1000_deep", "integer_beyond_float_in_fov"]
)
def test_03_python_m_raytree_core_exits_2_without_traceback(tmp_path, name):
    path = tmp_path / "bad.json"
    path.write_bytes(CASES[name][0])
    code, err = run_cli("render", str(path), "--out", str(tmp_path / "x.png"))
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert os.listdir(tmp_path) == ["bad.json"]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs on this system")
def test_04_a_fifo_is_refused_at_once_rather_than_read_forever(tmp_path):
    fifo = tmp_path / "scene.json"
    os.mkfifo(fifo)
    code, err = run_cli("render", str(fifo), "--out", str(tmp_path / "x.png"), timeout=30)
    assert code == 2 and "not a regular file" in err and err.count("\n") == 1, err


def test_05_devices_and_folders_are_refused(tmp_path):
    if os.path.exists("/dev/zero"):  # read whole, it would fill the memory
        with pytest.raises(SceneError, match="not a regular file"):
            load_scene("/dev/zero")
    with pytest.raises(SceneError, match="is a folder"):
        load_scene(tmp_path)


def test_06_files_over_the_size_limit_are_refused_and_the_limit_can_be_raised(
    tmp_path, monkeypatch
):
    path = tmp_path / "scene.json"
    path.write_text(TEXT)
    monkeypatch.setenv("RAYTREE_MAX_SCENE_BYTES", str(len(TEXT) - 1))
    with pytest.raises(SceneError, match="larger than .* RAYTREE_MAX_SCENE_BYTES"):
        load_scene(path)
    monkeypatch.setenv("RAYTREE_MAX_SCENE_BYTES", str(len(TEXT)))
    assert len(load_scene(path).polygons) == 1
    monkeypatch.setenv("RAYTREE_MAX_SCENE_BYTES", "1 GB")
    with pytest.raises(SceneError, match="not a number of bytes"):
        load_scene(path)
    monkeypatch.delenv("RAYTREE_MAX_SCENE_BYTES")
    from raytree_core.geometry.scene import scene_size_limit

    assert scene_size_limit() == 1 << 30


def test_07_a_utf8_byte_order_mark_is_skipped(tmp_path):
    path = tmp_path / "scene.json"
    path.write_bytes(b"\xef\xbb\xbf" + TEXT.encode())
    assert len(load_scene(path).polygons) == 1


# The edges of every documented range (docs/scene-format.md, "Ranges"), all at once: they load,
# and the render raises no floating-point warning (overflow, invalid, divide) in either model.
EDGES = [
    lambda s: s["camera"].update(fov_deg=1e-6, shift=[1e6, -1e6], width=65536 // 4096),
    lambda s: s["camera"].update(fov_deg=179.99999),
    lambda s: s["materials"][0].update(
        ka=1e3, kd=1e3, ks=1e3, color=[1e3] * 3, mirror=[1e3] * 3, glass=[1e3] * 3, ior=1e-3
    ),
    lambda s: s["materials"][0].update(ior=1e3, kt=1.0, albedo=[1e6] * 3, shininess=1e308),
    lambda s: (
        s.update(ambient=[1e50] * 3, background=[1e50] * 3, max_depth=8),
        s["lights"][0].update(intensity=1e50, color=[1e3] * 3, power_w=1e53),
    ),
]


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
@pytest.mark.parametrize("edge", range(len(EDGES)))
def test_08_values_at_the_edges_of_the_ranges_render_without_warnings(shading, edge):
    s = json.loads(TEXT)
    s["shading"] = shading
    EDGES[edge](s)
    with warnings.catch_warnings(), np.errstate(over="raise", invalid="raise", divide="raise"):
        warnings.simplefilter("error")
        result = render(load_scene(s), algorithm="A")
    assert result.image.shape == (s["camera"]["height"], s["camera"]["width"], 3)


def test_09_shown_quotes_escapes_and_shortens_any_value():
    assert shown("a\nb") == r'"a\nb"'
    assert shown("\x1b[31m") == r'"\u001b[31m"'
    assert shown("\u202e") == r'"\u202e"'  # a bidirectional override, invisible on a terminal
    assert len(shown("x" * 100_000)) == 40 and shown("x" * 100_000).endswith("...")
    assert shown(10**5000) == "an integer of about 5001 digits"  # str() would raise
    deep = []
    for _ in range(100_000):
        deep = [deep]
    assert shown(deep) == "[[[[...]]]]"
    assert shown([1.5, "x", None, True]) == '[1.5, "x", null, true]'
    error = SceneError("camera.eye", "bad\nvalue", "/tmp/" + "d/" * 500 + "scene.json")
    assert_one_line(str(error))
    assert str(error).startswith("...") and "scene.json: camera.eye: bad\\nvalue" in str(error)


# ---------------------------------------------------------------- killed writes


WRITER = """
import sys, time
from raytree_core.io import imageio
if sys.argv[2] == "named":
    imageio._write_unnamed = lambda path, folder, write: False
def write(fh):
    fh.write(b"x" * 100_000)
    fh.flush()
    print("writing", flush=True)
    time.sleep(60)
imageio._atomic_write(sys.argv[1], write)
"""


def start_writer(target, mode, terminate_raises=False):
    code = WRITER
    if terminate_raises:  # what a CLI does (not the library): SIGTERM as an exception
        code = (
            "import signal, sys\n"
            "def _stop(n, f): raise SystemExit(143)\n"
            "signal.signal(signal.SIGTERM, _stop)\n" + code
        )
    root = str(pathlib.Path(__file__).resolve().parents[2])  # this checkout's raytree_core
    env = dict(os.environ, PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.Popen(
        [sys.executable, "-c", code, str(target), mode], stdout=subprocess.PIPE, text=True, env=env
    )
    assert p.stdout.readline() == "writing\n"
    return p


needs_tmpfile = pytest.mark.skipif(
    not (hasattr(os, "O_TMPFILE") and os.path.isdir("/proc/self/fd")), reason="Linux only"
)


@needs_tmpfile
@pytest.mark.parametrize("existing", [False, True])
def test_10_sigkill_while_writing_leaves_no_temporary_file(tmp_path, existing):
    target = tmp_path / "x.png"
    if existing:
        target.write_bytes(b"old")
    p = start_writer(target, "unnamed")
    assert os.listdir(tmp_path) == (["x.png"] if existing else [])
    p.send_signal(signal.SIGKILL)
    p.wait(timeout=30)
    assert os.listdir(tmp_path) == (["x.png"] if existing else [])
    if existing:
        assert target.read_bytes() == b"old"


def test_11_without_o_tmpfile_sigterm_as_an_exception_removes_the_temporary_file(tmp_path):
    target = tmp_path / "x.png"
    p = start_writer(target, "named", terminate_raises=True)
    assert [n for n in os.listdir(tmp_path) if n.startswith(".raytree-")]
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=30) == 143
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("unnamed", [True, False])
def test_12_written_files_are_whole_and_get_the_permissions_open_gives(
    tmp_path, monkeypatch, unnamed
):
    if not unnamed:
        monkeypatch.setattr(imageio, "_write_unnamed", lambda path, folder, write: False)
    old = os.umask(0o027)
    try:
        imageio.write_bytes(tmp_path / "a.bin", b"first")
        imageio.write_bytes(tmp_path / "a.bin", b"second")  # replaces it
    finally:
        os.umask(old)
    assert (tmp_path / "a.bin").read_bytes() == b"second"
    assert os.stat(tmp_path / "a.bin").st_mode & 0o777 == 0o640
    assert os.listdir(tmp_path) == ["a.bin"]

    def fail(fh):
        fh.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        imageio._atomic_write(tmp_path / "b.bin", fail)
    assert os.listdir(tmp_path) == ["a.bin"]
