"""The error measures and the mesh-size comparison's report, on images with known differences."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core import load_scene
from raytree_core.analysis.compare import compare_mesh_sizes, heat_map, table1_pixels
from raytree_core.analysis.metrics import image_errors, silhouette_band


def test_01_one_pixel_off_by_a_tenth():
    # 10 x 10 grey image, one pixel brighter by 0.1 in every channel.
    ref = np.full((10, 10, 3), 0.5)
    test = ref.copy()
    test[3, 4] += 0.1
    e = image_errors(test, ref)
    # 3 of the 300 channel values differ by 0.1
    assert e["mean_abs"] == pytest.approx(0.1 * 3 / 300)
    assert e["rmse"] == pytest.approx(math.sqrt(0.01 * 3 / 300))
    # pbrt's relative MSE: mean of d^2 / (ref + 0.01)^2
    assert e["rel_mse"] == pytest.approx(0.01 / 0.51**2 * 3 / 300)
    assert e["max"] == pytest.approx(0.1)
    # 99th percentile of the per-pixel max over 100 pixels, one of them 0.1: numpy's linear
    # interpolation between the 99th (0) and the 100th (0.1) order statistic at 0.99 * 99
    assert e["p99"] == pytest.approx(0.1 * (0.99 * 99 - 98))
    # sRGB(0.6) - sRGB(0.5) = 0.7977 - 0.7354 > 4/255: one visible pixel in a hundred
    assert e["share_visible"] == pytest.approx(0.01)
    # MSE 1e-4 with a peak of 1: 40 dB
    assert e["psnr_db"] == pytest.approx(40.0)


def test_02_identical_images_and_invisible_differences():
    ref = np.full((4, 4, 3), 0.25)
    e = image_errors(ref, ref)
    assert e["max"] == 0 and e["rel_mse"] == 0 and math.isinf(e["psnr_db"])
    # 1e-4 in linear light near 0.25 is far below 4/255 after encoding
    e = image_errors(ref + 1e-4, ref)
    assert e["share_visible"] == 0 and e["max"] == pytest.approx(1e-4)


def test_03_mask_leaves_pixels_out():
    ref = np.zeros((2, 2, 3))
    test = ref.copy()
    test[0, 0] = 1.0
    mask = np.ones((2, 2), bool)
    mask[0, 0] = False
    assert image_errors(test, ref, mask)["max"] == 0
    assert image_errors(test, ref)["max"] == 1


def test_04_silhouette_band_of_a_vertical_edge():
    ids = np.zeros((3, 6), dtype=int)
    ids[:, 3:] = 1
    band = silhouette_band(ids)
    # the two columns on either side of the edge, and nothing else
    assert band[:, 2].all() and band[:, 3].all()
    assert not band[:, [0, 1, 4, 5]].any()
    wide = silhouette_band(ids, width=2)
    assert wide[:, 1:5].all() and not wide[:, [0, 5]].any()


def test_05_heat_map_runs_black_to_white():
    hm = heat_map(np.array([[0.0, 0.25, 1.0, 2.0]]), 1.0)
    assert hm[0, 0].tolist() == [0, 0, 0]
    assert hm[0, 2].tolist() == [255, 255, 255]
    assert hm[0, 3].tolist() == [255, 255, 255]  # clipped at the scale
    r, g, b = hm[0, 1].tolist()
    assert r == 255 and 0 < g < 255 and b == 0  # sqrt(1/4): half-way, red to yellow


def _lit_floor(width=32, height=24):
    floor = quad("floor", [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)])
    box_top = quad("top", [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)])
    return scene(
        [floor, box_top],
        [material(kd=0.8)],
        [point_light((1, -2, 4))],
        eye=(0, -6, 4),
        look_at=(0, 0, 0),
        width=width,
        height=height,
        depth=1,
    )


def test_06_comparison_records_and_report(tmp_path):
    # the paper's cells, one polygon each (n = 2 is then A)
    spec = dict(_lit_floor(), coherence="polygon")
    res = compare_mesh_sizes(spec, sizes=[2, 4], out_dir=tmp_path)
    recs = res["records"]
    assert [(r["algorithm"], r["mesh"]) for r in recs] == [
        ("A", 1),
        ("B", 2),
        ("B", 4),
        ("B-adaptive", 2),
        ("B-adaptive", 4),
    ]
    by = {(r["algorithm"], r["mesh"]): r for r in recs}
    # n = 2: every pixel of a 2 x 2 cell is one of its corners, so B traces what A traces
    for key in (("B", 2), ("B-adaptive", 2)):
        assert by[key]["errors"]["max"] == 0
        # ... and exactly A's rays: a corner off the polygon is blended into no pixel (each
        # pixel of a 2 x 2 cell is one of its corners, weight 1), so it is not traced
        assert by[key]["rays"]["primary"] == by[("A", 1)]["rays"]["primary"]
    # n = 4 interpolates the floor's shading: some error, fewer rays
    assert by[("B", 4)]["errors"]["max"] > 0
    assert by[("B", 4)]["ray_ratio"] > 2
    on_disk = json.loads((tmp_path / "results.json").read_text())
    assert len(on_disk["records"]) == 5
    report = (tmp_path / "report.md").read_text()
    table = [line for line in report.splitlines() if line.startswith("| B")]
    assert len(table) == 4
    for rec in recs[1:]:
        assert (tmp_path / rec["heat_map"]).stat().st_size > 0
    # the Table 1 analogue compares A and B(4) at pixels inside polygons
    for p in res["table1"]["pixels"]:
        r, c = p["pixel"]
        assert p["A"] > 0
        expected = abs(p["A"] - p["B"]) / p["A"] * 100
        assert p["difference_pct"] == pytest.approx(expected)


def test_06b_repeats_run_in_rounds_and_report_each_render_once():
    """With repeats, every render runs that many times, in rounds; each is reported (to
    on_result) once, with its first image, and progress only moves forward, to 1."""
    seen, fractions = [], []
    res = compare_mesh_sizes(
        _lit_floor(),
        sizes=[2, 4],
        adaptive=False,
        repeats=2,
        on_result=lambda alg, n, result: seen.append((alg, n)),
        progress=lambda f, what: fractions.append((f, what)),
    )
    assert seen == [("A", 1), ("B", 2), ("B", 4)]
    runs = [what for f, what in fractions if what != "done"]
    assert runs == ["A n=1, run 1", "B n=2, run 1", "B n=4, run 1"] + [
        "A n=1, run 2",
        "B n=2, run 2",
        "B n=4, run 2",
    ]
    values = [f for f, _ in fractions]
    assert values == sorted(values) and values[-1] == 1 and values[0] == 0
    assert res["repeats"] == 2 and len(res["records"]) == 3


def test_07_script_refuses_bad_sizes_with_one_line(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps(_lit_floor(8, 6)))
    for sizes in ("2,x", "0,2"):
        p = subprocess.run(
            [sys.executable, "scripts/compare_mesh_sizes.py", str(path), "--sizes", sizes],
            capture_output=True,
            text=True,
        )
        assert p.returncode == 2
        assert len(p.stderr.strip().splitlines()) == 1 and "--sizes" in p.stderr


def test_08_table1_takes_pixels_that_b_interpolates():
    # One wall over the whole 48 x 32 image: B's 4 x 4 cells start at pixel (0, 0), so the
    # pixels strictly inside a cell are those with row and column = 1 or 2 (mod 4).
    wall = quad("wall", [(-50, 5, -50), (50, 5, -50), (50, 5, 50), (-50, 5, 50)])
    spec = scene([wall], [material()], eye=(0, 0, 0), look_at=(0, 1, 0), width=48, height=32)
    s = load_scene(spec)
    ids = np.zeros((32, 48), dtype=np.int32)
    picked = table1_pixels(s, ids, 4)
    assert len(picked) == 8
    for r, c in picked:
        assert r % 4 in (1, 2) and c % 4 in (1, 2), (r, c)
