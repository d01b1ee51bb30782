"""Both cores: a render on worker processes is the single-process render, and it never leaves a
process behind (a worker that dies, a cancel, Ctrl-C, SIGTERM, a stopped worker)."""

import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
import types

import numpy as np
import pytest
from scenekit import material, point_light, quad, scene

from raytree_core import RenderCancelled, load_scene, render
from raytree_core.accel.brute_force import BruteForce
from raytree_core.algorithms import parallel
from raytree_core.algorithms.context import RenderContext
from raytree_core.algorithms.parallel import WorkerError, WorkerPool, python_executable
from raytree_core.algorithms.primary import PAIR_BUDGET
from raytree_core.algorithms.stats import RenderStats

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture
def on_workers(monkeypatch):
    """Every task on the worker processes: none run by the caller, however small the job."""
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 0.0)


def sample(name, width=48, height=36):
    with open(os.path.join(ROOT, "blend_samples", name), encoding="utf-8") as fh:
        data = json.load(fh)
    data["camera"]["width"], data["camera"]["height"] = width, height
    return data


@pytest.mark.parametrize(
    "name,algorithm",
    [("room_mirror.json", "A"), ("instances.json", "C"), ("room_mirror.json", "B-adaptive")],
)
def test_01_two_workers_render_the_single_process_image_with_the_same_counts(
    name, algorithm, on_workers
):
    spec = sample(name)
    one = render(spec, algorithm, octree_min_polygons=0)
    two = render(spec, algorithm, workers=2, octree_min_polygons=0)
    assert two.stats["workers"] == 2
    assert two.stats["worker_processes"] == 2
    # each tree is grown whole by one process: the same numbers, bit for bit
    np.testing.assert_array_equal(two.image, one.image)
    np.testing.assert_array_equal(two.polygon_ids, one.polygon_ids)
    assert two.stats["rays"] == one.stats["rays"]
    assert two.stats["culling"] == one.stats["culling"]
    assert two.stats.get("cells") == one.stats.get("cells")
    assert two.stats["primary_candidate_tests"] == one.stats["primary_candidate_tests"]
    assert mp.active_children() == []


def test_02_the_workers_share_the_bands_of_primary_visibility_exactly(on_workers):
    # 40 stacked quads, each covering the whole 200x160 image: 40 x 32,000 pixel-polygon
    # pairs, more than one band of primary.PAIR_BUDGET, so the workers each take some bands.
    walls = [
        quad(f"w{i}", [(-60, y, -60), (60, y, -60), (60, y, 60), (-60, y, 60)], mat=i % 2)
        for i, y in enumerate(np.linspace(5, 9, 40))
    ]
    mats = [material(color=(0.9, 0.2, 0.2)), material(color=(0.2, 0.9, 0.2))]
    spec = scene(
        walls,
        mats,
        [point_light((0, 2, 0))],
        eye=(0, 0, 0),
        look_at=(0, 1, 0),
        width=200,
        height=160,
        depth=1,
    )
    one = render(spec, "B", mesh=8)
    two = render(spec, "B", mesh=8, workers=2)
    assert one.stats["primary_candidate_tests"] == 40 * 200 * 160 > PAIR_BUDGET
    np.testing.assert_array_equal(two.polygon_ids, one.polygon_ids)
    assert (one.polygon_ids == 0).all()  # the nearest wall everywhere
    np.testing.assert_array_equal(two.image, one.image)
    assert two.stats["primary_candidate_tests"] == one.stats["primary_candidate_tests"]
    assert mp.active_children() == []


class DiesInWorker(BruteForce):
    """A search that kills its process at the first ray (as the OOM killer would)."""

    def intersect(self, rays, counters):
        os._exit(3)

    def transmittance(self, rays, kt, counters):
        os._exit(3)


def _roots(scene):
    cam = scene.camera
    rows, cols = np.divmod(np.arange(cam.width * cam.height), cam.width)
    d = cam.directions(rows, cols)
    return cam.eye, d, np.zeros(len(d), dtype=np.int64), np.full(len(d), 5.0)


