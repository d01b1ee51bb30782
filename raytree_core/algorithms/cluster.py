"""A render's tasks on a Dask cluster (``dask.distributed``): ``render(..., scheduler=ADDRESS)``,
CLI ``--scheduler tcp://HOST:8786``.

The tasks are the local workers' (parallel.TilePool: the bands of primary visibility, then the
tiles of ray-tree roots), run by the same function (parallel.run_task), so the image is the
single-process one, bit for bit. The scene is sent to every Dask worker once
(``Client.scatter(broadcast=True)``); its search (the octree, built once here) follows without
the polygons, built while the workers run the primary visibility, which needs none (as the
local workers do); a task carries only its rays. The cluster's workers must import this same
raytree_core (and numpy): install the project on each machine, or start the workers with
PYTHONPATH pointing at a checkout.

Dask is imported only here, and only when a scheduler is asked for: the core needs numpy and
the standard library alone. What Dask does itself: a worker that dies has its tasks run
elsewhere, and one that stops answering is dropped after its ``worker-ttl``. What is done
here: ``cancel()`` is polled every POLL_SECONDS, and a cancel (or any failure) cancels the
render's futures and releases the scattered scene.
"""

from __future__ import annotations

import os

from ..errors import WorkerError
from .context import Deferred, built
from .parallel import POLL_SECONDS, TilePool, _attached, _detached, _merge, run_task

CONNECT_SECONDS = 10  # how long to try reaching the scheduler
# glibc's mmap threshold below which numpy's temporaries (a tile's arrays: hundreds of kB to
# megabytes) are mapped and unmapped, their pages faulted in anew, at every allocation.
MMAP_THRESHOLD_AT_LEAST = 1 << 22
_CACHE: dict = {}  # in a Dask worker: the shading model and run_task's memo of its scene


def run_remote(scene, search, kind, args):
    """parallel.run_task in a Dask worker; the shading model is chosen once per scene there
    (and the memo kept for it).
    ``search`` arrives without its polygons (parallel._detached: the worker holds them with the
    scene), or None for the primary visibility, which needs none."""
    if search is not None and search.polygons is None:
        _attached(search, scene)
    cached = _CACHE.get("model")
    model, memo = cached[1:] if cached is not None and cached[0] is scene else (None, {})
    result, counts, model = run_task(scene, search, kind, args, model, memo=memo)
    _CACHE["model"] = (scene, model, memo)
    return result, counts


