"""Where batches run (issue 27): the same results on every scheduler, one bad task or one
dead worker process failing only itself, results in input order."""

from __future__ import annotations

import pytest

from wfc3gwcs.scheduling import check_scheduler, completed
from wfc3gwcs.testing.tasks import double_or_die, double_or_raise
from wfc3gwcs.wcs.batch import run_batch


@pytest.mark.parametrize("scheduler", ["sync", "threads", "processes"])
def test_every_scheduler_gives_the_results_in_order_and_errors_per_task(scheduler):
    items = list(range(7))
    results = run_batch(double_or_raise, items, scheduler=scheduler, jobs=2, shared=3)
    assert [r.source for r in results] == [repr(i) for i in items]
    assert [r.value for r in results if r.ok] == [2 * i for i in items if i != 3]
    assert [r.ok for r in results] == [i != 3 for i in items]
    assert "bad item 3" in str(results[3].error)


def test_a_worker_killed_mid_batch_fails_only_its_task():
    outcomes = sorted(completed(double_or_die, list(range(6)), scheduler="processes",
                                jobs=2, shared=4), key=lambda o: o.index)
    assert [o.value for o in outcomes] == [0, 2, 4, 6, None, 10]
    assert isinstance(outcomes[4].error, RuntimeError)
    assert "died" in str(outcomes[4].error) and "4" in str(outcomes[4].error)


def test_a_dask_distributed_client_runs_the_batch():
    distributed = pytest.importorskip("distributed")
    with distributed.Client(n_workers=2, threads_per_worker=1, processes=True,
                            dashboard_address=None) as client:
        results = run_batch(double_or_raise, list(range(5)), scheduler=client, shared=1)
    assert [r.value for r in results] == [0, None, 4, 6, 8]
    assert "bad item 1" in str(results[1].error)


def test_bad_scheduler_names_the_valid_ones():
    with pytest.raises(ValueError, match=r"'sync', 'threads', 'processes'.*'thread'"):
        check_scheduler("thread")
    with pytest.raises(TypeError, match=r"dask\.distributed Client, got int"):
        check_scheduler(2)
