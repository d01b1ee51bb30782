"""The benchmark's pure parts on hand-made inputs: the verdict of each target, the growth of
time per ray, the mask of pixels away from silhouettes and shadow edges, the count of darker
pixels, the Markdown, the choice of sections, and the held-out scenes. Nothing here times
anything: speed is the benchmark's to measure."""

import json
import os
import subprocess
import sys

import pytest

from raytree_core import load_scene
from raytree_core.analysis import benchmark
from raytree_core.analysis import benchmark_report as rep

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_01_a_verdict_line_says_target_value_and_met_or_not():
    assert rep.verdict_line(rep.verdict("speed >= 2x", "2.5x", True)) == "speed >= 2x: 2.5x (met)"
    assert rep.verdict_line(rep.verdict("t < 1 s", "3 s", False)) == "t < 1 s: 3 s (not met)"
    line = rep.verdict_line(rep.verdict("dask", "not run", None, "quick run"))
    assert line == "dask: not run (not measured; quick run)"


def test_02_comparisons_keep_the_limit_on_the_right_side_and_none_is_unmeasured():
    assert rep.at_most(4.0, 4.0) is True and rep.at_most(4.01, 4.0) is False
    assert rep.below(15.0, 15.0) is False and rep.below(14.9, 15.0) is True
    assert rep.at_least(1.7, 1.7) is True and rep.at_least(1.69, 1.7) is False
    assert rep.at_most(None, 1) is None and rep.below(None, 1) is None


def test_03_growth_is_the_big_scene_time_per_ray_over_the_small_one():
    assert rep.growth(2.0, 8.0) == 4.0
    assert rep.growth(3.0, 1.0) == 0.33
    assert rep.growth(None, 8.0) is None and rep.growth(2.0, None) is None
    assert rep.growth(0.0, 8.0) is None


def test_04_best_is_the_least_disturbed_run_and_ignores_failures():
    runs = [{"cpu_seconds": 3.0}, {"error": "killed"}, {"cpu_seconds": 2.5, "k": 1}]
    assert rep.best(runs) == {"cpu_seconds": 2.5, "k": 1}
    assert rep.best([{"error": "x"}]) is None
    assert rep.best([{"seconds": 9.0}, {"seconds": 4.0}], "seconds") == {"seconds": 4.0}


# ---------------------------------------------------------------- the speckle measure


def dense_row(scene, polygons, us, cpu=1.0, peak=100.0, python="py", numpy="1.26.4", alg="C"):
    return {
        "scene": scene,
        "polygons": polygons,
        "us_per_ray": us,
        "cpu_seconds": cpu,
        "seconds": cpu * 2,
        "peak_rss_mb": peak,
        "python": python,
        "numpy": numpy,
        "algorithm": alg,
        "image": "640x480",
        "rays": 1000,
    }


def test_10_dense_targets_judge_growth_time_memory_and_numpy():
    res = {
        "python": "py",
        "dense": [
            dense_row("cornell", 18, 2.0),
            dense_row("scan 70000", 69313, 7.0, cpu=16.0, peak=500.0),
            dense_row("scan 1000000", 1002253, 20.0, cpu=40.0, peak=2100.0),
            dense_row("scan 1000000", 1002253, 20.0, cpu=42.0, python="np2", numpy="2.1"),
            dense_row("cornell", 18, 50.0, alg="A"),  # A's rows do not enter C's targets
        ],
    }
    growth, seconds, mem70, mem1m, np2 = rep.dense_targets(res)
    assert growth["met"] is True and growth["measured"].startswith("3.5x")
    assert seconds["met"] is False and "16.0 processor s" in seconds["measured"]
    assert mem70["met"] is True and mem1m["met"] is False
    assert np2["met"] is True and "1.05x on scan 1000000" in np2["measured"]
    res["dense"][3]["cpu_seconds"] = 45.0
    assert rep.dense_targets(res)[-1]["met"] is False
    assert rep.dense_targets({"python": "py", "dense": []})[0]["met"] is None


