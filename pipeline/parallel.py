"""Map a per-item function over local processes or a Dask cluster, one failure per item.

`map_items(func, items, executor="local", jobs=0, scheduler="")` yields (item, outcome) in
completion order, where outcome is func's return value or the exception it raised, so one bad
image never aborts a batch. func and items must be picklable (module-level functions).
"""

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed

from pipeline.errors import ConfigError


def worker_count(jobs, n_items):
    jobs = jobs or os.cpu_count() or 1
    return max(1, min(jobs, n_items))


def process_context():
    """forkserver, not fork: forking a process that runs threads (BLAS, OpenCV, Dask, a test
    runner's) can copy a held lock into the child, which then hangs on its first import."""
    return multiprocessing.get_context("forkserver")


def _guarded(func, item):
    try:
        return func(item)
    except Exception as exc:  # noqa: BLE001 - per-item failures are data, reported by caller
        return exc


def map_items(func, items, executor="local", jobs=0, scheduler=""):
    items = list(items)
    if not items:
        return
    if executor == "dask":
        yield from _map_dask(func, items, scheduler)
        return
    workers = worker_count(jobs, len(items))
    if workers == 1:
        for item in items:
            yield item, _guarded(func, item)
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=process_context()) as pool:
        futures = {pool.submit(_guarded, func, item): item for item in items}
        for future in as_completed(futures):
            yield futures[future], future.result()


def _map_dask(func, items, scheduler):
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError as exc:
        raise ConfigError("executor: dask needs dask.distributed: pip install "
                          "'fisheye-pipeline[dask]'") from exc
    if not scheduler:
        raise ConfigError("executor: dask needs a scheduler address (config key scheduler, "
                          "e.g. tcp://10.0.0.5:8786)")
    try:
        client = Client(scheduler, timeout="10s")
    except OSError as exc:
        raise ConfigError(f"scheduler {scheduler!r}: cannot connect ({exc})") from exc
    with client:
        futures = client.map(_guarded, [func] * len(items), items, pure=False)
        index = {f.key: item for f, item in zip(futures, items)}
        for future in dask_completed(futures):
            yield index[future.key], future.result()
