"""Brute force that tells the truth and work that picks what fits: the estimate said before a
long A or B render, A's and B's image coherence over the octree on request (A is then C, B is
D), comparisons over the octree on big scenes, and two workers that are the caller and one
process, with the single-process image."""

import io
import json
import multiprocessing as mp
import os
import runpy
import sys
from contextlib import redirect_stderr

import numpy as np
import pytest

from raytree_core import load_scene, render
from raytree_core.algorithms import limits, parallel
from raytree_core.algorithms.table import algorithm
from raytree_core.analysis.compare import compare_mesh_sizes
from raytree_core.analysis.scenes import scanned_scene
from raytree_core.io import cli

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def small_scan(polygons, width=24, height=18):
    return scanned_scene(polygons, width=width, height=height)


def sample(name, width, height):
    with open(os.path.join(ROOT, "blend_samples", name), encoding="utf-8") as fh:
        data = json.load(fh)
    data["camera"]["width"], data["camera"]["height"] = width, height
    return data


def same_render(a, b):
    np.testing.assert_array_equal(a.image, b.image)
    np.testing.assert_array_equal(a.polygon_ids, b.polygon_ids)
    assert a.stats["rays"] == b.stats["rays"]
    assert a.stats["culling"] == b.stats["culling"]


def test_01_a_over_the_octree_is_c_and_b_is_d():
    spec = small_scan(300)
    over = render(spec, "A", search="octree")
    assert over.stats["search"] == "octree"
    same_render(over, render(spec, "C"))
    same_render(render(spec, "B", mesh=3, search="octree"), render(spec, "D", mesh=3))
    # and the other way round: C by brute force is A
    back = render(spec, "C", search="brute force")
    assert back.stats["search"] == "brute force"
    same_render(back, render(spec, "A"))


def test_02_an_unknown_search_is_refused_naming_the_choices():
    with pytest.raises(ValueError, match="unknown search 'bvh'.*octree"):
        render(small_scan(50), "A", search="bvh")


def _cli(argv):
    err = io.StringIO()
    with redirect_stderr(err):
        status = cli.main(argv)
    return status, err.getvalue()


def _long_is_anything(monkeypatch):
    """Every brute-force render counts as long: the estimate runs on a scene small enough for
    a test (what it prints is the subject, not how long it takes)."""
    monkeypatch.setattr(limits, "LONG_PAIRS", 0)
    monkeypatch.setattr(limits, "LONG_SECONDS", 0.0)


def test_03_the_cli_says_the_estimate_and_the_octree_before_a_long_brute_force(
    tmp_path, monkeypatch
):
    path = tmp_path / "scan.json"
    spec = small_scan(400, 16, 12)
    path.write_text(json.dumps(spec))
    n = len(load_scene(spec).polygons)
    out = str(tmp_path / "a.npy")
    _long_is_anything(monkeypatch)
    status, err = _cli(["render", str(path), "-a", "A", "-o", out])
    assert status == 0
    line = next(x for x in err.splitlines() if "polygons: about" in x)
    assert line.startswith(f"raytree: A on {n:,} polygons: about ")
    assert "(an estimate)" in line and "C (octree) would take about" in line
    assert line.endswith("--algorithm C")
    # B's octree variant is D; the octree variants themselves need no warning
    _, err_b = _cli(["render", str(path), "-a", "B", "-o", out])
    assert "D (octree) would take about" in err_b and "--algorithm D" in err_b
    for argv in (["-a", "C"], ["-a", "A", "--search", "octree"], ["-a", "A", "-q"]):
        status, err = _cli(["render", str(path), *argv, "-o", out])
        assert status == 0 and "polygons: about" not in err, argv


def test_04_a_short_render_is_not_estimated():
    # the Cornell-box-sized scenes render in a second: no sample is timed, nothing is said
    scene = load_scene(sample("room.json", 320, 240))
    assert limits.estimate_time(scene, algorithm("A")) is None
    assert limits.estimate_time(load_scene(small_scan(3000)), algorithm("C")) is None


def test_05_the_estimate_reads_as_a_duration():
    assert limits.duration(14.6) == "15 s"
    assert limits.duration(240) == "4 min"
    assert limits.duration(7200) == "2 h"
    est = limits.TimeEstimate("A", 70_000, 1, 3 * 3600.0, 15.0, "C")
    assert est.line() == (
        "A on 70,000 polygons: about 3 h on 1 worker(s) (an estimate); "
        "C (octree) would take about 15 s: --algorithm C"
    )


def test_06_cli_search_option_is_honoured(tmp_path):
    path = tmp_path / "scan.json"
    spec = small_scan(200, 16, 12)
    path.write_text(json.dumps(spec))
    stats = tmp_path / "s.json"
    out = tmp_path / "a.npy"
    status, _ = _cli(
        [
            "render",
            str(path),
            "-a",
            "A",
            "--search",
            "octree",
            "-o",
            str(out),
            "--stats",
            str(stats),
        ]
    )
    assert status == 0
    assert json.loads(stats.read_text())["search"] == "octree"
    np.testing.assert_array_equal(np.load(out), render(spec, "C").image)
    with pytest.raises(SystemExit) as bad:
        with redirect_stderr(io.StringIO()):
            cli.main(["render", str(path), "--search", "bvh", "-o", str(out)])
    assert bad.value.code == 2


