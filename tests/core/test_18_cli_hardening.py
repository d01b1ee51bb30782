"""The command line and the render's limits under hostile use: outputs that would replace the
scene or each other, writes that fail after the render, signals during the render and the write,
images too large for the memory, too many workers, many lights, a tiny min_distance. Each case
is one a hardening review found (docs/reliability.md); exit codes and stderr are checked
through ``python -m raytree_core`` in a fresh process."""

from __future__ import annotations

import errno
import json
import os
import pathlib
import signal
import subprocess
import sys
import time
import tracemalloc
import warnings

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core import ResourceError, SceneError, load_scene, render
from raytree_core.algorithms import limits, stats
from raytree_core.errors import LINE_LIMIT, RenderCancelled
from raytree_core.io import cli, imageio

ROOT = pathlib.Path(__file__).resolve().parents[2]  # this checkout
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
GOOD = scene(
    [quad("floor", [(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)])],
    [material(ks=0.5)],
    [point_light((2, -2, 5))],
    width=16,
    height=12,
)


def run(*args, env=None, **kw):
    p = subprocess.run(
        [sys.executable, "-m", "raytree_core", *map(str, args)],
        capture_output=True,
        text=True,
        env=env or ENV,
        timeout=120,
        **kw,
    )
    return p.returncode, p.stderr


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and lines[0].isprintable() and len(lines[0]) <= LINE_LIMIT
    return lines[0]


def write_scene(folder, data=GOOD, name="scene.json"):
    path = pathlib.Path(folder) / name
    path.write_text(json.dumps(data))
    return path


# ---------------------------------------------------------------- outputs that collide


def _collisions(tmp):
    """name -> (arguments after the scene, what the line says): each output would replace the
    scene or another output."""
    (tmp / "sub").mkdir()
    os.symlink("scene.json", tmp / "link.npy")
    os.link(tmp / "scene.json", tmp / "hard.npy")
    return {
        "stats_onto_the_scene": (["--out", tmp / "a.png", "--stats", tmp / "scene.json"], "scene"),
        "stats_onto_the_scene_as_dot_slash": (
            ["--out", tmp / "a.png", "--stats", "./scene.json"],
            "scene",
        ),
        "out_onto_the_scene_by_a_symlink": (["--out", tmp / "link.npy"], "scene"),
        "out_onto_the_scene_by_a_hard_link": (["--out", tmp / "hard.npy"], "scene"),
        "stats_equal_to_out": (["--out", tmp / "a.png", "--stats", tmp / "a.png"], "same file"),
        "aov_equal_to_out": (
            ["--out", tmp / "a.npy", "--aov-polygon", tmp / "sub" / ".." / "a.npy"],
            "same file",
        ),
        "aov_equal_to_stats": (
            ["--out", tmp / "a.png", "--stats", tmp / "b.npy", "--aov-polygon", tmp / "b.npy"],
            "same file",
        ),
    }


COLLISIONS = [
    "stats_onto_the_scene",
    "stats_onto_the_scene_as_dot_slash",
    "out_onto_the_scene_by_a_symlink",
    "out_onto_the_scene_by_a_hard_link",
    "stats_equal_to_out",
    "aov_equal_to_out",
    "aov_equal_to_stats",
]


@pytest.mark.parametrize("name", COLLISIONS)
def test_01_an_output_onto_the_scene_or_another_output_is_refused_before_rendering(tmp_path, name):
    path = write_scene(tmp_path)
    before = path.read_bytes()
    args, what = _collisions(tmp_path)[name]
    code, err = run("render", path, *args, cwd=tmp_path)
    assert code == 2 and what in one_line(err)
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["hard.npy", "link.npy", "scene.json", "sub"]


def test_02_a_scene_named_like_an_image_is_not_overwritten_by_out(tmp_path):
    path = write_scene(tmp_path, name="scene.png")
    code, err = run("render", path, "--out", tmp_path / "scene.png")
    assert code == 2 and "scene file itself" in one_line(err)
    assert json.loads(path.read_text()) == GOOD


