"""Timing helpers shared by the benchmarks (run by hand, never by the tests)."""

from __future__ import annotations

import time


def best_of(func, repeat: int) -> float:
    """Return the best wall time of ``repeat`` calls of ``func``, seconds."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        times.append(time.perf_counter() - t0)
    return min(times)
