"""A render region (Blender's Render Region): only that part of the frame is rendered, and every
pixel of it is exactly the full render's, for every algorithm (B's cells are the full frame's,
cut nowhere by the region), with one worker process or two."""

from __future__ import annotations

import glob
import json
import os

import numpy as np
import pytest

import raytree_core as core
from raytree_core.algorithms.surface_cells import region_margin

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SAMPLES = sorted(glob.glob(os.path.join(REPO, "blend_samples", "*.json")))
# Regions whose edges fall on no multiple of the mesh sizes, one touching the frame's corner.
REGIONS = [(7, 29, 13, 58), (0, 11, 61, 80), (23, 60, 0, 5)]
RUNS = [("A", 1), ("B", 4), ("B", 7), ("B-adaptive", 8), ("C", 1), ("D", 4)]


def scene(path, width=80, height=60):
    with open(path, encoding="utf-8") as fh:
        data = json.load(fh)
    data["camera"]["width"], data["camera"]["height"] = width, height
    return core.load_scene(data)


@pytest.mark.parametrize("path", SAMPLES, ids=[os.path.basename(p) for p in SAMPLES])
def test_region_pixels_equal_the_full_render(path):
    sc = scene(path)
    for algorithm, mesh in RUNS:
        full = core.render(sc, algorithm, mesh=mesh, octree_min_polygons=1)
        for region in REGIONS:
            r0, r1, c0, c1 = region
            part = core.render(sc, algorithm, mesh=mesh, octree_min_polygons=1, region=region)
            where = (algorithm, mesh, region)
            got, want = part.image[r0:r1, c0:c1], full.image[r0:r1, c0:c1]
            assert np.array_equal(got, want), (where, float(np.abs(got - want).max()))
            ids = part.polygon_ids
            assert np.array_equal(ids[r0:r1, c0:c1], full.polygon_ids[r0:r1, c0:c1]), where
            outside = np.ones(ids.shape, dtype=bool)
            outside[r0:r1, c0:c1] = False
            assert (ids[outside] == -1).all(), where
            assert np.array_equal(
                part.image[outside], np.broadcast_to(np.float32(sc.background), (outside.sum(), 3))
            ), where
            # Only the region's work: fewer primary rays than the full frame's, unless the
            # lines and columns B's cells read beyond the region (region_margin) hold every
            # pixel where a polygon is.
            m = region_margin(mesh) if algorithm in ("B", "B-adaptive", "D") else 0
            rows, cols = np.nonzero(full.polygon_ids >= 0)
            window = (rows >= r0 - m) & (rows < r1 + m) & (cols >= c0 - m) & (cols < c1 + m)
            if window.all():
                assert part.stats["rays"]["primary"] <= full.stats["rays"]["primary"], where
            else:
                assert part.stats["rays"]["primary"] < full.stats["rays"]["primary"], where
            assert part.stats["region"] == list(region)


def test_region_with_two_workers_equals_one():
    sc = scene(SAMPLES[0])
    region = (7, 29, 13, 58)
    for algorithm, mesh in (("A", 1), ("B-adaptive", 8)):
        one = core.render(sc, algorithm, mesh=mesh, region=region)
        two = core.render(sc, algorithm, mesh=mesh, region=region, workers=2)
        assert np.array_equal(one.image, two.image), algorithm
        assert one.stats["rays"] == two.stats["rays"], algorithm


@pytest.mark.parametrize(
    "region",
    [
        (0, 0, 0, 5),
        (5, 3, 0, 5),
        (0, 61, 0, 5),
        (-1, 5, 0, 5),
        (0, 5, 0, 81),
        (0, 5, 0),
        ("a", 1, 2, 3),
        (0.5, 2, 0, 3),
    ],
)
def test_bad_regions_are_refused_in_one_line(region):
    with pytest.raises(ValueError) as err:
        core.render(scene(SAMPLES[0]), "A", region=region)
    assert "region" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "name, size, algorithm, region",
    [
        ("paper_scene_1.json", (117, 82), "B", (16, 70, 82, 107)),
        ("instances.json", (99, 108), "B", (31, 56, 20, 91)),
        ("cornell_emissive.json", (71, 63), "D", (15, 16, 47, 59)),
    ],
)
def test_region_reads_the_cells_beside_it(name, size, algorithm, region):
    """B n = 8's midpoints of a split take a mean only where the cells on both sides of them
    agree, and those cells' corners were decided by the split before: so a region's pixels are
    the full frame's only when its cells are read region_margin(8) = 32 lines and columns
    beyond it. (These regions came out different from the full frame when the cells were read
    one cell, 8 pixels, beyond it.)"""
    sc = scene(os.path.join(REPO, "blend_samples", name), *size)
    full = core.render(sc, algorithm, mesh=8, octree_min_polygons=1)
    part = core.render(sc, algorithm, mesh=8, octree_min_polygons=1, region=region)
    r0, r1, c0, c1 = region
    np.testing.assert_array_equal(part.image[r0:r1, c0:c1], full.image[r0:r1, c0:c1])
