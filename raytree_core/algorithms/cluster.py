"""A render's tasks on a Dask cluster (``dask.distributed``): ``render(..., scheduler=ADDRESS)``,
CLI ``--scheduler tcp://HOST:8786``.

The tasks are the local workers' (parallel.TilePool: the bands of primary visibility, then the
tiles of ray-tree roots), run by the same function (parallel.run_task), so the image is the
single-process one, bit for bit. The scene and its search (the octree, built once here) are
sent to every Dask worker once (``Client.scatter(broadcast=True)``); a task carries only its
rays. The cluster's workers must import this same raytree_core (and numpy): install the
project on each machine, or start the workers with PYTHONPATH pointing at a checkout.

Dask is imported only here, and only when a scheduler is asked for: the core needs numpy and
the standard library alone. What Dask does itself: a worker that dies has its tasks run
elsewhere, and one that stops answering is dropped after its ``worker-ttl``. What is done
here: ``cancel()`` is polled every POLL_SECONDS, and a cancel (or any failure) cancels the
render's futures and releases the scattered scene.
"""

from __future__ import annotations

from ..errors import WorkerError
from .parallel import POLL_SECONDS, TilePool, _merge, run_task

CONNECT_SECONDS = 10  # how long to try reaching the scheduler
_CACHE: dict = {}  # in a Dask worker: the shading model of the scene it holds


def run_remote(data, kind, args):
    """parallel.run_task in a Dask worker; the shading model is chosen once per scene there."""
    scene, search = data
    cached = _CACHE.get("model")
    model = cached[1] if cached is not None and cached[0] is scene else None
    result, counts, model = run_task(scene, search, kind, args, model)
    _CACHE["model"] = (scene, model)
    return result, counts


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
        self.scene, self.address = scene, address
        self.futures = []
        try:
            self.client = distributed.Client(address, timeout=CONNECT_SECONDS)
        except (OSError, TimeoutError, ValueError) as exc:
            raise WorkerError(f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
        try:
            self.workers = max(1, len(self.client.scheduler_info()["workers"]))
            self.data = self.client.scatter((scene, search), broadcast=True, hash=False)
        except BaseException:
            self.client.close()
            raise

    def close(self) -> None:
        client = getattr(self, "client", None)
        if client is None:
            return
        try:
            client.cancel([*self.futures, self.data])
        finally:
            client.close()
            self.client, self.futures = None, []

    def _run(self, tasks, store, ctx, fraction, phase, after=0.0):
        distributed = _dask()  # (``after`` is the local pool's start rule: a cluster runs)
        submit = self.client.submit
        index = {}
        for k, (kind, args) in enumerate(tasks):
            index[submit(run_remote, self.data, kind, args, pure=False)] = k
        self.futures = list(index)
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