def test_11_worker_targets_need_the_speed_and_the_same_pixels():
    w = {"one_worker_seconds": 10.0, "two_workers_seconds": 5.5, "speedup": 1.82}
    res = {"workers": dict(w, scene="s", same_pixels=True)}
    local, f12, dask = rep.worker_targets(res)
    assert local["met"] is True and f12["met"] is None and dask["met"] is None
    res["workers"]["same_pixels"] = False
    assert rep.worker_targets(res)[0]["met"] is False
    res["dask"] = {"dask_seconds": 6.0, "local_seconds": 5.0, "ratio": 1.2, "same_pixels": True}
    assert rep.worker_targets(res)[2]["met"] is True
    res["dask"]["ratio"] = 1.21
    assert rep.worker_targets(res)[2]["met"] is False
    res["blender"] = {"error": "no bpy"}
    assert rep.worker_targets(res)[1]["met"] is False


def coherence_row(scene, a, b4, b2, bad8, err3, err8):
    seconds = {"A": a, "B2": b2, "B3": 1.0, "B4": b4, "Bad8": bad8}
    errors = {"B3": err3, "Bad8": err8}
    return {"scene": scene, "polygons": 5, "image": "8x6", "seconds": seconds, "max_error": errors}


def test_12_coherence_targets_must_hold_on_every_scene_and_name_the_failures():
    rows = [coherence_row("one", 7.0, 2.0, 3.0, 1.0, 0.3, 0.1)]
    res = {"coherence": rows}
    speed, error, faster = rep.coherence_targets(res)
    assert speed["met"] and error["met"] and faster["met"], (speed, error, faster)
    rows.append(coherence_row("two", 6.0, 2.0, 1.0, 1.5, 0.1, 0.2))
    speed, error, faster = rep.coherence_targets(res)
    assert not speed["met"] and "two" in speed["note"] and "one" not in speed["note"]
    assert not error["met"] and not faster["met"]
    assert "two 3.00x" in speed["measured"]


def test_13_speckle_targets_count_primary_rays_and_dark_pixels():
    s = {"c_primary": 300, "d_primary": 100, "darker_steady": 0, "darker_all": 7}
    s.update(steady_pixels=1000, image="640x480")
    rays, dark = rep.speckle_targets({"speckle": s})
    assert rays["met"] is True and dark["met"] is True
    s.update(d_primary=101, darker_steady=1)
    rays, dark = rep.speckle_targets({"speckle": s})
    assert rays["met"] is False and dark["met"] is False


def test_14_all_targets_follow_the_sections_run_and_mark_a_quick_run():
    res = {"sections": ["speckle"], "quick": True, "speckle": {"error": "boom"}}
    out = rep.all_targets(res)
    assert len(out) == 2 and all(v["met"] is False for v in out)
    assert all("quick run" in v["note"] for v in out)
    assert rep.all_targets({"sections": ["memory"], "quick": False}) == []


# ---------------------------------------------------------------- Markdown, sections, the script


def test_15_table_and_markdown():
    assert rep.table(["a", "b"], [[1, "x"]]) == ["| a | b |", "|---|---|", "| 1 | x |"]
    res = {
        "quick": False,
        "machine": "m",
        "load_at_start": [0.1],
        "sections": ["speckle"],
        "speckle": {
            "image": "640x480",
            "c_primary": 3,
            "d_primary": 1,
            "c_rays": 9,
            "d_rays": 4,
            "darker_all": 2,
            "darker_steady": 0,
            "steady_pixels": 5,
        },
    }
    res["targets"] = rep.all_targets(res)
    md = rep.markdown(res)
    assert "## Targets" in md and "## B over the octree" in md
    assert (
        "- D n=4 primary rays on the 70k scan at 640x480 <= 1/3 of C's: 1 / 3 = 0.333 (met)" in md
    )
    assert "## Dense meshes" not in md and "## Worker processes" not in md


def test_16_sections_default_leaves_the_optional_ones_out_and_refuses_unknown_names():
    default = benchmark.sections()
    assert "blender" not in default and "dask" not in default and "dense" in default
    assert benchmark.sections(["workers", "dense"], ["dask"]) == ("dense", "workers", "dask")
    with pytest.raises(ValueError, match="unknown section bogus"):
        benchmark.sections(["bogus"])


