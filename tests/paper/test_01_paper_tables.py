"""scripts/paper_tables.py (raytree_core/analysis/paper_tables.py) and the eight scenes of the
paper's Table 3 (blend_samples/).

The expectations come from the paper (its Table 3 typed in below) and from the definition of
Algorithm B's cells, recomputed here with a pinhole camera of our own: a polygon's cells are
n x n pixels starting at its screen envelope, and B shoots one ray at each distinct corner of
every cell holding a pixel where the polygon is seen. From A's covered pixels that gives B's
exact ray count, so the ratio rays_A / rays_B is checked, not only bounded.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCRIPT = os.path.join(REPO, "scripts", "paper_tables.py")
SCENES_DIR = os.path.join(REPO, "blend_samples")
# The paper's Table 3 as transcribed in the project's seed material, copied beside this test so
# that the check runs on any clone (tests/paper/data/README.md says where it comes from).
SEED_CSV = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "paper-tables.csv")
SCALE = 0.1  # 102 x 77: the whole run takes a second or two
N = 4

# The paper's Table 3 (section 5): polygons, level of the ray tree, lights, rays of A at 1024x768.
PAPER = {
    1: (91, 2, {"point": 1, "spot": 1}, 292483),
    2: (102, 2, {"point": 1, "spot": 1}, 247570),
    3: (88, 2, {"point": 1, "spot": 1}, 61094),
    4: (648, 2, {"point": 1, "spot": 1}, 38506),
    5: (5, 2, {"point": 1, "spot": 1}, 189727),
    6: (10, 2, {"point": 1, "spot": 1}, 237923),
    7: (648, 2, {"point": 3}, 38506),
    8: (648, 3, {"point": 3}, 38506),
}


def scene_json(k: int) -> dict:
    with open(os.path.join(SCENES_DIR, f"paper_scene_{k}.json"), encoding="utf-8") as fh:
        return json.load(fh)


def kinds(data: dict) -> dict:
    out: dict = {}
    for lt in data["lights"]:
        out[lt["type"]] = out.get(lt["type"], 0) + 1
    return out


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper_tables")
    proc = subprocess.run(
        [sys.executable, SCRIPT, "--scale", str(SCALE), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    report = json.loads((out / "paper_tables.json").read_text())
    md = (out / "paper_tables.md").read_text()
    return out, report, md, proc.stdout


# ---------------------------------------------------------------- the scenes


@pytest.mark.parametrize("k", sorted(PAPER))
def test_scene_matches_table_3(k):
    """Polygon count (every face a real polygon, none degenerate), lights, depth, image size,
    and materials that reflect and transmit, as the paper's scenes do."""
    from raytree_core import load_scene

    polygons, depth, lights, _ = PAPER[k]
    data = scene_json(k)
    scene = load_scene(data)
    assert sum(len(m["faces"]) for m in data["meshes"]) == polygons
    assert len(scene.polygons) == polygons and scene.polygons.n_degenerate == 0
    assert kinds(data) == lights
    assert data["max_depth"] == depth
    assert (data["camera"]["width"], data["camera"]["height"]) == (1024, 768)
    assert any(m["kt"] > 0 for m in data["materials"])  # something transmits
    assert any(m["ks"] > 0 and m["kt"] == 0 for m in data["materials"])  # and opaque reflects


def test_primary_rays_within_5_percent_of_the_paper():
    """A shoots one primary ray per pixel where a polygon is seen: at 1024 x 768 that count is
    within 5% of the paper's for every scene."""
    from raytree_core import load_scene
    from raytree_core.algorithms.primary import primary_visibility

    for k, (_, _, _, rays_a) in PAPER.items():
        ids, _ = primary_visibility(load_scene(scene_json(k)))
        covered = int(np.count_nonzero(ids >= 0))
        assert abs(covered / rays_a - 1) <= 0.05, (k, covered, rays_a)