def test_03_a_worker_that_dies_gives_a_clear_error_and_no_stray_process(on_workers):
    scene = load_scene(sample("room_mirror.json"))
    pool_search = DiesInWorker(scene.polygons)
    pool = WorkerPool(scene, pool_search, 2)
    procs = list(pool.procs)
    eye, d, poly, t = _roots(scene)
    with pytest.raises(WorkerError, match=r"worker process \d \(pid \d+\) died .*exit code 3"):
        pool.trace(RenderContext(scene, pool_search, RenderStats(scene, "A")), eye, d, poly, t)
    assert not any(p.is_alive() for p in procs)
    pool.close()  # closing twice is harmless
    assert mp.active_children() == []


def test_04_a_cancel_during_the_ray_trees_stops_every_worker(on_workers):
    spec = sample("room_mirror.json", 64, 48)
    phases = []

    def progress(fraction, phase):
        phases.append(phase)

    with pytest.raises(RenderCancelled):
        render(spec, "A", workers=2, progress=progress, cancel=lambda: "ray trees" in phases)
    assert "ray trees" in phases  # the cancel came while the workers were busy
    assert mp.active_children() == []


def _version_of(exe):
    out = subprocess.run(
        [exe, "-c", "import sys; print(sys.version_info[:2])"], capture_output=True, text=True
    )
    return out.stdout.strip()


def test_05_workers_run_a_real_python_even_when_sys_executable_is_blender(monkeypatch):
    monkeypatch.delenv("RAYTREE_PYTHON", raising=False)
    here = str(tuple(sys.version_info[:2]))
    # Blender's official builds: sys.executable is the Blender program itself
    monkeypatch.setattr(sys, "executable", "/opt/blender/blender")
    exe = python_executable()
    assert os.path.basename(exe).startswith("python")
    assert _version_of(exe) == here
    # Debian's Blender: sys.executable is some python3.X from the PATH (here a stand-in that
    # is not this installation's); the Python of sys.base_prefix must win
    fake_bpy = types.SimpleNamespace(app=types.SimpleNamespace(binary_path="/usr/bin/blender"))
    monkeypatch.setitem(sys.modules, "bpy", fake_bpy)
    monkeypatch.setattr(sys, "executable", "/elsewhere/shims/python3.11")
    exe = python_executable()
    assert os.path.dirname(exe) in (os.path.join(sys.base_prefix, "bin"), sys.base_prefix)
    assert _version_of(exe) == here
    monkeypatch.setenv("RAYTREE_PYTHON", "/nonexistent/python")
    with pytest.raises(WorkerError, match="RAYTREE_PYTHON"):
        python_executable()


def test_06_bad_worker_counts_are_refused():
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="workers"):
            render(sample("room_mirror.json", 8, 6), "A", workers=bad)