@pytest.mark.parametrize("option", ["--out", "--stats"])
def test_03_an_output_that_is_a_folder_or_a_device_is_refused_before_rendering(tmp_path, option):
    path = write_scene(tmp_path)
    (tmp_path / "d.npy").mkdir()
    args = ["--out", tmp_path / "a.png", option, tmp_path / "d.npy"]
    code, err = run("render", path, *args[2 if option == "--out" else 0 :])
    assert code == 2 and "is a folder" in one_line(err)
    code, err = run("render", path, "--out", tmp_path / "a.png", "--stats", os.devnull)
    assert code == 2 and "not a regular file" in one_line(err)
    assert sorted(os.listdir(tmp_path)) == ["d.npy", "scene.json"]


# ---------------------------------------------------------------- writes that fail after the render


def _main(capsys, argv):
    code = cli.main([str(a) for a in argv])
    return code, capsys.readouterr().err


def test_04_a_rename_refused_after_the_render_is_one_line_and_keeps_the_old_file(
    tmp_path, monkeypatch, capsys
):
    """As in a sticky folder (/tmp) where the old file belongs to another user: the rename
    over it is refused with EPERM."""
    path = write_scene(tmp_path)
    out = tmp_path / "a.png"
    out.write_bytes(b"old image")

    def refuse(*args, **kw):
        raise PermissionError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(imageio.os, "replace", refuse)
    code, err = _main(capsys, ["render", path, "--out", out, "-q"])
    assert code == 2 and "Operation not permitted" in one_line(err) and "--out" in err
    assert out.read_bytes() == b"old image"
    assert sorted(os.listdir(tmp_path)) == ["a.png", "scene.json"]


@pytest.mark.parametrize("unnamed", [True, False])
def test_05_a_full_disk_while_writing_stats_keeps_the_image_and_the_old_stats(
    tmp_path, monkeypatch, capsys, unnamed
):
    path = write_scene(tmp_path)
    (tmp_path / "s.json").write_text("old stats")
    if not unnamed:
        monkeypatch.setattr(imageio, "_write_unnamed", lambda path, folder, write: False)
    real = imageio._atomic_write

    def full(target, write):
        if not str(target).endswith(".json"):
            return real(target, write)

        def half(fh):
            fh.write(b'{"half": ')
            raise OSError(errno.ENOSPC, "No space left on device")

        return real(target, half)

    monkeypatch.setattr(imageio, "_atomic_write", full)
    argv = ["render", path, "--out", tmp_path / "a.npy", "--stats", tmp_path / "s.json", "-q"]
    code, err = _main(capsys, argv)
    assert code == 2 and "No space left on device" in one_line(err) and "--stats" in err
    assert (tmp_path / "s.json").read_text() == "old stats"
    assert np.load(tmp_path / "a.npy").shape == (12, 16, 3)
    assert sorted(os.listdir(tmp_path)) == ["a.npy", "s.json", "scene.json"]


# ---------------------------------------------------------------- signals


def _slow_scene(tmp_path):
    """A render that lasts far longer than the first progress line on any machine: room.json
    at 480x360 (several chunks of ray trees) with its lights repeated to 300, so that every hit
    casts a hundred times the shadow rays (the test stops it at its first progress line)."""
    data = json.loads((ROOT / "blend_samples" / "room.json").read_text())
    data["camera"].update(width=480, height=360)
    data["lights"] = (data["lights"] * 300)[:300]
    return write_scene(tmp_path, data)


def _wait_for(p, text, timeout=60):
    """Reads p's stderr until a line holds ``text``; returns what was read."""
    seen, end = "", time.monotonic() + timeout
    while time.monotonic() < end:
        line = p.stderr.readline()
        if not line:
            break
        seen += line
        if text in line:
            return seen
    p.kill()
    raise AssertionError(f"no {text!r} within {timeout} s: {seen}")


def _stop(p, sig, seen):
    p.send_signal(sig)
    try:
        rest = p.communicate(timeout=60)[1]
    except subprocess.TimeoutExpired:
        p.kill()
        raise
    return p.returncode, seen + rest


