"""Map a per-item function over local processes or a Dask cluster, one failure per item.

`map_items(func, items, executor="local", jobs=0, scheduler="", memory_per_item=0,
budget=None)` yields
(item, outcome) in completion order, where outcome is func's return value or the exception it
raised, so one bad image never aborts a batch. func and items must be picklable
(module-level functions).

Worker lifetime: workers never outlive the run. When the consumer stops (an exception, Ctrl-C,
SIGTERM turned into KeyboardInterrupt by the CLI) pending items are cancelled and the workers
terminated at once rather than waited for. When the parent is killed outright (kill -9, the
OOM killer), each worker notices within WATCHDOG_S and exits: a watchdog thread checks that
the parent is alive, and on Linux PR_SET_PDEATHSIG also kills it with its forkserver.

Worker count (`worker_count`): `jobs` (0: one per core) capped at the cores this process may
use, at the items, and at the available memory divided by `memory_per_item` plus a worker's
own footprint, so `jobs: 1000` on 2 cores starts 2 processes.
"""

import ctypes
import logging
import os
import signal
import threading
import time

from pipeline.errors import ConfigError

log = logging.getLogger(__name__)
WATCHDOG_S = 0.5
WORKER_BASE_BYTES = 200 * 2**20  # an idle worker with numpy, scipy and OpenCV imported
_PR_SET_PDEATHSIG = 1


def usable_cores():
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def available_memory():
    """Bytes of memory available for new processes (Linux MemAvailable), None if unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def worker_count(jobs, n_items, memory_per_item=0, budget=None):
    """Processes to start: see the module docstring; a cap below `jobs` is logged. budget:
    bytes the workers may use together (None: the available memory)."""
    cores = usable_cores()
    wanted = jobs or cores
    limit = min(wanted, cores, max(n_items, 1))
    available = available_memory() if budget is None else budget
    if available is not None:
        by_memory = max(1, int(available // (WORKER_BASE_BYTES + memory_per_item)))
        limit = min(limit, by_memory)
    if jobs and limit < min(jobs, n_items):
        log.warning("jobs %d capped to %d (%d cores usable, %s available)", jobs, limit, cores,
                    "unknown memory" if available is None else f"{available / 2**30:.1f} GB")
    return max(1, limit)


def process_context():
    """forkserver, not fork: forking a process that runs threads (BLAS, OpenCV, Dask, a test
    runner's) can copy a held lock into the child, which then hangs on its first import."""
    import multiprocessing  # here: pipeline.limits imports this module on every command's path

    return multiprocessing.get_context("forkserver")


def _parent_alive(pid):
    """False once pid has died, also while it is a zombie that its own parent has not reaped
    yet (a supervisor reading the run's output): os.kill still succeeds on a zombie, and
    waiting for the reaping would deadlock when that supervisor waits for the end of the
    output pipes, which the workers hold open."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as handle:
            state = handle.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True  # no /proc: kill(0) is all we know
    return state not in ("Z", "X")


def _watch_parent(pid):
    while True:
        time.sleep(WATCHDOG_S)
        if not _parent_alive(pid) or os.getppid() == 1:
            os._exit(1)  # nobody will read our result; no cleanup is owed to anyone


def _worker_init(parent_pid):
    """In each worker: the parent decides about interrupts, and the worker dies with it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the group; parent cleans up
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)  # when the forkserver dies
    except (OSError, AttributeError):
        pass  # not Linux: the watchdog alone
    threading.Thread(target=_watch_parent, args=(parent_pid,), daemon=True,
                     name="parent-watchdog").start()


def _guarded(func, item):
    try:
        return func(item)
    except Exception as exc:  # noqa: BLE001 - per-item failures are data, reported by caller
        return exc


def map_items(func, items, executor="local", jobs=0, scheduler="", memory_per_item=0,
              budget=None):
    items = list(items)
    if not items:
        return
    if executor == "dask":
        yield from _map_dask(func, items, scheduler)
        return
    workers = worker_count(jobs, len(items), memory_per_item, budget)
    if workers == 1:
        for item in items:
            yield item, _guarded(func, item)
        return
    yield from _map_local(func, items, workers)


def _map_local(func, items, workers):
    from concurrent.futures import ProcessPoolExecutor, as_completed

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=process_context(),
                               initializer=_worker_init, initargs=(os.getpid(),))
    finished = False
    try:
        futures = {pool.submit(_guarded, func, item): item for item in items}
        for future in as_completed(futures):
            yield futures[future], _local_outcome(future)
        finished = True
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted or abandoned: stop now, not after the queued items
            _terminate(pool)


def _local_outcome(future):
    from concurrent.futures.process import BrokenProcessPool

    try:
        return future.result()
    except BrokenProcessPool as exc:  # a worker was killed (out of memory, kill -9)
        return WorkerLost(f"a worker process died ({exc})")


def _terminate(pool):
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + 10.0
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
        if process.is_alive():
            process.kill()
            process.join(1.0)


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
        try:
            for future in dask_completed(futures, raise_errors=False):
                yield index[future.key], _dask_outcome(future)
        finally:
            client.cancel([f for f in futures if not f.done()])


class WorkerLost(RuntimeError):
    """The process running an item died (a lost Dask worker, an out-of-memory kill): not the
    item's own failure, so it is not recorded as the item's result and a rerun retries it."""


def _dask_outcome(future):
    try:
        return future.result()
    except Exception as exc:  # noqa: BLE001 - KilledWorker, CancelledError, ...
        return WorkerLost(f"{type(exc).__name__}: {exc}")
