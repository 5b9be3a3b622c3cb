"""Where many independent tasks run: in this process, on threads, on processes, on a cluster.

One convention for every ``scheduler=`` argument of the package (batches of exposures,
:func:`~wfc3gwcs.self_calibrate`): ``"sync"`` (a loop here), ``"threads"``,
``"processes"`` (local worker processes) or a ``dask.distributed.Client``.
:func:`completed` runs tasks and yields each outcome as it finishes, so that a caller
keeps only small results and shows progress; one task's exception never stops the
others. Data every task needs (a solution) goes to each worker once: ``shared``.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["SCHEDULERS", "Outcome", "check_scheduler", "completed", "default_jobs"]

log = logging.getLogger(__name__)

#: The scheduler names (a ``dask.distributed.Client`` is accepted too).
SCHEDULERS: tuple[str, ...] = ("sync", "threads", "processes")

@dataclass
class Outcome:
    """One task's result: ``value`` or ``error``, and its wall time in seconds."""

    index: int
    value: Any = None
    error: BaseException | None = None
    seconds: float = 0.0


def check_scheduler(scheduler: Any) -> Any:
    """Return ``scheduler`` if valid ("sync", "threads", "processes" or a distributed
    Client), else raise naming it and the valid ones."""
    if scheduler is None or scheduler == "synchronous":
        return "sync"
    if isinstance(scheduler, str):
        if scheduler not in SCHEDULERS:
            raise ValueError(f"scheduler must be one of {SCHEDULERS} or a dask.distributed"
                             f" Client, got {scheduler!r}")
        return scheduler
    if hasattr(scheduler, "submit") and hasattr(scheduler, "scatter"):
        return scheduler
    raise TypeError(f"scheduler must be one of {SCHEDULERS} or a dask.distributed Client,"
                    f" got {type(scheduler).__name__}")


def default_jobs() -> int:
    """The number of cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        return os.cpu_count() or 1


_SHARED: Any = None
_STARTED: Any = None  # a queue: each worker process puts the index of a task it starts


def _init_worker(shared: Any, started: Any = None) -> None:
    global _SHARED, _STARTED
    _SHARED, _STARTED = shared, started


def _run(func: Callable, item: Any, shared: Any, use_global: bool, index: int = -1) -> tuple:
    """Run one task; its exception is returned, not raised (it must survive pickling)."""
    if use_global and _STARTED is not None:
        _STARTED.put(index)
    start = time.monotonic()
    try:
        value = func(item, _SHARED if use_global else shared)
        return True, value, time.monotonic() - start
    except Exception as exc:  # reported per task
        try:
            import pickle

            pickle.dumps(exc)
        except Exception:
            exc = RuntimeError(f"{type(exc).__name__}: {exc}")
        return False, exc, time.monotonic() - start


def _outcome(index: int, result: tuple) -> Outcome:
    ok, value, seconds = result
    return Outcome(index, value=value, seconds=seconds) if ok else Outcome(
        index, error=value, seconds=seconds)


def completed(func: Callable[[Any, Any], Any], items: Sequence[Any], *,
              scheduler: Any = "sync", jobs: int | None = None,
              shared: Any = None) -> Iterator[Outcome]:
    """Run ``func(item, shared)`` for every item; yield each :class:`Outcome` as it ends.

    Parameters
    ----------
    func : callable
        A module-level function for ``"processes"`` and a cluster (it is pickled).
    items : sequence
        The tasks' inputs (small: paths).
    scheduler : {"sync", "threads", "processes"} or dask.distributed.Client
        Where the tasks run.
    jobs : int, optional
        Threads or processes (default: the cores available); unused for a cluster.
    shared : object, optional
        Passed to every task: sent once to each worker process, scattered once to the
        cluster's workers.

    A worker process that dies (killed, out of memory) fails only the task it was running:
    the others are run again in new workers, and the task that was running is run again
    alone (it fails, with a ``RuntimeError`` naming it, if it kills that worker too).
    """
    scheduler = check_scheduler(scheduler)
    jobs = max(1, int(jobs or default_jobs()))
    if scheduler == "sync" or (scheduler == "threads" and jobs == 1) or not items:
        for i, item in enumerate(items):
            yield _outcome(i, _run(func, item, shared, False))
        return
    if scheduler == "threads":
        with cf.ThreadPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(_run, func, item, shared, False): i
                       for i, item in enumerate(items)}
            for f in cf.as_completed(futures):
                yield _outcome(futures[f], f.result())
        return
    if scheduler == "processes":
        yield from _processes(func, items, jobs, shared)
        return
    yield from _cluster(func, items, scheduler, shared)


def _processes(func, items, jobs, shared) -> Iterator[Outcome]:
    """Local worker processes; a task running when its worker died is run again alone, and
    fails if it kills that worker too."""
    context = multiprocessing.get_context("spawn")  # never fork a process with threads
    pending = dict(enumerate(items))
    suspects: list[int] = []
    while pending:
        if suspects:
            batch, workers = [suspects.pop(0)], 1
        else:
            batch, workers = list(pending), min(jobs, len(pending))
        started = context.SimpleQueue()
        finished = set()
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                    initializer=_init_worker,
                                    initargs=(shared, started)) as pool:
            futures = {pool.submit(_run, func, pending[i], None, True, i): i for i in batch}
            broken = False
            for f in cf.as_completed(futures):
                i = futures[f]
                try:
                    result = f.result()
                except cf.process.BrokenProcessPool:
                    broken = True
                    continue
                finished.add(i)
                del pending[i]
                yield _outcome(i, result)
        if not broken:
            continue
        running = set()
        while not started.empty():
            running.add(started.get())
        running -= finished
        if workers == 1:  # alone, and it killed its worker again
            for i in running & set(batch):
                del pending[i]
                yield Outcome(i, error=RuntimeError(
                    f"the worker process died twice running {items[i]!r} (killed, or out"
                    " of memory)"))
        else:
            suspects.extend(sorted(running & set(pending)))
            log.warning("a worker process died running %s; the %d unfinished task(s) run"
                        " again", [items[i] for i in sorted(running)], len(pending))


def _cluster(func, items, client, shared) -> Iterator[Outcome]:
    from distributed import as_completed

    remote = client.scatter(shared, broadcast=True) if shared is not None else None
    futures = {client.submit(_run, func, item, remote, False, pure=False): i
               for i, item in enumerate(items)}
    for f in as_completed(list(futures)):
        i = futures[f]
        try:
            yield _outcome(i, f.result())
        except Exception as exc:  # the worker died (KilledWorker) or the task was lost
            yield Outcome(i, error=exc)
