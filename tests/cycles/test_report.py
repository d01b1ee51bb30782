"""The comparison's measures, targets and report (addon/cycles_report.py, no Blender needed) on
images whose differences are known by construction.

The reference is 0.5 everywhere (20 x 30); polygon 0 covers columns 0-14 and polygon 1 columns
15-29, so the 1-pixel silhouette band is columns 14 and 15.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from addon import cycles_report as cc

H, W = 20, 30


def _ids():
    ids = np.zeros((H, W), dtype=np.int32)
    ids[:, 15:] = 1
    return ids


class _Camera:
    width, height = W, H


class _Scene:  # what summarise reads of the calibrated core scene
    camera, polygons, lights, max_depth = _Camera, [0, 1], [], 2


def _runs():
    ref = np.full((H, W, 3), 0.5, dtype=np.float32)
    rows_off = ref.copy()
    rows_off[:2] += 0.05  # 2 of 20 rows, every column: 10% of the pixels, 0.05 too bright
    band_off = ref.copy()
    band_off[:, 14] = 1.0  # only inside the silhouette band
    raytree = [
        {"shading": "calibrated", "algorithm": "A", "seconds": 0.2, "image": rows_off},
        {"shading": "paper", "algorithm": "A", "seconds": 0.1, "image": band_off},
    ]
    for r in raytree:
        r["ids"] = _ids()
    cycles = [
        {"samples": 1, "seconds": 0.1, "image": ref + 0.1},
        {"samples": 4, "seconds": 0.4, "image": ref + 0.001},
    ]
    return ref, cycles, raytree


def test_measures_of_known_differences():
    ref, cycles, raytree = _runs()
    mask = cc.compare_images(ref, cycles, raytree)
    assert (~mask).sum() == 2 * H  # columns 14 and 15
    e = raytree[0]["errors"]
    assert e["rel_mse"] == pytest.approx(0.1 * (0.05 / 0.51) ** 2, rel=1e-4)
    assert e["rmse"] == pytest.approx(math.sqrt(0.1 * 0.05**2), rel=1e-4)
    assert e["mean_abs"] == pytest.approx(0.1 * 0.05, rel=1e-4)
    assert e["max"] == pytest.approx(0.05, rel=1e-4)
    assert e["p99"] == pytest.approx(0.05, rel=1e-4)
    # sRGB(0.55) - sRGB(0.5) = 0.028 > 4/255: each of the 10% is a visible difference
    assert e["share_visible"] == pytest.approx(0.1)
    # whole rows: masking two columns keeps the same proportions
    assert raytree[0]["errors_without_edges"]["rel_mse"] == pytest.approx(e["rel_mse"], rel=1e-4)
    band = raytree[1]
    assert band["errors"]["max"] == pytest.approx(0.5)
    assert band["errors"]["share_visible"] == pytest.approx(1 / W)
    assert band["errors_without_edges"]["rel_mse"] == 0.0
    assert band["errors_without_edges"]["max"] == 0.0
    assert cycles[0]["errors"]["rel_mse"] == pytest.approx((0.1 / 0.51) ** 2, rel=1e-4)


def test_cycles_error_at_the_same_time_is_interpolated_log_log():
    recs = [
        {"seconds": 0.1, "errors_without_edges": {"rel_mse": 1e-2}},
        {"seconds": 0.4, "errors_without_edges": {"rel_mse": 1e-4}},
    ]
    # 0.2 s is the geometric mean of 0.1 and 0.4, so the error is that of 1e-2 and 1e-4
    assert cc.cycles_error_at(recs, 0.2) == pytest.approx(1e-3, rel=1e-9)
    assert cc.cycles_error_at(recs, 0.05) is None  # before Cycles' first image
    assert cc.cycles_error_at(recs, 1.0) == pytest.approx(1e-4)  # converged: its last value


def test_targets_and_report():
    ref, cycles, raytree = _runs()
    mask = cc.compare_images(ref, cycles, raytree)

    results = cc.summarise(_Scene, 64, 1.0, cycles, raytree, mask)
    results.update(blender="test", warnings=[])
    t = results["targets"]
    rel = 0.1 * (0.05 / 0.51) ** 2
    assert t["calibrated_A_rel_mse_without_edges"] == pytest.approx(rel, rel=1e-4)
    assert t["rel_mse_met"] is True
    # Cycles at 0.2 s: log-log between (0.1 s, (0.1/0.51)^2) and (0.4 s, (0.001/0.51)^2)
    expect = math.sqrt((0.1 / 0.51) ** 2 * (0.001 / 0.51) ** 2)
    assert t["cycles_rel_mse_at_same_time"] == pytest.approx(expect, rel=1e-3)
    assert t["faster_to_lower_error"] is (rel < expect)
    text = cc.report_markdown(results)
    assert f"{rel:.4%}" in text and "met" in text
    assert "| RayTree | calibrated | A | 0.200 |" in text
    assert results["scene"] == "(unsaved)"


def test_report_imports_no_blender_module():
    code = "import sys, addon.cycles_report; print(sorted({'bpy', 'mathutils'} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_sample_counts_are_whole_numbers_from_one():
    assert cc.parse_samples("16, 1,4") == [16, 1, 4]
    assert cc.sample_counts([16, 1, 4, 4], 64) == [1, 4, 16]  # sorted, each once
    for bad in ("1,x", "0,4", ""):
        with pytest.raises(cc.CompareError):
            cc.parse_samples(bad)
    with pytest.raises(cc.CompareError):
        cc.sample_counts([1, 4], 0)
    with pytest.raises(cc.CompareError):
        cc.sample_counts([], 4)


def test_images_of_another_size_are_refused():
    ref, _, raytree = _runs()
    cc.check_same_size(ref, raytree)
    with pytest.raises(cc.CompareError, match="Cycles rendered 30x10, RayTree 30x20"):
        cc.check_same_size(ref[:10], raytree)


def test_srgb_to_linear_inverts_the_srgb_curve():
    # IEC 61966-2-1: sRGB 0.5 is linear 0.2140; the straight part below 0.04045 is c / 12.92
    assert cc.srgb_to_linear(np.array(0.5)) == pytest.approx(0.21404, abs=1e-5)
    assert cc.srgb_to_linear(np.array([0.0, 0.04, 1.0])) == pytest.approx([0.0, 0.04 / 12.92, 1.0])


def test_side_by_side_and_difference_images():
    ref, _, raytree = _runs()
    images = cc.make_images(ref, raytree)
    assert images["side_by_side"].shape == (H, 3 * W + 4, 3)  # three images, two 2-px gaps
    assert np.array_equal(images["side_by_side"][:, :W], ref)
    assert images["scale"] == pytest.approx(0.05, rel=1e-5)  # |calibrated - reference| max
    assert images["difference"].shape[:2] == (H, W)


def test_report_files_and_json_without_nan(tmp_path):
    ref, cycles, raytree = _runs()
    mask = cc.compare_images(ref, cycles, raytree)

    results = cc.summarise(_Scene, 64, 1.0, cycles, raytree, mask, "/x/scene.blend")
    results.update(blender="test", warnings=["w1"], nan=float("nan"))
    cc.write_report(results, cc.make_images(ref, raytree), str(tmp_path / "out"))
    names = {p.name for p in (tmp_path / "out").iterdir()}
    assert {"results.json", "report.md", "side_by_side.png", "difference.png"} <= names
    saved = json.loads((tmp_path / "out" / "results.json").read_text())
    assert saved["nan"] is None and saved["scene"] == "/x/scene.blend"
    assert saved["targets"]["rel_mse_met"] is True
    text = (tmp_path / "out" / "report.md").read_text()
    assert "Warnings: w1" in text and "(difference.png)" in text
    with pytest.raises(cc.CompareError, match="cannot write"):
        cc.write_report(results, cc.make_images(ref, raytree), str(tmp_path / "out" / "report.md"))


def test_side_by_side_png_is_labelled_above_each_panel():
    ref, _, raytree = _runs()
    images = cc.make_images(ref, raytree, labels=("I", "", "II"))
    out = images["labelled"]
    band = out.shape[0] - H
    assert out.shape[1] == 3 * W + 4 and band >= cc.GLYPH_H
    assert np.array_equal(out[band:], images["side_by_side"]), "the pictures below, unchanged"
    ink = out[:band].max(axis=-1) > 0.5
    cols = np.flatnonzero(ink.any(axis=0))
    # "I" (inked in the middle 3 of its 5 columns) is centred over the first panel, the empty
    # label draws nothing, "II" spans 6 + 3 inked columns over the third: each label stays
    # above its own picture.
    first, third = cols[cols < W], cols[cols >= 2 * W + 4]
    assert len(first) and len(third) and len(cols) == len(first) + len(third), cols
    assert abs((first.min() + first.max()) / 2 - (W - 1) / 2) <= 1
    assert third.max() - third.min() + 1 == (cc.GLYPH_W + 1) + 3
    # The letter I of the font: a bar on top and bottom, a stem in the middle column.
    mask = cc.text_mask("I")
    assert mask.shape == (cc.GLYPH_H, cc.GLYPH_W)
    assert mask[0, 1:4].all() and mask[-1, 1:4].all() and mask[1:-1, 2].all()
    assert mask.sum() == 3 + 3 + 5


def test_text_mask_scales_and_spaces_letters():
    one, two = cc.text_mask("AB"), cc.text_mask("AB", scale=2)
    assert one.shape == (7, 11) and two.shape == (14, 22)
    assert not one[:, 5].any(), "a blank column between letters"
    assert np.array_equal(two[::2, ::2], one)


def _hand_results(cycles_points, runs, target_met=False):
    """A results dict as summarise makes it, from (seconds, rel MSE) points of Cycles and
    (shading, algorithm, seconds, rel MSE) of RayTree."""
    cycles = [
        {"samples": 2**i, "seconds": t, "errors_without_edges": {"rel_mse": e}}
        for i, (t, e) in enumerate(cycles_points)
    ]
    raytree = [
        {"shading": sh, "algorithm": al, "seconds": t, "errors_without_edges": {"rel_mse": e}}
        for sh, al, t, e in runs
    ]
    return {"targets": cc._targets(cycles, raytree)}


def test_no_cycles_image_yet_is_said_and_never_a_win():
    # Cornell-like: calibrated A at 0.4 s misses the 1% target; Cycles' first image is at 1.2 s
    res = _hand_results([(1.2, 0.5), (4.0, 0.05)], [("calibrated", "A", 0.4, 0.092)])
    t = res["targets"]
    assert t["rel_mse_met"] is False and t["faster_to_lower_error"] is None
    assert t["verdict"] == "no Cycles image yet"
    line = cc.summary_line(res)
    assert "RayTree lower" not in line and "Cycles lower" not in line
    assert "9.20% rel MSE, target 1%: NOT met" in line
    assert "Cycles had no image yet at 0.40 s (its first took 1.20 s)" in line


def test_each_run_is_compared_with_cycles_at_its_own_time():
    cycles = [(0.1, 1e-1), (1.0, 1e-3)]
    runs = [
        ("calibrated", "A", 1.0, 2e-3),  # Cycles 1e-3 at 1 s: Cycles lower
        ("calibrated", "B n=4", 0.1, 1.05e-1),  # Cycles 1e-1 at 0.1 s: within x1.1, a tie
        ("paper", "A", 0.1, 1e-2),  # RayTree lower
        ("paper", "B n=4", 0.05, 1e-2),  # before Cycles' first image
    ]
    res = _hand_results(cycles, runs)
    verdicts = [r["verdict"] for r in res["targets"]["runs"]]
    assert verdicts == ["Cycles lower", "tie", "RayTree lower", "no Cycles image yet"]
    lines = cc.verdict_lines(res)
    assert lines[0].startswith("calibrated A 0.20% rel MSE, target 1%: met")
    assert (
        lines[1]
        == "calibrated A: rel MSE 2.00e-03 at 1.00 s; Cycles at 1.00 s: 1.00e-03: Cycles lower"
    )
    assert lines[2].endswith(": tie") and lines[3].endswith(": RayTree lower")
    assert lines[4] == (
        "paper B n=4: rel MSE 1.00e-02 at 0.05 s; Cycles had no image yet at 0.05 s "
        "(its first took 0.10 s)"
    )


def test_the_report_lists_every_run_and_no_winner_without_an_image():
    ref, cycles, raytree = _runs()
    for r in cycles:
        r["seconds"] += 1.0  # Cycles' first image after every RayTree run
    mask = cc.compare_images(ref, cycles, raytree)
    results = cc.summarise(_Scene, 64, 1.0, cycles, raytree, mask)
    results.update(blender="test", warnings=[])
    text = cc.report_markdown(results)
    assert text.count("Cycles had no image yet") == 2
    assert "RayTree lower" not in text and "Cycles lower" not in text