def test_07_cli_workers(tmp_path):
    spec = sample("instances.json", 40, 30)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(spec))
    out = tmp_path / "img.npy"
    cmd = [sys.executable, "-m", "raytree_core", "render", str(path), "-q"]
    r = subprocess.run([*cmd, "--algorithm", "C", "--workers", "2", "--out", str(out)], cwd=ROOT)
    assert r.returncode == 0
    np.testing.assert_allclose(np.load(out), render(spec, "A").image, rtol=1e-5, atol=1e-6)
    bad = subprocess.run(
        [*cmd, "--workers", "0", "--out", str(tmp_path / "x.npy")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "--workers" in bad.stderr
    assert not (tmp_path / "x.npy").exists()


def test_08_an_interpreter_that_cannot_run_a_worker_gives_a_clear_error(monkeypatch, on_workers):
    monkeypatch.setenv("RAYTREE_PYTHON", "/bin/false")  # exits at once, status 1
    with pytest.raises(WorkerError, match=r"worker process"):
        render(sample("room_mirror.json", 16, 12), "A", workers=2)
    assert mp.active_children() == []

    # The choice does not stick: multiprocessing keeps the executable in a global, and the
    # next render, without RAYTREE_PYTHON, must start real workers again.
    monkeypatch.delenv("RAYTREE_PYTHON")
    scene = sample("room_mirror.json", 16, 12)
    two = render(scene, "A", workers=2)
    assert np.array_equal(two.image, render(scene, "A").image)


@pytest.mark.parametrize("name", ["room.json", "room_mirror.json", "paper_scene_4.json"])
def test_09_every_algorithm_is_the_same_on_any_number_of_workers(name, on_workers, monkeypatch):
    # Tiles of a few roots, so that the workers' trees are cut from their neighbours in ways
    # one process never cuts them: a root's tree (and its signature, which adaptive B
    # compares) must not depend on which other roots share its batch.
    monkeypatch.setattr(parallel, "MIN_TILE", 16)
    spec = sample(name, 64, 48)
    for algorithm, mesh in [("A", 4), ("B", 4), ("B-adaptive", 8), ("C", 4), ("D", 4)]:
        one = render(spec, algorithm, mesh=mesh, octree_min_polygons=0)
        two = render(spec, algorithm, mesh=mesh, workers=2, octree_min_polygons=0)
        assert two.stats["worker_processes"] == 2
        np.testing.assert_array_equal(two.image, one.image, err_msg=algorithm)
        np.testing.assert_array_equal(two.polygon_ids, one.polygon_ids, err_msg=algorithm)
        assert two.stats["rays"] == one.stats["rays"], algorithm
        assert two.stats["culling"] == one.stats["culling"], algorithm
        assert two.stats.get("cells") == one.stats.get("cells"), algorithm
    assert mp.active_children() == []


def test_10_no_worker_starts_for_a_render_too_small_to_gain():
    # 16x12 pixels take milliseconds: starting processes (about half a second each) would
    # only slow it down, so the caller does it all and says so.
    spec = sample("room_mirror.json", 16, 12)
    two = render(spec, "A", workers=2)
    assert two.stats["workers"] == 2 and two.stats["worker_processes"] == 0
    np.testing.assert_array_equal(two.image, render(spec, "A").image)
    assert mp.active_children() == []


class SlowInWorker(BruteForce):
    """A search that takes seconds over each batch of rays in a worker (a big, slow tile)."""

    def intersect(self, rays, counters):
        if mp.parent_process() is not None:
            time.sleep(2.5)
        return super().intersect(rays, counters)


def _pool_and_ctx(search_class, spec):
    scene = load_scene(spec)
    search = search_class(scene.polygons)
    pool = WorkerPool(scene, search, 2)
    return pool, RenderContext(scene, search, RenderStats(scene, "A")), scene


def test_11_a_slow_worker_is_not_taken_for_a_stuck_one(monkeypatch, on_workers):
    # Silence of 1.5 s would mean "stuck", but a worker busy for 2.5 s in one tile keeps
    # telling the caller that it runs (its heartbeat): the render completes.
    monkeypatch.setenv("RAYTREE_WORKER_TIMEOUT", "1.5")
    pool, ctx, scene = _pool_and_ctx(SlowInWorker, sample("room_mirror.json", 8, 6))
    with pool:
        colour, _ = pool.trace(ctx, *_roots(scene))
    local = RenderContext(scene, BruteForce(scene.polygons), RenderStats(scene, "A"))
    expected, _ = parallel.run_task(scene, local.search, "trace", _roots(scene))[0]
    np.testing.assert_array_equal(colour, expected)
    assert mp.active_children() == []


def test_12_a_stopped_worker_is_reported_and_killed(monkeypatch, on_workers):
    monkeypatch.setenv("RAYTREE_WORKER_TIMEOUT", "1.5")
    pool, ctx, scene = _pool_and_ctx(BruteForce, sample("room_mirror.json", 64, 48))
    eye, d, poly, t = _roots(scene)
    pool.trace(ctx, eye, d[:64], poly[:64], t[:64])
    deadline = time.monotonic() + 30
    while pool.links[1].inbox.empty() and time.monotonic() < deadline:
        time.sleep(0.01)  # the second worker has started: its heartbeat is there
    assert not pool.links[1].inbox.empty()
    os.kill(pool.procs[1].pid, signal.SIGSTOP)  # as `kill -STOP`: it will never answer
    try:
        with pytest.raises(WorkerError, match=r"worker process 2 \(pid \d+\) made no progress"):
            pool.trace(ctx, *_roots(scene))
    finally:
        pool.close()
    assert mp.active_children() == []  # SIGKILL ends a stopped process (SIGTERM would wait)


def test_13_a_bad_watchdog_limit_is_refused_in_one_line(monkeypatch):
    monkeypatch.setenv("RAYTREE_WORKER_TIMEOUT", "soon")
    with pytest.raises(WorkerError, match="RAYTREE_WORKER_TIMEOUT"):
        render(sample("room_mirror.json", 8, 6), "A", workers=2)


def test_14_a_pool_puts_back_multiprocessings_own_interpreter(monkeypatch, on_workers):
    # spawn's interpreter is one global of multiprocessing: a render that chose its own
    # (RAYTREE_PYTHON, here a bad one) must not leave it for the next library that spawns
    # (a Dask LocalCluster's nanny would start /bin/false and hang).
    import multiprocessing.spawn

    before = multiprocessing.spawn.get_executable()
    monkeypatch.setenv("RAYTREE_PYTHON", "/bin/false")
    with pytest.raises(WorkerError):
        render(sample("room_mirror.json", 16, 12), "A", workers=2)
    assert multiprocessing.spawn.get_executable() == before


def _standby_pids():
    return sorted(entry[1].pid for entry in parallel._STANDBY)


def test_15_kept_workers_wait_idle_and_the_next_render_takes_them(on_workers):
    # keep_workers: a render that ends well leaves its processes as standby workers, holding
    # no scene; the next render (another scene, even) takes those very processes, and its
    # pixels are still the single-process ones.
    try:
        first = render(sample("room_mirror.json", 40, 30), "A", workers=2, keep_workers=True)
        pids = _standby_pids()
        assert first.stats["worker_processes"] == 2 and len(pids) == 2
        assert sorted(p.pid for p in mp.active_children()) == pids
        spec = sample("instances.json")
        one = render(spec, "C", octree_min_polygons=0)
        two = render(spec, "C", workers=2, octree_min_polygons=0, keep_workers=True)
        assert two.stats["worker_processes"] == 2
        assert _standby_pids() == pids  # the same processes, not new ones
        np.testing.assert_array_equal(two.image, one.image)
        assert two.stats["rays"] == one.stats["rays"]
    finally:
        parallel.stop_standby()
    assert parallel.standby_workers() == 0
    assert mp.active_children() == []


def test_16_a_standby_worker_that_died_is_replaced(on_workers):
    spec = sample("room_mirror.json", 40, 30)
    one = render(spec, "A")
    try:
        render(spec, "A", workers=2, keep_workers=True)
        dead, alive = _standby_pids()
        os.kill(dead, signal.SIGKILL)
        deadline = time.monotonic() + 10
        while any(p.pid == dead for p in mp.active_children()) and time.monotonic() < deadline:
            time.sleep(0.05)  # (active_children reaps it)
        two = render(spec, "A", workers=2, keep_workers=True)
        np.testing.assert_array_equal(two.image, one.image)
        pids = _standby_pids()
        assert alive in pids and dead not in pids and len(pids) == 2
    finally:
        parallel.stop_standby()
    assert mp.active_children() == []


def test_17_a_cancelled_render_keeps_no_worker(on_workers):
    spec = sample("room_mirror.json", 64, 48)
    phases = []
    with pytest.raises(RenderCancelled):
        render(
            spec,
            "A",
            workers=2,
            keep_workers=True,
            progress=lambda fraction, phase: phases.append(phase),
            cancel=lambda: "ray trees" in phases,
        )
    assert parallel.standby_workers() == 0
    assert mp.active_children() == []


def test_18_warm_up_starts_the_processes_a_render_will_take(monkeypatch):
    # With the caller as one of the workers, a render on 3 takes 2 processes: warm_up(3)
    # starts those (none for 1) and the render takes them, already started.
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 1e-9)  # (the caller shares the work)
    try:
        assert parallel.warm_up(1) == 0 and mp.active_children() == []
        assert parallel.warm_up(3) == 2
        assert parallel.warm_up(3) == 2  # no more than a render takes
        pids = _standby_pids()
        spec = sample("room_mirror.json", 40, 30)
        one = render(spec, "A")
        three = render(spec, "A", workers=3, keep_workers=True)
        np.testing.assert_array_equal(three.image, one.image)
        assert three.stats["worker_processes"] == 2 and _standby_pids() == pids
    finally:
        parallel.stop_standby()
    assert mp.active_children() == []


def test_19_processes_started_early_are_taken_at_once_and_never_outlive_the_render(
    monkeypatch,
):
    # A big job starts its processes at the render's start (parallel.start_early, here for
    # any job), and they take its scene before its first task (preload). Starting them then
    # costs nothing more, so the render takes them whatever the start rule's thresholds (set
    # so high here that processes that did not hold the scene yet would never start), and
    # none is left afterwards.
    monkeypatch.setattr(parallel, "EARLY_PIXELS", 1)
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 1e9)
    monkeypatch.setattr(parallel, "STANDBY_GAIN_SECONDS", 1e9)
    spec = sample("room_mirror.json", 40, 30)
    one = render(spec, "A")
    two = render(spec, "A", workers=2)
    np.testing.assert_array_equal(two.image, one.image)
    assert two.stats["worker_processes"] == 1
    assert parallel.standby_workers() == 0
    assert mp.active_children() == []