SIGNALS = [(signal.SIGINT, 130), (signal.SIGTERM, 143)]


@pytest.mark.parametrize("sig, status", SIGNALS)
@pytest.mark.parametrize("workers", [1, 2])
def test_06_a_signal_during_the_render_exits_with_interrupted_and_writes_nothing(
    tmp_path, sig, status, workers
):
    path = _slow_scene(tmp_path)
    args = ["render", path, "--out", tmp_path / "a.png", "-j", workers]
    p = subprocess.Popen(
        [sys.executable, "-m", "raytree_core", *map(str, args)],
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )
    code, err = _stop(p, sig, _wait_for(p, "% "))  # a progress line: mid-render
    assert code == status, err
    assert err.strip().splitlines()[-1] == "raytree: interrupted"
    assert "Traceback" not in err
    assert os.listdir(tmp_path) == ["scene.json"]


# The CLI's main in a process whose writer stops in the middle of writing the image, as a
# large PNG takes a while; "named" is the fallback path without O_TMPFILE (a hidden temp file).
SLOW_WRITE = """
import sys, time
from raytree_core.io import cli, imageio
real = imageio._atomic_write
if sys.argv[1] == "named":
    imageio._write_unnamed = lambda path, folder, write: False
def slow(path, write):
    def stalled(fh):
        fh.write(b"x" * 100_000)
        fh.flush()
        print("writing", file=sys.stderr, flush=True)
        time.sleep(60)
    real(path, stalled)
imageio._atomic_write = slow
sys.exit(cli.main(sys.argv[2:]))
"""


@pytest.mark.parametrize("sig, status", SIGNALS)
@pytest.mark.parametrize("mode", ["unnamed", "named"])
def test_07_a_signal_during_the_write_leaves_neither_output_nor_temporary_file(
    tmp_path, sig, status, mode
):
    path = write_scene(tmp_path)
    out = tmp_path / "a.png"
    out.write_bytes(b"old image")
    argv = [mode, "render", str(path), "--out", str(out), "-q"]
    p = subprocess.Popen(
        [sys.executable, "-c", SLOW_WRITE, *argv], stderr=subprocess.PIPE, text=True, env=ENV
    )
    seen = _wait_for(p, "writing")
    if mode == "named":
        assert [n for n in os.listdir(tmp_path) if n.startswith(".raytree-")]
    code, err = _stop(p, sig, seen)
    assert code == status, err
    assert err.strip().splitlines()[-1] == "raytree: interrupted" and "Traceback" not in err
    assert sorted(os.listdir(tmp_path)) == ["a.png", "scene.json"]
    assert out.read_bytes() == b"old image"


def test_08_main_restores_the_sigterm_handler_it_replaced(tmp_path, capsys):
    def mine(signum, frame):
        pass

    old = signal.signal(signal.SIGTERM, mine)
    try:
        cli.main(["render", str(write_scene(tmp_path)), "--out", str(tmp_path / "a.png"), "-q"])
        assert signal.getsignal(signal.SIGTERM) is mine
    finally:
        signal.signal(signal.SIGTERM, old)


# ---------------------------------------------------------------- memory


def _sized(width, height, path=ROOT / "blend_samples" / "room.json"):
    data = json.loads(pathlib.Path(path).read_text())
    data["camera"].update(width=width, height=height)
    return data


@pytest.mark.parametrize("side", [65536, 30000])
def test_09_an_image_too_large_for_the_memory_is_refused_in_one_line_at_once(tmp_path, side):
    """65536 is the loader's largest side; 30000 x 30000 grew past 12 GB with no progress."""
    path = write_scene(tmp_path, _sized(side, side))
    env = dict(ENV, RAYTREE_MEMORY_LIMIT="16G")  # the same answer on any machine
    code, err = run("render", path, "--out", tmp_path / "a.png", env=env)
    line = one_line(err)
    assert code == 2 and f"{side} x {side}" in line and "GiB" in line
    assert "over the limit of 16.0 GiB" in line and "RAYTREE_MEMORY_LIMIT" in line
    assert os.listdir(tmp_path) == ["scene.json"]
    # On this machine's own limit too, and before anything large is allocated.
    tracemalloc.start()
    try:
        with pytest.raises(ResourceError, match="over the limit"):
            render(load_scene(_sized(side, side)))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50 << 20


