"""map_items: local processes and a Dask LocalCluster give the same per-item outcomes."""

import pytest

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
