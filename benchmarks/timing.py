"""Timing helpers shared by the benchmarks (run by hand, never by the tests)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence


def best_of(func, repeat: int) -> float:
    """Return the best wall time of ``repeat`` calls of ``func``, seconds."""
    return best_of_each([func], repeat)[0]


def best_of_each(funcs: Sequence[Callable[[], object]], repeat: int) -> list[float]:
    """The best wall time (seconds) of each of ``funcs`` over ``repeat`` rounds, each round
    calling them in turn: the two sides of a ratio see the same load on a noisy machine,
    instead of one run's quiet and the other's busy minutes."""
    best = [float("inf")] * len(funcs)
    for _ in range(repeat):
        for i, func in enumerate(funcs):
            t0 = time.perf_counter()
            func()
            best[i] = min(best[i], time.perf_counter() - t0)
    return best


def per_call_each(funcs: Sequence[Callable[[], object]], batches: int = 5,
                  seconds: float = 0.2) -> list[float]:
    """Seconds per call of each of ``funcs``: the lowest mean over ``batches`` batches of
    about ``seconds`` each (``timeit``'s rule: the minimum is the run least disturbed),
    the functions' batches in turn."""
    for func in funcs:
        func()  # warm up
    best = [float("inf")] * len(funcs)
    for _ in range(batches):
        for i, func in enumerate(funcs):
            n, t0 = 0, time.perf_counter()
            while time.perf_counter() - t0 < seconds:
                func()
                n += 1
            best[i] = min(best[i], (time.perf_counter() - t0) / n)
    return best