def test_07_comparisons_pick_the_octree_on_a_big_scene_and_say_so(tmp_path):
    big = load_scene(small_scan(limits.COMPARE_OCTREE_POLYGONS + 200, 16, 12))
    small = load_scene(sample("room.json", 16, 12))
    assert limits.comparison_search(big) == "octree"
    assert limits.comparison_search(small) is None
    assert "over the octree" in limits.comparison_note(big, "octree")
    assert "brute force" in limits.comparison_note(small, None)
    results = compare_mesh_sizes(big, sizes=[2], adaptive=False, search="octree")
    assert results["search"] == "octree"
    assert all(r["algorithm"] in ("A", "B") for r in results["records"])


def test_08_the_mesh_size_script_uses_c_and_d_on_a_big_scene(tmp_path, monkeypatch):
    path = tmp_path / "big.json"
    path.write_text(json.dumps(small_scan(limits.COMPARE_OCTREE_POLYGONS + 200, 16, 12)))
    out = tmp_path / "report"
    script = os.path.join(ROOT, "scripts", "compare_mesh_sizes.py")
    argv = [script, str(path), "--sizes", "2", "--no-adaptive", "--out", str(out)]
    monkeypatch.setattr(sys, "argv", argv)
    err = io.StringIO()
    with redirect_stderr(err), pytest.raises(SystemExit) as done:
        with redirect_stdout_to_null():
            runpy.run_path(script, run_name="__main__")
    assert done.value.code == 0
    assert "A and B over the octree (that is C and D)" in err.getvalue()
    results = json.loads((out / "results.json").read_text())
    assert results["search"] == "octree"
    assert "Over the octree: A is C, B is D." in (out / "report.md").read_text()


def redirect_stdout_to_null():
    from contextlib import redirect_stdout

    return redirect_stdout(io.StringIO())


def test_09_tiles_cover_the_roots_once_and_shrink_towards_the_end():
    for n, size, workers in [(10_000, 700, 2), (100, 700, 2), (4096, 1024, 3), (1, 1, 2)]:
        tiles = parallel._cut(n, size, workers)
        assert tiles[0][0] == 0 and tiles[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(tiles, tiles[1:], strict=False))
        assert all(e > s for s, e in tiles)
        assert max(e - s for s, e in tiles) <= size
    tiles = parallel._cut(10_000, 700, 2)
    assert tiles[-1][1] - tiles[-1][0] < 700 // 2  # the last tiles are small ones
    # Guided: a tile is never more than a (GUIDED x workers)-th of what is left (rounded up),
    # unless it is the smallest tile, so the tiles shrink towards the end, never grow.
    sizes = [e - s for s, e in tiles]
    assert sizes == sorted(sizes, reverse=True)
    small = 700 // parallel.TAIL_SPLIT
    for s, e in tiles:
        assert e - s <= max(small, -(-(10_000 - s) // (parallel.GUIDED * 2)))


def test_10_two_workers_are_the_caller_and_one_process_with_the_same_pixels(monkeypatch):
    # A start threshold just above zero: the process starts at the first task, and the
    # caller goes on taking tiles beside it.
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 1e-9)
    monkeypatch.setattr(parallel, "MIN_TILE", 16)
    spec = sample("room_mirror.json", 64, 48)
    for name, mesh in [("A", 4), ("B-adaptive", 8), ("D", 4)]:
        one = render(spec, name, mesh=mesh, octree_min_polygons=0)
        two = render(spec, name, mesh=mesh, workers=2, octree_min_polygons=0)
        assert two.stats["workers"] == 2 and two.stats["worker_processes"] == 1
        same_render(two, one)
        assert two.stats.get("cells") == one.stats.get("cells")
    assert mp.active_children() == []


def test_11_below_the_octree_threshold_no_octree_is_offered(monkeypatch):
    # C and D use the brute force under 64 polygons themselves: they are no way out there
    _long_is_anything(monkeypatch)
    est = limits.estimate_time(load_scene(sample("room.json", 32, 24)), algorithm("A"))
    assert est is not None and est.octree is None
    assert "octree" not in est.line() and est.line().startswith("A on ")


def test_12_a_render_refused_for_its_memory_says_only_that(tmp_path, monkeypatch):
    spec = small_scan(300, 16, 12)
    spec["camera"]["width"] = spec["camera"]["height"] = 20000
    path = tmp_path / "huge.json"
    path.write_text(json.dumps(spec))
    _long_is_anything(monkeypatch)
    status, err = _cli(["render", str(path), "--memory-limit", "1G", "-o", str(tmp_path / "a.png")])
    assert status == 2 and err.count("\n") == 1 and "over the limit" in err


def test_13_b_adaptive_is_offered_its_own_coherence_over_the_octree():
    est = limits.TimeEstimate("B-adaptive", 70_000, 1, 7200.0, 20.0, "B-adaptive over the octree")
    assert est.line().endswith(
        "; B-adaptive over the octree would take about 20 s: --search octree"
    )
    assert limits.TimeEstimate("B", 70_000, 1, 7200.0, 20.0, "D").advice() == "--algorithm D"
    spec = algorithm("B-adaptive")
    assert limits.estimate_time(load_scene(small_scan(50)), spec) is None  # short: nothing
