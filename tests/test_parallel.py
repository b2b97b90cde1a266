"""map_items: local processes and a Dask LocalCluster give the same per-item outcomes."""

import pytest

from bench.processes import descendants, running, wait_for
from pipeline.errors import ConfigError
from pipeline.parallel import map_items


def square_or_fail(x):
    if x == 3:
        raise ValueError("bad item 3")
    return x * x


def _collect(**kwargs):
    return dict(map_items(square_or_fail, range(6), **kwargs))


def _check(outcomes):
    assert set(outcomes) == set(range(6))
    assert isinstance(outcomes[3], ValueError) and "bad item 3" in str(outcomes[3])
    assert {k: v for k, v in outcomes.items() if k != 3} == {0: 0, 1: 1, 2: 4, 4: 16, 5: 25}


@pytest.mark.parametrize("jobs", [1, 2])
def test_local_processes_report_failures_per_item(jobs):
    _check(_collect(jobs=jobs))


def test_dask_local_cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        _check(_collect(executor="dask", scheduler=cluster.scheduler_address))


def test_dask_without_scheduler_is_a_config_error():
    with pytest.raises(ConfigError, match="scheduler address"):
        _collect(executor="dask")


def nap(seconds):
    import time

    time.sleep(seconds)
    return seconds


# A parent that maps slow items over 2 worker processes, printing its workers' pids once
# they run; killed with -9 it cannot clean up, so the workers must notice by themselves.
PARENT = """
import multiprocessing, sys, time
from pipeline.parallel import map_items
from bench.processes import descendants, running, wait_for
from tests.test_parallel import nap
if __name__ == "__main__":
    items = map_items(nap, [60.0] * 6, jobs=2)
    import threading
    def report():
        while len(multiprocessing.active_children()) < 2:
            time.sleep(0.05)
        time.sleep(0.5)
        print(*[p.pid for p in multiprocessing.active_children()], flush=True)
    threading.Thread(target=report, daemon=True).start()
    for _ in items:
        pass
"""


@pytest.mark.parametrize("signum", ["SIGKILL", "SIGTERM"])
def test_workers_do_not_outlive_a_killed_parent(signum):
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).parents[1]
    proc = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True,
                            cwd=root)
    try:
        line = proc.stdout.readline()  # blocks until the workers run (or the parent dies)
        workers = [int(p) for p in line.split()]
        assert workers, "the parent reported no workers"
        pids = descendants(proc.pid)  # the workers, the forkserver, the resource tracker
        assert set(workers) <= set(pids) and len(pids) >= 3, (workers, pids)
        os.kill(proc.pid, getattr(signal, signum))
        # Read to the end of the output before reaping, as a supervisor does: the killed
        # parent stays a zombie meanwhile, and the workers hold its output pipe open.
        proc.communicate(timeout=60)
        # The items sleep 60 s: gone well before that means they noticed, not finished.
        assert wait_for(lambda: not any(running(p) for p in pids), timeout=20), \
            [p for p in pids if running(p)]
    finally:
        if proc.poll() is None:
            proc.kill()


def die_on_3(x):
    import os

    if x == 3:
        os._exit(1)  # the worker process dies: not the item's own exception
    return x * x


@pytest.mark.slow  # a LocalCluster and a worker restart: about 30 s on a loaded machine
def test_a_lost_dask_worker_is_reported_as_lost_not_as_the_items_result():
    distributed = pytest.importorskip("distributed")
    import dask

    from pipeline.parallel import WorkerLost

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                     dashboard_address=None) as cluster:
        lost = dict(map_items(die_on_3, [3], executor="dask",
                              scheduler=cluster.scheduler_address))
        after = dict(map_items(die_on_3, [1, 2], executor="dask",
                               scheduler=cluster.scheduler_address))
    assert isinstance(lost[3], WorkerLost) and "KilledWorker" in str(lost[3])
    assert after == {1: 1, 2: 4}  # the cluster goes on (its nanny restarted the worker)
