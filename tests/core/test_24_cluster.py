"""A render on a Dask cluster (a LocalCluster of two worker processes) is the single-process
render, bit for bit; a scheduler that cannot be reached is one clear error."""

import json
import os

import numpy as np
import pytest

from raytree_core import render
from raytree_core.errors import WorkerError

distributed = pytest.importorskip("distributed")

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def sample(name, width=48, height=36):
    with open(os.path.join(ROOT, "blend_samples", name), encoding="utf-8") as fh:
        data = json.load(fh)
    data["camera"]["width"], data["camera"]["height"] = width, height
    return data


@pytest.fixture(scope="module")
def scheduler():
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    try:
        yield cluster.scheduler_address
    finally:
        cluster.close()


@pytest.mark.parametrize(
    "name,algorithm",
    [("room.json", "A"), ("room_mirror.json", "B-adaptive"), ("paper_scene_4.json", "D")],
)
def test_a_dask_cluster_renders_the_single_process_image(scheduler, name, algorithm):
    spec = sample(name)
    one = render(spec, algorithm, mesh=8, octree_min_polygons=0)
    dask = render(spec, algorithm, mesh=8, octree_min_polygons=0, scheduler=scheduler)
    assert dask.stats["cluster_workers"] == 2 and dask.stats["scheduler"] == scheduler
    np.testing.assert_array_equal(dask.image, one.image)
    np.testing.assert_array_equal(dask.polygon_ids, one.polygon_ids)
    assert dask.stats["rays"] == one.stats["rays"]
    assert dask.stats["culling"] == one.stats["culling"]
    assert dask.stats.get("cells") == one.stats.get("cells")


def test_an_unreachable_scheduler_is_one_clear_error(monkeypatch):
    from raytree_core.algorithms import cluster

    monkeypatch.setattr(cluster, "CONNECT_SECONDS", 1)
    with pytest.raises(WorkerError, match="cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        render(sample("room_mirror.json", 8, 6), "A", scheduler="tcp://127.0.0.1:9")


def test_workers_that_map_every_temporary_anew_are_named_in_one_warning():
    # Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536, which leaves glibc's mmap threshold at
    # 128 kB: said once, with the workers' addresses; a larger mmap threshold is not slow.
    from raytree_core.algorithms.cluster import slow_memory_warning

    nanny = {"MALLOC_TRIM_THRESHOLD_": "65536", "MALLOC_MMAP_THRESHOLD_": None}
    fixed = {"MALLOC_TRIM_THRESHOLD_": "1073741824", "MALLOC_MMAP_THRESHOLD_": "33554432"}
    plain = {"MALLOC_TRIM_THRESHOLD_": None, "MALLOC_MMAP_THRESHOLD_": None}
    line = slow_memory_warning({"tcp://b:2": nanny, "tcp://a:1": nanny, "tcp://c:3": fixed})
    assert line.startswith("Dask worker(s) tcp://a:1, tcp://b:2: MALLOC_TRIM_THRESHOLD_")
    assert "tcp://c:3" not in line and "\n" not in line
    assert slow_memory_warning({"tcp://c:3": fixed, "tcp://d:4": plain}) is None
    small = {"MALLOC_TRIM_THRESHOLD_": "0", "MALLOC_MMAP_THRESHOLD_": "131072"}
    assert slow_memory_warning({"tcp://e:5": small}) is not None


def test_a_cluster_with_dasks_default_memory_settings_is_warned_about(scheduler):
    # The module's LocalCluster runs with Dask's defaults (its nanny's MALLOC_TRIM_THRESHOLD_):
    # the render says so in its warnings, after the scene's own, and its image is unchanged.
    spec = sample("room_mirror.json", 16, 12)
    spec["meshes"][0]["faces"].append([0, 0, 0])  # a degenerate face: a scene warning
    dask = render(spec, "A", scheduler=scheduler)
    one = render(spec, "A")
    np.testing.assert_array_equal(dask.image, one.image)
    assert dask.stats["warnings"][: len(one.stats["warnings"])] == one.stats["warnings"]
    (extra,) = dask.stats["warnings"][len(one.stats["warnings"]) :]
    assert "MALLOC_TRIM_THRESHOLD_" in extra and "docs/performance.md" in extra


@pytest.mark.parametrize("address", ["foo", "tcp://", "http://host:1"])
def test_a_malformed_address_is_one_line_and_the_next_render_still_runs(scheduler, address):
    # A Client made on a malformed address used to leave Dask so that the next Client in the
    # process waited forever: the add-on's next F12 after a typo in Dask Cluster. The address
    # is now refused before any Client is made. (The next render runs in a thread, so that a
    # hang fails the test instead of stopping the suite.)
    import threading

    spec = sample("room_mirror.json", 8, 6)
    with pytest.raises(WorkerError, match="is not a Dask scheduler's address") as err:
        render(spec, "A", scheduler=address)
    assert "\n" not in str(err.value) and "tcp://HOST:PORT" in str(err.value)
    done = {}
    thread = threading.Thread(
        target=lambda: done.update(image=render(spec, "A", scheduler=scheduler).image), daemon=True
    )
    thread.start()
    thread.join(60)
    assert "image" in done, "the render after the malformed address did not finish in 60 s"
    np.testing.assert_array_equal(done["image"], render(spec, "A").image)