def test_20_a_search_built_after_the_scene_was_sent_reaches_the_workers_before_their_tiles(
    monkeypatch,
):
    # The scene goes to standby workers before the search exists (preload; render.py builds
    # the search after the primary visibility): tiles of ray trees handed out later must find
    # the search in the worker, whichever phase starts the pool.
    from raytree_core.algorithms.context import Deferred

    monkeypatch.setattr(parallel, "EARLY_PIXELS", 1)
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 1e-9)
    monkeypatch.setattr(parallel, "MIN_TILE", 16)
    scene = load_scene(sample("room_mirror.json", 40, 30))
    search = Deferred(lambda: BruteForce(scene.polygons))
    try:
        parallel.warm_up(2)
        pool = WorkerPool(scene, search, 2)
        pool.preload()
        assert len(pool.procs) == 1 and not pool.started  # the scene sent, no task yet
        ctx = RenderContext(scene, search, RenderStats(scene, "A"))
        with pool:
            colour, _ = pool.trace(ctx, *_roots(scene))
        assert ctx.stats.extra["worker_processes"] == 1
        local = RenderContext(scene, BruteForce(scene.polygons), RenderStats(scene, "A"))
        expected, _ = parallel.run_task(scene, local.search, "trace", _roots(scene))[0]
        np.testing.assert_array_equal(colour, expected)
    finally:
        parallel.stop_standby()
    assert mp.active_children() == []