def test_17_the_script_refuses_an_unknown_section_in_one_line(tmp_path):
    out = subprocess.run(
        [sys.executable, os.path.join(REPO, "scripts", "benchmark.py"), "--only", "bogus"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and "unknown section bogus" in out.stderr
    assert not list(tmp_path.iterdir()), "nothing written"


def test_18_held_out_scenes_are_reproducible_and_not_the_bundled_ones():
    samples = os.path.join(REPO, "blend_samples")
    first = benchmark.held_out_scenes(16, 12, samples)
    again = benchmark.held_out_scenes(16, 12, samples)
    assert [n for n, _ in first][-1] == "room.json" and len(first) >= 5
    bundled = set()
    for name in os.listdir(samples):
        if name.endswith(".json"):
            with open(os.path.join(samples, name), encoding="utf-8") as fh:
                bundled.add(json.dumps(json.load(fh)["meshes"], sort_keys=True))
    for (name, data), (_, same) in zip(first[:-1], again[:-1], strict=True):
        assert json.dumps(data) == json.dumps(same), name
        assert json.dumps(data["meshes"], sort_keys=True) not in bundled, name
        scene = load_scene(data)
        assert scene.camera.width == 16 and len(scene.lights) == 2, name


def every_section():
    """A hand-made result of every section, one row each, as benchmark.run shapes them."""
    row = {"seconds": 1.0, "rays": 10, "image": "8x6", "polygons": 5, "search": "octree"}
    row["rays_per_second"] = 10.0
    scenes = [dict(row, scene="s", algorithm=a) for a in "ABCD"]
    loop = {"pairs": 10, "seconds": 0.1, "pairs_per_second": 100.0, "multiply_adds_per_test": 2}
    workers = {"scene": "w", "one_worker_seconds": 2.0, "two_workers_seconds": 1.0}
    workers.update(speedup=2.0, same_pixels=True, worker_processes=2)
    speckle = {"image": "8x6", "c_primary": 3, "d_primary": 1, "c_rays": 9, "d_rays": 4}
    speckle.update(darker_all=0, darker_steady=0, steady_pixels=5)
    return {
        "quick": False,
        "machine": "m",
        "load_at_start": [0.0],
        "python": "py",
        "min_polygons": 64,
        "memory": {
            "polygons": 1000,
            "image": "8x6",
            "peak_rss_mb": 90.0,
            "seconds": 1.0,
            "rays": 9,
        },
        "inner": {
            "brute_force": loop,
            "octree": loop,
            "roofline": {"elements": 10, "seconds": 0.1, "per_second": 1e3},
        },
        "threshold": [
            {"polygons": 17, "image": "8x6", "brute_seconds": 0.1, "octree_seconds": 0.2}
        ],
        "scaling": [dict(row, with_octree=w, us_per_ray=1.0) for w in (True, False)],
        "scaling_growth": {"octree": 2.0, "brute_force": 90.0},
        "scenes": scenes,
        "dense": [dense_row("cornell", 18, 2.0), {"error": "killed", "scene": "scan 70000"}],
        "workers": workers,
        "blender": {"error": "no bpy"},
        "dask": {
            "scene": "w",
            "dask_seconds": 1.1,
            "local_seconds": 1.0,
            "ratio": 1.1,
            "same_pixels": True,
        },
        "coherence": [coherence_row("one", 7.0, 2.0, 3.0, 1.0, 0.3, 0.1)],
        "frontier": [frontier_row("one", [(0.02, 5, 0.3), (0.01, 7, 0.1)])],
        "speckle": speckle,
    }


def test_19_markdown_of_every_section():
    res = every_section()
    res["sections"] = list(benchmark.SECTIONS)
    res["targets"] = rep.all_targets(res)
    res["earlier_targets"] = rep.earlier_targets(res)
    md = rep.markdown(res)
    for title in ("Scenes", "Threshold", "Time per ray", "Inner loop", "Memory", "Dense meshes"):
        assert f"## {title}" in md, title
    for title in ("B-adaptive n=8 as its tolerance goes down",):
        assert f"## {title}" in md, title
    assert "## Image coherence" in md and "## Worker processes" in md
    assert "failed: killed" in md and "F12 (bpy): failed: no bpy" in md
    assert "2-worker Dask LocalCluster vs 2 local workers, within 20%: Dask 1.1 s" in md
    lines = [v for v in md.splitlines() if v.startswith("- ") and v.endswith(")")]
    assert len(lines) >= len(res["targets"]) + len(res["earlier_targets"])


def test_22_the_judged_speed_up_is_the_one_named_and_the_others_are_shown():
    # The core's target is judged on --workers 2 (processes started by the render), not on
    # standby workers; F12's on the later F12s of a session, the first one shown beside it.
    w = {"one_worker_seconds": 10.0, "two_workers_seconds": 6.25, "speedup": 1.6}
    w.update(standby_seconds=5.0, standby_speedup=2.0, scene="s", same_pixels=True)
    f12 = {"one_worker_seconds": 0.8, "two_workers_seconds": 0.45, "speedup": 1.78}
    f12.update(first_f12_seconds=[1.1, 0.9], first_f12_speedup=1.22, same_pixels=True)
    local, f12_target, _ = rep.worker_targets({"workers": w, "blender": f12})
    assert local["met"] is False and "kept as standby workers: 5.0 s = 2.0x" in local["measured"]
    assert f12_target["met"] is True and "later F12s" in f12_target["target"]
    assert "the first F12 of a session: 1.1 s -> 0.9 s = 1.22x" in f12_target["measured"]


def test_20_coherence_speed_is_judged_on_each_rounds_pair_not_on_best_times_minutes_apart():
    # Best times 8 s (A) and 2 s (B n=4) would say 4x; the three rounds' own pairs say
    # 3.4x, 3.2x and 4.5x: the median, 3.4x, is judged, and the best-of-each ratio is shown.
    row = coherence_row("s", 8.0, 2.0, 3.0, 1.0, 0.3, 0.1)
    row["paired"] = {"A/B4": [3.4, 3.2, 4.5], "B2/Bad8": [0.9, 1.2, 1.1]}
    speed, _, faster = rep.coherence_targets({"coherence": [row]})
    assert rep.paired_ratio(row, "A", "B4") == 3.4
    assert speed["met"] is False and "s 3.40x" in speed["measured"]
    assert faster["met"] is True and "B2/Bad8 1.10x" in faster["measured"]
    row["paired"]["B2/Bad8"] = [1.2, 0.9, 1.0]  # median 1.0: B-adaptive not faster
    assert rep.coherence_targets({"coherence": [row]})[2]["met"] is False
    md = "\n".join(rep._coherence_lines({"coherence": [row]}))
    assert "4.00" in md and "3.40 3.20 4.50" in md
    # A's primary rays over B n=4's (300 / 100) and over the bound's (300 / 60), as columns
    row.update(primary={"A": 300, "B4": 100}, bound_n4={"must_trace": 60})
    md = "\n".join(rep._coherence_lines({"coherence": [row]}))
    assert "| 3.40 3.20 4.50 | 3.00 | 5.00 |" in md


def frontier_row(scene, points, b3_error=0.2, b2_primary=10):
    """A frontier section's row: B-adaptive's (tolerance, primary rays, max error) points."""
    adaptive = [{"tolerance": t, "primary": p, "max_error": e} for t, p, e in points]
    return {
        "scene": scene,
        "B2_primary": b2_primary,
        "B3_primary": 8,
        "B3_max_error": b3_error,
        "adaptive": adaptive,
    }


def test_21_frontier_names_the_first_tolerance_with_b3s_error_under_b2s_rays_or_none():
    # "one": 0.01 is the first with error 0.1 <= 0.2 and 7 rays < 10; "two": its error falls to
    # B n=3's only where it traces as many rays as B n=2 (10, not fewer): none.
    rows = [
        frontier_row("one", [(0.02, 5, 0.3), (0.01, 7, 0.1), (0.005, 9, 0.05)]),
        frontier_row("two", [(0.02, 5, 0.3), (0.01, 10, 0.2)]),
    ]
    (v,) = rep.frontier_targets({"frontier": rows})
    assert v["met"] is False and "one tolerance 0.01" in v["measured"]
    assert "two none" in v["measured"] and v["note"] == "not met on two"
    (v,) = rep.frontier_targets({"frontier": rows[:1]})
    assert v["met"] is True
    assert rep.frontier_targets({})[0]["met"] is None