def test_10_the_estimate_is_above_what_renders_take_and_lets_full_hd_through():
    for name, algorithm, mesh in [("room", "B-adaptive", 8), ("ngons_subsurf", "C", 1)]:
        sc = load_scene(_sized(160, 120, ROOT / "blend_samples" / f"{name}.json"))
        tracemalloc.start()
        try:
            render(sc, algorithm=algorithm, mesh=mesh, octree_min_polygons=1)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < limits.estimate_memory(sc, 1, octree=algorithm == "C")
    for path in sorted((ROOT / "blend_samples").glob("*.json")):
        sc = load_scene(_sized(1920, 1080, path))
        # 1920x1080 with the octree: under a GiB, so any machine that can run Blender takes it.
        assert limits.check_memory(sc, workers=1, octree=True, limit=1 << 30) < 1 << 30
        assert limits.check_memory(sc, workers=2, octree=True, limit=2 << 30) < 2 << 30


def test_11_the_memory_limit_is_set_by_the_option_or_the_variable(tmp_path):
    path = write_scene(tmp_path)
    out = tmp_path / "a.png"
    code, err = run("render", path, "--out", out, "--memory-limit", "1M")
    assert code == 2 and "over the limit of 1 MiB (the limit given)" in one_line(err)
    code, err = run("render", path, "--out", out, env=dict(ENV, RAYTREE_MEMORY_LIMIT="2M"))
    assert code == 2 and "over the limit of 2 MiB (RAYTREE_MEMORY_LIMIT)" in one_line(err)
    code, err = run("render", path, "--out", out, env=dict(ENV, RAYTREE_MEMORY_LIMIT="lots"))
    assert code == 2 and "RAYTREE_MEMORY_LIMIT" in one_line(err) and "not a size" in err
    code, err = run("render", path, "--out", out, "--memory-limit", "-5")
    assert code == 2 and "--memory-limit" in one_line(err)
    assert not out.exists()
    env = dict(ENV, RAYTREE_MEMORY_LIMIT="1M")
    code, err = run("render", path, "--out", out, "-q", "--memory-limit", "none", env=env)
    assert code == 0 and err == "" and out.exists()
    assert limits.parse_size("1.5G") == 3 << 29 and limits.parse_size("512mib") == 512 << 20
    assert limits.parse_size("off") is None


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS as on Linux")
def test_12_memory_that_runs_out_all_the_same_is_exit_1_saying_what_to_try(tmp_path):
    import resource

    path = write_scene(tmp_path, _sized(12000, 12000))

    def small_address_space():
        resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))

    env = dict(ENV, RAYTREE_MEMORY_LIMIT="none", OPENBLAS_NUM_THREADS="1")
    code, err = run("render", path, "--out", tmp_path / "a.png", env=env,
                    preexec_fn=small_address_space)  # fmt: skip
    line = one_line(err)
    assert code == 1 and "out of memory" in line and "smaller image" in line
    assert os.listdir(tmp_path) == ["scene.json"]


# ---------------------------------------------------------------- workers


@pytest.mark.parametrize("workers", [0, 1000])
def test_13_workers_beyond_the_one_rule_are_refused_in_one_line(tmp_path, workers):
    code, err = run("render", write_scene(tmp_path), "--out", tmp_path / "a.png", "-j", workers)
    line = one_line(err)
    assert code == 2 and f"from 1 to {limits.MAX_WORKERS}" in line and str(workers) in line
    with pytest.raises(ValueError, match=f"from 1 to {limits.MAX_WORKERS}"):
        render(load_scene(GOOD), workers=workers)


# ---------------------------------------------------------------- many lights


