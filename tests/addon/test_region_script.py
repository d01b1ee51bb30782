"""scripts/render_blend.py honours the .blend's Render Region, in both Blender versions: the
image written is the region alone ("Crop to Render Region") or the full frame with the region
in place, and the region's pixels are the full render's, bit for bit."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from test_scripts import SAMPLE, needs_bpy, run_34, run_50

# The sample made small, and saved with a Render Region (crop on or off) or without one.
PREPARE = (
    "import bpy, sys; r = bpy.context.scene.render; "
    "r.resolution_x, r.resolution_y, r.resolution_percentage = 72, 54, 100; "
    "r.use_border = sys.argv[-2] != 'none'; r.use_crop_to_border = sys.argv[-2] == 'crop'; "
    "r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.13, 0.61, 0.27, 0.93; "
    "bpy.ops.wm.save_as_mainfile(filepath=sys.argv[-1])"
)
# Blender's border in pixels (float32 products, truncated; y bottom-up) for 72 x 54:
# x 9 .. 43, y 14 .. 50, so rows 54 - 50 .. 54 - 14 from the top.
ROWS, COLS = slice(4, 40), slice(9, 43)


@pytest.fixture(scope="module")
def files(blender_cli, tmp_path_factory):
    """The three .blend files, made once by Blender 3.4 (they open in 3.4 and 5.0)."""
    blender, tmp_path = blender_cli, tmp_path_factory.mktemp("region")
    out = {}
    for mode in ("none", "crop", "nocrop"):
        path = tmp_path / f"{mode}.blend"
        proc = subprocess.run(
            [blender, "-b", SAMPLE, "--python-expr", PREPARE, "--", mode, str(path)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert proc.returncode == 0 and path.exists(), proc.stderr[-2000:]
        out[mode] = str(path)
    return out


def check_region_images(render, files, tmp_path):
    images = {}
    for mode, blend in files.items():
        out = tmp_path / f"{mode}.npy"
        proc = render(blend, "--algorithm", "B", "--mesh", "5", "--out", str(out))
        assert proc.returncode == 0, proc.stderr[-3000:]
        images[mode] = np.load(out)
    full = images["none"]
    assert full.shape == (54, 72, 3) and full.max() > 0.2, full.shape
    assert np.array_equal(images["crop"], full[ROWS, COLS])
    nocrop = images["nocrop"]
    assert nocrop.shape == full.shape
    assert np.array_equal(nocrop[ROWS, COLS], full[ROWS, COLS])
    around = np.ones(full.shape[:2], dtype=bool)
    around[ROWS, COLS] = False
    assert (nocrop[around] == 0).all(), "black around the region, as Blender composes it"


@pytest.mark.blender_cli
def test_render_blend_honours_the_region_in_blender_34(blender_cli, files, tmp_path):
    def render(blend, *args):
        return run_34(blender_cli, blend, *args)

    check_region_images(render, files, tmp_path)


@pytest.mark.blender_cli
@needs_bpy
def test_render_blend_honours_the_region_in_blender_50(files, tmp_path):
    check_region_images(run_50, files, tmp_path)