def _malloc_settings() -> dict:
    """In a Dask worker: the glibc settings its process was started with (its environment)."""
    return {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_", "MALLOC_MMAP_THRESHOLD_")}


def slow_memory_warning(settings: dict) -> str | None:
    """One line naming the Dask workers (``settings``: address -> _malloc_settings) whose
    glibc maps every numpy temporary anew, or None. Setting MALLOC_TRIM_THRESHOLD_, as Dask's
    nanny does (65536), also freezes glibc's mmap threshold at 128 kB unless
    MALLOC_MMAP_THRESHOLD_ sets it: the render's tasks then ran twice as long as on a local
    worker (docs/performance.md, "A cluster: Dask")."""

    def slow(env):
        if env.get("MALLOC_TRIM_THRESHOLD_") is None:
            return False
        try:
            return int(env.get("MALLOC_MMAP_THRESHOLD_") or 0) < MMAP_THRESHOLD_AT_LEAST
        except ValueError:
            return True

    names = sorted(address for address, env in settings.items() if slow(env))
    if not names:
        return None
    shown = ", ".join(names[:2]) + (f" and {len(names) - 2} more" if len(names) > 2 else "")
    return (
        f"Dask worker(s) {shown}: MALLOC_TRIM_THRESHOLD_ is set without a "
        f"MALLOC_MMAP_THRESHOLD_ of {MMAP_THRESHOLD_AT_LEAST >> 20} MB or more (Dask's own "
        "default), so glibc maps every numpy temporary anew: RayTree's tasks run about twice as "
        "long there; docs/performance.md (A cluster: Dask) gives the settings to start them with"
    )


def _check_address(distributed, address) -> None:
    """A scheduler's address Dask can parse, or WorkerError in one line. Checked before any
    Client is made: a Client that fails on a malformed address (no port, say) leaves Dask's
    connection machinery so that the next Client in this process waits forever (the add-on's
    next F12, once the address is mended)."""
    # (the registry of transports is Dask's own table: a Dask without it checks no scheme)
    backends = getattr(getattr(distributed.comm, "registry", None), "backends", None)
    try:
        scheme, location = distributed.comm.parse_address(str(address))
        distributed.comm.parse_host_port(location)
        known = backends is None or scheme in backends
    except (ValueError, TypeError) as exc:
        why = str(exc)
    else:
        why = None if known else f"unknown scheme {scheme!r}"
    if why is not None:
        raise WorkerError(
            f"{address!r} is not a Dask scheduler's address ({why}): give tcp://HOST:PORT, "
            "e.g. tcp://192.168.1.10:8786"
        )


def _dask():
    try:
        import distributed
    except ImportError:
        raise WorkerError(
            "a Dask scheduler needs dask.distributed: pip install 'dask[distributed]' "
            "(or this project's 'cluster' extra)"
        ) from None
    return distributed


class DaskPool(TilePool):
    """The render's tasks on the Dask cluster whose scheduler is at ``address``."""

    def __init__(self, scene, search, address: str):
        distributed = _dask()
        self.scene, self.search, self.address = scene, search, address
        self.futures = []
        self.search_data = None
        _check_address(distributed, address)
        try:
            self.client = distributed.Client(address, timeout=CONNECT_SECONDS)
        except (OSError, TimeoutError, ValueError) as exc:
            raise WorkerError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
        try:
            self.workers = max(1, len(self.client.scheduler_info()["workers"]))
            self.warning = slow_memory_warning(self.client.run(_malloc_settings))
            self.data = self.client.scatter(scene, broadcast=True, hash=False)
        except BaseException:
            self.client.close()
            raise

    def _search(self):
        """The search on every Dask worker (scattered once, without its polygons), built here
        first if it is not yet: while the workers find the visible polygons, which need none."""
        if self.search_data is None:
            detached = _detached(built(self.search))
            self.search_data = self.client.scatter(detached, broadcast=True, hash=False)
        return self.search_data

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is None:
            return
        try:
            sent = [d for d in (self.data, self.search_data) if d is not None]
            client.cancel([*self.futures, *sent])
        finally:
            client.close()
            self.client, self.futures = None, []

    def _run(self, tasks, store, ctx, fraction, phase, after=0.0):
        distributed = _dask()  # (``after`` is the local pool's start rule: a cluster runs)
        submit = self.client.submit
        index = {}
        for k, (kind, args) in enumerate(tasks):
            search = None if kind == "primary" else self._search()
            index[submit(run_remote, self.data, search, kind, args, pure=False)] = k
        self.futures = list(index)
        if isinstance(self.search, Deferred):
            self._search()  # (built and sent while the workers run this job's tasks)
        remaining, done = set(index), 0
        f0, f1 = fraction
        while remaining:
            ctx.monitor.check()
            try:
                finished, _ = distributed.wait(
                    list(remaining), timeout=POLL_SECONDS, return_when="FIRST_COMPLETED"
                )
            except TimeoutError:
                continue
            finished = list(finished)
            for future in finished:
                remaining.discard(future)
                if future.status != "finished":
                    exc = future.exception()
                    raise WorkerError(f"a Dask task failed: {type(exc).__name__}: {exc}")
            # One gather for all the tasks that finished: one round trip, not one per task.
            for future, (result, counts) in zip(
                finished, self.client.gather(finished), strict=True
            ):
                store(index[future], result)
                _merge(ctx.stats, counts)
                done += 1
                ctx.monitor.progress(f0 + (f1 - f0) * done / len(tasks), phase)
        self.futures = []
        ctx.stats.extra["cluster_workers"] = self.workers
        ctx.stats.extra["scheduler"] = self.address
        if self.warning is not None:
            ctx.stats.extra["warnings"] = [self.warning]