def _many_lights(shading, n=40):
    s = json.loads(json.dumps(GOOD))
    s["lights"] = [point_light((0.1 * i, -2, 5), intensity=0.02) for i in range(n)]
    s["shading"] = shading
    return load_scene(s)


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
def test_14_a_long_loop_over_lights_reports_progress_and_hears_a_cancel(monkeypatch, shading):
    sc = _many_lights(shading)
    monkeypatch.setattr(stats, "HEARTBEAT_SECONDS", 0.0)  # every tick reports
    seen = []
    render(sc, progress=lambda f, phase: seen.append(phase))
    assert any(p.endswith("light 39 of 40") for p in seen), seen[-5:]
    polls = []
    with pytest.raises(RenderCancelled):
        render(sc, cancel=lambda: polls.append(1) or len(polls) > 10)
    assert len(polls) == 11  # heard in the first chunk's loop over its 40 lights


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
def test_15_progress_and_cancel_leave_the_image_as_it_was(shading):
    sc = _many_lights(shading, 5)
    quiet = render(sc).image
    assert np.array_equal(render(sc, progress=lambda f, p: None, cancel=lambda: False).image, quiet)


# ---------------------------------------------------------------- values that overflow inside


def _parallel_mirrors(shading, min_distance):
    """Two mirrors 1e-3 apart, the camera between them: trees 64 deep with D ~ 1e-3, at the
    edges of every range (gains 1e3, radiance 1e50)."""
    g = 1e-3
    s = scene(
        [
            quad("floor", [(-5, -1, 0), (5, -1, 0), (5, 50, 0), (-5, 50, 0)]),
            quad("ceiling", [(-5, -1, g), (-5, 50, g), (5, 50, g), (5, -1, g)]),
        ],
        [material(ks=1e3, kd=1e3, ka=1e3, color=(1e3,) * 3)],
        [point_light((0, 2, g / 2), intensity=1e50, color=(1e3,) * 3)],
        eye=(0, 0, g / 2),
        look_at=(0, 1, g / 2),
        fov=60,
        width=24,
        height=16,
        depth=64,
        ambient=(1e50,) * 3,
        min_distance=min_distance,
    )
    s["materials"][0].update(mirror=[1e3] * 3)
    s["shading"] = shading
    return s


@pytest.mark.parametrize("shading", ["paper", "calibrated"])
@pytest.mark.parametrize("algorithm", ["A", "B-adaptive", "D"])
def test_16_a_tiny_min_distance_and_deep_touching_mirrors_render_without_warnings(
    shading, algorithm
):
    sc = load_scene(_parallel_mirrors(shading, 1e-300))
    # Every floating-point error raised but underflow: a colour too dim for float64 is 0,
    # which is what it is (and numpy never warns about it by default).
    with warnings.catch_warnings(), np.errstate(all="raise", under="ignore"):
        warnings.simplefilter("error")
        result = render(sc, algorithm=algorithm, mesh=4)
    assert result.stats["rays"]["reflected"] > 20 * result.stats["rays"]["primary"]
    if shading == "paper":  # 1e3 / 1e-3 per level for 64 levels: beyond float32, counted
        assert result.stats["non_finite_pixels"] > 0
    assert not np.isnan(result.image).any()


def test_17_min_distance_below_its_range_is_refused():
    with pytest.raises(SceneError, match="min_distance"):
        load_scene(_parallel_mirrors("paper", 1e-301))
    with pytest.raises(SceneError, match="min_distance"):
        load_scene(_parallel_mirrors("paper", 0))


# ---------------------------------------------------------------- messages


def test_18_paths_in_messages_are_quoted_escaped_and_short(tmp_path):
    path = write_scene(tmp_path)
    code, err = run("render", path, "--out", tmp_path / "x\x1b[2J\ny.tiff")
    line = one_line(err)
    assert code == 2 and "x\\x1b[2J\\ny.tiff" in line and "unknown extension" in line
    code, err = run("render", path, "--out", tmp_path / ("y" * 300 + ".tiff"))
    assert code == 2 and one_line(err).startswith("raytree: error: ...yyy")
    code, err = run("render", path, "--out", tmp_path / "no\nsuch" / "x.png")
    assert code == 2 and "does not exist" in one_line(err)