def test_21_standby_workers_that_took_the_scene_early_still_count_as_standby(monkeypatch):
    # A big render's standby workers take its scene before its first task (preload): the start
    # rule must still see them as waiting (its small threshold), not as processes to start.
    monkeypatch.setattr(parallel, "EARLY_PIXELS", 1)
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 1e9)  # processes to start: never worth it
    monkeypatch.setattr(parallel, "STANDBY_GAIN_SECONDS", 1e-9)  # waiting ones: always
    spec = sample("room_mirror.json", 40, 30)
    try:
        parallel.warm_up(2)
        two = render(spec, "A", workers=2, keep_workers=True)
        assert two.stats["worker_processes"] == 1
        np.testing.assert_array_equal(two.image, render(spec, "A").image)
    finally:
        parallel.stop_standby()
    assert mp.active_children() == []


def test_22_a_process_sets_the_screen_up_once_for_all_its_shares_of_bands(monkeypatch):
    # The 40 walls of test_02 in 8 shares of bands run in one process with one memo: the
    # screen set-up (every polygon projected) is made once, not once per share, and the shares
    # put together are the whole image's visible polygons, bit for bit.
    from raytree_core.algorithms import primary

    walls = [
        quad(f"w{i}", [(-60, y, -60), (60, y, -60), (60, y, 60), (-60, y, 60)])
        for i, y in enumerate(np.linspace(5, 9, 40))
    ]
    spec = scene(walls, [material()], [point_light((0, 2, 0))], eye=(0, 0, 0), look_at=(0, 1, 0))
    spec["camera"]["width"], spec["camera"]["height"] = 200, 160
    sc = load_scene(spec)
    made = []
    real = primary.screen_setup
    monkeypatch.setattr(primary, "screen_setup", lambda s: made.append(1) or real(s))
    whole = primary.visible_polygons(sc).ravel()
    assert len(made) == 1
    ids, memo, K = np.full(whole.shape, -1), {}, 8
    for k in range(K):
        (pix, poly), _, _ = parallel.run_task(sc, None, "primary", (k, K, None), memo=memo)
        assert (ids[pix] == -1).all()  # a pixel is in one share only
        ids[pix] = poly
    assert len(made) == 2  # once for the whole image, once for the eight shares
    np.testing.assert_array_equal(ids, whole)
    assert (whole == 0).all()