def test_scene_files_are_what_the_script_builds(tmp_path):
    """The committed JSON files come out of scripts/make_paper_scenes.py byte for byte."""
    proc = subprocess.run(
        [sys.executable, os.path.join(REPO, "scripts", "make_paper_scenes.py")]
        + ["--no-blend", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    for k in PAPER:
        name = f"paper_scene_{k}.json"
        with open(os.path.join(SCENES_DIR, name), "rb") as fh:
            assert (tmp_path / name).read_bytes() == fh.read(), name


def test_scenes_7_and_8_differ_from_4_only_in_lights_and_depth():
    s4, s7, s8 = scene_json(4), scene_json(7), scene_json(8)
    assert s4["meshes"] == s7["meshes"] == s8["meshes"]
    assert s4["camera"] == s7["camera"] == s8["camera"]
    assert s7["lights"] == s8["lights"] and s7["max_depth"] + 1 == s8["max_depth"]


def test_script_holds_the_papers_numbers():
    """The numbers the script prints as the paper's are those of the paper's CSV."""
    from raytree_core.analysis import paper_tables

    with open(SEED_CSV, encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            k = int(row["scene"])
            p = paper_tables.paper_row(k)
            assert p["polygons"] == int(row["polygons"]) == PAPER[k][0]
            assert p["depth"] == int(row["tree_depth"])
            assert p["lights"] == {
                a: int(b) for a, b in (t.split(":") for t in row["lights"].split())
            }
            for key in ("rays_A", "seconds_A", "rays_B", "seconds_B"):
                assert p[key] == pytest.approx(float(row[key]), abs=0)


def _blender():
    exe = shutil.which("blender")
    if exe is None:
        pytest.skip("Debian's blender (3.4) is not installed (apt-get install blender)")
    return exe


BLEND_PROBE = """
import bpy, json, math, sys
out = {}
for k in range(1, 9):
    bpy.ops.wm.open_mainfile(filepath=sys.argv[-2] + f"/paper_scene_{k}.blend")
    sc = bpy.context.scene
    out[k] = {
        "polygons": sum(len(o.data.polygons) for o in sc.objects if o.type == "MESH"),
        "lights": sorted(o.data.type for o in sc.objects if o.type == "LIGHT"),
        "depth": sc["raytree"]["max_depth"],
        "size": [sc.render.resolution_x, sc.render.resolution_y],
        "fov_deg": math.degrees(sc.camera.data.angle),
    }
open(sys.argv[-1], "w").write(json.dumps(out))
"""


@pytest.mark.blender_cli
def test_blend_files_match_table_3(tmp_path):
    """The .blend files (opened in Blender 3.4) hold the same polygons, lamps, depth and camera
    as Table 3 and the scene JSON."""
    exe = _blender()
    probe = tmp_path / "probe.py"
    probe.write_text(BLEND_PROBE)
    res = tmp_path / "res.json"
    proc = subprocess.run(
        [exe, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(probe)]
        + ["--", SCENES_DIR, str(res)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = json.loads(res.read_text())
    for k, (polygons, depth, lights, _) in PAPER.items():
        g = got[str(k)]
        assert g["polygons"] == polygons
        assert g["lights"] == sorted(t.upper() for t, c in lights.items() for _ in range(c))
        assert g["depth"] == depth
        assert g["size"] == [1024, 768]
        assert g["fov_deg"] == pytest.approx(scene_json(k)["camera"]["fov_deg"], abs=1e-3)


# ---------------------------------------------------------------- B's rays from the cells


def _pinhole(cam: dict, points: np.ndarray, W: int, H: int):
    """(row, col) of world points, pixel centres at integers, and the depth along the view."""
    eye = np.asarray(cam["eye"], float)
    f = np.asarray(cam["look_at"], float) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(cam["up"], float))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(math.radians(cam["fov_deg"]) / 2)
    rel = points - eye
    z = rel @ f
    x, y = (rel @ r) / z, (rel @ u) / z
    col = (x / t + 1) / 2 * W - 0.5
    row = (1 - y / (t * H / W)) / 2 * H - 0.5
    return row, col, z


def _ray(cam: dict, rows, cols, W: int, H: int) -> np.ndarray:
    eye = np.asarray(cam["eye"], float)
    f = np.asarray(cam["look_at"], float) - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, np.asarray(cam["up"], float))
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    t = math.tan(math.radians(cam["fov_deg"]) / 2)
    x = ((cols + 0.5) / W * 2 - 1) * t
    y = (1 - (rows + 0.5) / H * 2) * t * H / W
    return f + x[:, None] * r + y[:, None] * u


def expected_b_rays(data: dict, ids: np.ndarray, n: int) -> int:
    """B's primary rays from the cell definition (algorithm_b.py's docstring):
    each polygon's cells are n x n pixels from its envelope's first line and column (the
    envelope: its projected bounding box widened by one pixel, cut at the image); a cell holding
    a pixel where the polygon is seen shoots one ray per distinct corner pixel (a cell cut to
    one line or column has coinciding corners) that some pixel of the cell is blended from
    with a weight above 0 in (1-u)[(1-w)C1 + w C3] + u[(1-w)C2 + w C4]; a corner off the
    polygon is traced on its plane, and if that plane is behind the eye there, the cell's
    pixels are traced one by one (one ray each)."""
    cam = data["camera"]
    H, W = ids.shape
    faces = [
        np.asarray(m["vertices"], float)[f] for m in data["meshes"] for f in m["faces"]
    ]  # input order: the numbering of polygon ids
    P = len(faces)
    r0, r1, c0, c1 = (np.zeros(P, dtype=np.int64) for _ in range(4))
    normal = np.zeros((P, 3))
    centre = np.zeros((P, 3))
    for p, v in enumerate(faces):
        row, col, z = _pinhole(cam, v, W, H)
        assert (z > 0).all()  # no polygon of these scenes crosses the eye's plane
        r0[p] = np.clip(math.floor(row.min()) - 1, 0, H - 1)
        r1[p] = np.clip(math.ceil(row.max()) + 1, 0, H - 1)
        c0[p] = np.clip(math.floor(col.min()) - 1, 0, W - 1)
        c1[p] = np.clip(math.ceil(col.max()) + 1, 0, W - 1)
        normal[p] = np.cross(v[1] - v[0], v[2] - v[0])
        centre[p] = v.mean(axis=0)
    pix = np.flatnonzero(ids >= 0)
    p = ids.ravel()[pix].astype(np.int64)
    rows, cols = np.divmod(pix, W)
    y0 = r0[p] + (rows - r0[p]) // n * n
    x0 = c0[p] + (cols - c0[p]) // n * n
    cells, cell_of_pixel = np.unique(np.stack([p, y0, x0], axis=1), axis=0, return_inverse=True)
    cp, y0, x0 = cells.T
    y1 = np.minimum(y0 + n - 1, r1[cp])
    x1 = np.minimum(x0 + n - 1, c1[cp])
    corner_rows = np.stack([y0, y0, y1, y1], axis=1)
    corner_cols = np.stack([x0, x1, x0, x1], axis=1)
    # The blend weights of each pixel's four corners, from its place in its cell.
    py0, py1 = y0[cell_of_pixel.ravel()], y1[cell_of_pixel.ravel()]
    px0, px1 = x0[cell_of_pixel.ravel()], x1[cell_of_pixel.ravel()]
    u = np.where(px1 > px0, (cols - px0) / np.maximum(px1 - px0, 1), 0.0)
    w = np.where(py1 > py0, (rows - py0) / np.maximum(py1 - py0, 1), 0.0)
    weights = np.stack([(1 - u) * (1 - w), u * (1 - w), (1 - u) * w, u * w], axis=1)
    blended = np.zeros((len(cells), 4), dtype=bool)
    for k in range(4):
        np.logical_or.at(blended[:, k], cell_of_pixel.ravel(), weights[:, k] > 0)
    cpoly = np.repeat(cp, 4)
    crow, ccol = corner_rows.ravel(), corner_cols.ravel()
    on_polygon = ids[crow, ccol] == cpoly
    d = _ray(cam, crow, ccol, W, H)
    eye = np.asarray(cam["eye"], float)
    nd = np.einsum("ij,ij->i", d, normal[cpoly])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.einsum("ij,ij->i", normal[cpoly], centre[cpoly] - eye) / nd
    valid = on_polygon | (np.isfinite(t) & (t > 0))
    keys = (cpoly * H + crow) * W + ccol
    traced = blended.ravel()
    corner_rays = len(np.unique(keys[valid & traced]))
    bad_cell = ~(valid | ~traced).reshape(-1, 4).all(axis=1)
    exact_pixels = int(np.count_nonzero(bad_cell[cell_of_pixel.ravel()]))
    return corner_rays + exact_pixels


def test_ray_counts_follow_from_the_covered_pixels(run):
    """rays_A is the number of covered pixels; rays_B is what the n x n cells with four traced
    corners give for those pixels; so rays_A / rays_B is exactly their quotient, and never above
    n^2 / 4 = 4 (a cell of a x b pixels, a, b >= 2, holds at most ab <= n^2 pixels for its four
    rays; a cell one pixel wide holds at most n pixels for two)."""
    out, report, _, _ = run
    W, H = report["image"]["width"], report["image"]["height"]
    assert (W, H) == (round(1024 * SCALE), round(768 * SCALE))
    assert report["mesh"] == N
    for k in PAPER:
        m = report["scenes"][str(k)]["measured"]
        ids = np.load(out / f"scene_{k}_polygon_ids.npy")
        assert ids.shape == (H, W)
        assert m["rays_A"] == int(np.count_nonzero(ids >= 0))
        data = scene_json(k)
        assert m["rays_B"] == expected_b_rays(data, ids, N), k
        assert m["rays_ratio"] == pytest.approx(m["rays_A"] / m["rays_B"], rel=1e-12)
        assert m["rays_ratio"] <= N * N / 4
        assert m["time_ratio"] == pytest.approx(m["seconds_A"] / m["seconds_B"], rel=1e-12)


def test_one_polygon_filling_the_image_gives_the_papers_ratio_of_4(tmp_path):
    """The paper's exact 4: a floor filling a 64 x 48 image (both multiples of n = 4, envelope
    cut to the whole image): every cell is a whole 4 x 4 block with 4 corner rays, 3072 / 768."""
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    data = scene_json(5)
    data["meshes"] = [
        {
            "name": "floor",
            "vertices": [[-1e3, -1e3, 0.0], [1e3, -1e3, 0.0], [1e3, 1e3, 0.0], [-1e3, 1e3, 0.0]],
            "faces": [[0, 1, 2, 3]],
            "material": 0,
        }
    ]
    data["camera"].update({"eye": [0.0, 0.0, 5.0], "look_at": [0.0, 0.0, 0.0], "up": [0, 1, 0]})
    (scenes / "paper_scene_5.json").write_text(json.dumps(data))
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, SCRIPT, "--scale", "0.0625", "--scenes", "5", "--table1-scene", "5"]
        + ["--scenes-dir", str(scenes), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    m = json.loads((out / "paper_tables.json").read_text())["scenes"]["5"]["measured"]
    assert (m["rays_A"], m["rays_B"]) == (64 * 48, 64 * 48 // 16 * 4)
    assert m["rays_ratio"] == 4.0


# ---------------------------------------------------------------- the tables


def test_markdown_and_json_hold_the_three_tables(run):
    _, report, md, stdout = run
    assert stdout == md  # printed and written alike
    assert sorted(report["scenes"]) == [str(k) for k in sorted(PAPER)]
    for k, (polygons, depth, lights, rays_a) in PAPER.items():
        entry = report["scenes"][str(k)]
        assert entry["paper"]["rays_A"] == rays_a
        assert entry["measured"]["polygons"] == entry["paper"]["polygons"] == polygons
        assert entry["measured"]["depth"] == depth and entry["measured"]["lights"] == lights
        # The paper's B shoots a quarter of A's rays, rounded up, in every row of Table 3.
        assert entry["paper"]["rays_B"] == math.ceil(rays_a / 4)
        assert 2.9 <= round(entry["paper"]["time_ratio"], 2) <= 3.1
    table3 = [line for line in md.splitlines() if line.startswith("| ") and line[2].isdigit()]
    rows3 = [line for line in table3 if line.count("|") == 17]
    assert [int(r.split("|")[1]) for r in rows3] == sorted(PAPER)
    assert "## Table 2 (scene 4)" in md and "## Table 1 (scene 1)" in md
    # Table 2: the paper's phases and ours, as shares of each algorithm's total.
    t2 = {r["phase"]: r for r in report["table2"]}
    assert list(t2) == [
        "shooting_rays",
        "intersections_colour_shadows",
        "reflected_transmitted_contribution",
        "total",
    ]
    assert t2["shooting_rays"]["paper_share_A"] == pytest.approx(1998.55 / 3623.12)
    for algo in "AB":
        parts = sum(t2[ph][f"share_{algo}"] for ph in list(t2)[:3])
        assert 0 < parts <= 1 + 1e-9  # the phases are parts of the whole render
        assert t2["total"][f"share_{algo}"] == 1.0
    # Growth: scene 8 against 7 (one more level) and 7 against 4 (three points).
    g = {tuple(x["scenes"]): x for x in report["growth"]}
    assert g[(8, 7)]["paper_A"] == pytest.approx(6752.31 / 3230.45)
    s = report["scenes"]
    assert g[(8, 7)]["A"] == pytest.approx(
        s["8"]["measured"]["seconds_A"] / s["7"]["measured"]["seconds_A"]
    )


def test_table_1_corners_are_as_traced_and_inner_pixels_are_their_blend(run):
    """B traces a cell's corners exactly as A does (difference 0) and gives the inner pixels the
    bilinear blend of the corners (u, w = 1/3, 2/3 in a 4 x 4 cell); the difference is |A - B|
    relative to B."""
    _, report, md, _ = run
    t1 = report["table1"]
    assert t1["scene"] == 1 and len(t1["pixels"]) == 8
    px = t1["pixels"]
    (ra, ca), (rb, cb) = (px[0]["row"], px[0]["col"]), (px[3]["row"], px[3]["col"])
    assert (rb - ra, cb - ca) == (N - 1, N - 1)
    corners = [np.asarray(p["A_rgb"]) for p in px[:4]]  # C1 top-left, C2, C3, C4 bottom-right
    for p in px[:4]:
        assert p["kind"] == "corner"
        assert p["B_rgb"] == pytest.approx(p["A_rgb"], rel=1e-6, abs=1e-7)
        assert p["difference_percent"] == pytest.approx(0.0, abs=1e-4)
    for p in px[4:]:
        assert p["kind"] == "inner"
        u, w = (p["col"] - ca) / (N - 1), (p["row"] - ra) / (N - 1)
        assert {u, w} <= {1 / 3, 2 / 3}
        c1, c2, c3, c4 = corners
        blend = (1 - u) * ((1 - w) * c1 + w * c3) + u * ((1 - w) * c2 + w * c4)
        assert p["B_rgb"] == pytest.approx(blend, rel=1e-5, abs=1e-6)
    for p in px:
        assert p["A"] == pytest.approx(np.mean(p["A_rgb"]), rel=1e-9)
        assert p["difference_percent"] == pytest.approx(100 * abs(p["A"] - p["B"]) / p["B"])
    rows1 = md.split("## Table 1")[1].splitlines()
    assert sum(1 for line in rows1 if line.startswith("| (")) == 8


@pytest.mark.parametrize(
    "args, message",
    [
        (["--scale", "0"], "--scale"),
        (["--scale", "nan"], "--scale"),
        (["--scenes", "9"], "no scene 9"),
        (["--scenes", "x"], "not a scene number"),
        (["--scenes-dir", "/nonexistent"], "no such file"),
        (["--scenes-dir", "BAD", "--scenes", "1"], "paper_scene_1.json: line 1: not JSON"),
        (["--scenes-dir", "BAD", "--scenes", "5"], "paper_scene_5.json: meshes[0]"),
        (["--repeat", "0"], "--repeat"),
    ],
)
def test_bad_input_gives_one_line_and_writes_nothing(tmp_path, args, message):
    out = tmp_path / "out"
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "paper_scene_1.json").write_text("{")
    broken = scene_json(5)
    broken["meshes"][0]["faces"][0] = [0, 1, 99]
    (bad / "paper_scene_5.json").write_text(json.dumps(broken))
    args = [str(bad) if a == "BAD" else a for a in args]
    proc = subprocess.run(
        [sys.executable, SCRIPT, "--out", str(out), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in proc.stderr
    assert not out.exists()