def test_23_the_command_line_starts_a_big_scenes_workers_before_reading_it(
    tmp_path, monkeypatch, capsys
):
    # A scene file of EARLY_SCENE_BYTES or more: --workers 2 starts the worker process first,
    # then reads the file (the process loads Python and numpy meanwhile), and the render takes
    # it. The image is the one-process image, and no process outlives the command, also when
    # the file turns out to be bad.
    from raytree_core.io import cli

    monkeypatch.setattr(cli, "EARLY_SCENE_BYTES", 0)
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 1e-9)
    monkeypatch.setattr(parallel, "MIN_TILE", 16)
    order = []
    real_warm, real_load = parallel.warm_up_started, cli.load_scene
    monkeypatch.setattr(parallel, "warm_up_started", lambda k: order.append("warm") or real_warm(k))
    monkeypatch.setattr(cli, "load_scene", lambda p: order.append("load") or real_load(p))
    path = tmp_path / "s.json"
    path.write_text(json.dumps(sample("room_mirror.json", 32, 24)))
    out, stats = tmp_path / "two.npy", tmp_path / "stats.json"
    argv = ["render", str(path), "--algorithm", "C", "-q", "--workers", "2"]
    assert cli.main([*argv, "--out", str(out), "--stats", str(stats)]) == 0
    assert order == ["warm", "load"]
    assert json.loads(stats.read_text())["worker_processes"] == 1
    np.testing.assert_array_equal(
        np.load(out), render(sample("room_mirror.json", 32, 24), "C").image
    )
    assert mp.active_children() == [] and parallel.standby_workers() == 0

    path.write_text('{"camera": ')  # cut short: one line, exit 2, the early process stopped
    order.clear()
    assert cli.main([*argv, "--out", str(tmp_path / "bad.npy")]) == 2
    assert order == ["warm", "load"]
    assert capsys.readouterr().err.count("\n") == 1
    assert mp.active_children() == [] and parallel.standby_workers() == 0
    assert not (tmp_path / "bad.npy").exists()


def test_24_a_worker_gets_its_next_task_while_the_caller_is_busy_with_its_own(monkeypatch):
    # A worker holds one task at a time (AHEAD) and is handed the next by its link's thread as
    # soon as it answers, not when the caller's own task ends: while the caller's first task
    # after the start is held up (here until every task has been handed out, at most 60 s),
    # the worker goes through all the others. Handing out only between the caller's tasks, it
    # would hold AHEAD of them until the caller came back, and the wait would end at 60 s
    # with tasks still pending.
    monkeypatch.setattr(parallel, "GAIN_SECONDS", 1e-9)  # (the caller shares the work)
    monkeypatch.setattr(parallel, "MIN_TILE", 16)
    scene = load_scene(sample("room_mirror.json", 40, 30))
    search = BruteForce(scene.polygons)
    pending_after, real_local = [], parallel._Run.local

    def held_up(run, k):
        if run.pool.started and not pending_after:
            deadline = time.monotonic() + 60
            while run.pending and time.monotonic() < deadline:
                time.sleep(0.01)
            pending_after.append(len(run.pending))
        real_local(run, k)

    monkeypatch.setattr(parallel._Run, "local", held_up)
    ctx = RenderContext(scene, search, RenderStats(scene, "A"))
    with WorkerPool(scene, search, 2) as pool:
        colour, _ = pool.trace(ctx, *_roots(scene))
    assert ctx.stats.extra["worker_processes"] == 1
    assert pending_after == [0]
    local = RenderContext(scene, BruteForce(scene.polygons), RenderStats(scene, "A"))
    from raytree_core.algorithms.raytree import trace
    from raytree_core.geometry.rays import Rays

    eye, d, poly, t = _roots(scene)
    np.testing.assert_array_equal(colour, trace(local, Rays.make(eye, d), poly, t)[0])
    assert mp.active_children() == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/PID/environ")
def test_25_a_worker_starts_with_its_malloc_settings_and_the_caller_keeps_its_own(monkeypatch):
    # glibc reads its malloc settings from the environment at a process's start: the worker's
    # (parallel.WORKER_MALLOC: freed memory kept for the next temporary) go into its
    # environment only, and one the user set is left as it is.
    for key in parallel.WORKER_MALLOC:
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setenv("MALLOC_MMAP_THRESHOLD_", "65536")  # the user's own
    before = dict(os.environ)
    process, conn, link = parallel._spawn_worker(python_executable())
    try:
        # (/proc shows the environment of the program the process runs: the worker's own
        # once it is up, its first message; before its exec, the caller's at its own start)
        deadline = time.monotonic() + 60
        while not link.up and time.monotonic() < deadline:
            time.sleep(0.01)
        assert link.up
        with open(f"/proc/{process.pid}/environ", "rb") as fh:
            env = dict(item.split(b"=", 1) for item in fh.read().split(b"\0") if b"=" in item)
        assert (
            env[b"MALLOC_TRIM_THRESHOLD_"]
            == parallel.WORKER_MALLOC["MALLOC_TRIM_THRESHOLD_"].encode()
        )
        assert env[b"MALLOC_MMAP_THRESHOLD_"] == b"65536"
        assert dict(os.environ) == before
    finally:
        parallel._stop([process], [conn], [link])
    assert mp.active_children() == []


def test_26_a_scene_crosses_the_pipe_with_its_arrays_beside_its_pickle():
    # A scene, search or memo goes as a pickle of its structure with each array's bytes sent
    # from the array's own memory (protocol 5's out-of-band buffers, parallel._send); the
    # receiving end gets equal arrays that it may write to, like those of any pickle, and
    # any other message as it was sent.
    import threading

    a, b = mp.Pipe()
    scene = load_scene(sample("room_mirror.json"))
    memo = {"screen": np.arange(12.0).reshape(3, 4), "rows": np.arange(5)[::2]}  # (strided)
    got = []
    reader = threading.Thread(target=lambda: got.extend(parallel._receive(b) for _ in range(3)))
    reader.start()
    parallel._send(a, (parallel.MEMO, memo))
    parallel._send(a, (parallel.SCENE, scene, None))
    parallel._send(a, (7, "pixels", (np.arange(3), np.arange(3))))
    reader.join(timeout=60)
    (kind, back), (_, scene_back, search), task = got
    assert kind == parallel.MEMO and search is None
    np.testing.assert_array_equal(back["screen"], memo["screen"])
    np.testing.assert_array_equal(back["rows"], memo["rows"])
    back["screen"][0, 0] = -1.0  # writable, and not the sender's memory
    assert memo["screen"][0, 0] == 0.0
    for name, value in vars(scene.polygons).items():
        if isinstance(value, np.ndarray):
            np.testing.assert_array_equal(getattr(scene_back.polygons, name), value)
    assert task[:2] == (7, "pixels")
    # What crosses the pipe first: the small pickle and the arrays' byte counts (the strided
    # view is made contiguous: pickled in band)
    sender = threading.Thread(target=parallel._send, args=(a, (parallel.MEMO, memo)))
    sender.start()
    kind, head, sizes = b.recv()
    assert kind == parallel.LARGE and sizes == [memo["screen"].nbytes] and len(head) < 1000
    b.recv_bytes()
    sender.join(timeout=60)
    a.close()
    b.close()
