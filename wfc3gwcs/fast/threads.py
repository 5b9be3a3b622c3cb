"""Running a kernel over many points: contiguous chunks on a small thread pool.

:func:`execute` splits large inputs into contiguous chunks run by a pool of
``_WORKERS`` threads (the compiled kernels release the GIL), so serial and threaded
results are identical by construction and numba's threading layers are never used; the
inverse's points left to the per-point kernel are handed over here
(:func:`inverse_chunk`). The kernels are those of one module, compiled
(:mod:`wfc3gwcs.fast.kernels`) or interpreted (:mod:`wfc3gwcs.fast.interpreted`), passed
as ``family``; which of them to use is decided by :func:`wfc3gwcs.fast.dispatch.run`.
"""

from __future__ import annotations

import itertools
import os
import types
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np

from .kernels import CHUNK

__all__ = ["PENDING", "THREAD_MIN", "execute", "inverse_chunk"]

#: Places for the indices the inverse kernel leaves to the per-point kernel in one go (a
#: call with more stops and resumes after them).
PENDING: int = 4 * CHUNK


def _ready_as_is(kernel: Any) -> object:
    """The ``ready`` of :func:`execute` for kernels that need nothing (interpreted)."""
    return None


def inverse_chunk(head: tuple, inputs: tuple, outputs: tuple, tail: tuple, *,
                  family: types.ModuleType,
                  ready: Callable[[Any], object] = _ready_as_is) -> int:
    """Run ``family.inverse`` and, for the points it leaves, ``family.inverse_points``
    over one contiguous stretch of points; returns the count of points given ``fill``.

    The per-point kernel is made ready (``ready``: compiled or loaded from the cache,
    :func:`wfc3gwcs.fast.warmup.ensure`) only when a call has such points.
    """
    a, b = inputs
    pending = np.empty(max(1, min(a.size, PENDING)), dtype=np.int64)  # >= one chunk
    bad, start = 0, 0
    while True:
        nbad, npend, stop = family.inverse(*head, a, b, *outputs, *tail, pending, start)
        bad += nbad
        if npend:
            if family.inverse_points._can_compile:
                ready(family.inverse_points)
            bad += family.inverse_points(*head, a, b, pending[:npend], *outputs, *tail)
        if stop >= a.size:
            return int(bad)
        start = stop

#: Inputs of at least this many points are split over the thread pool.
THREAD_MIN: int = 4096

_WORKERS = max(1, min(8, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                      else (os.cpu_count() or 1)))
_POOL: ThreadPoolExecutor | None = None


def _pool() -> ThreadPoolExecutor:
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=_WORKERS, thread_name_prefix="wfc3gwcs")
    return _POOL



def execute(kernel: Any, head: tuple, inputs: tuple, outputs: tuple, tail: tuple, *,
            family: types.ModuleType,
            ready: Callable[[Any], object] = _ready_as_is) -> int:
    """Run ``kernel(*head, *inputs, *outputs, *tail)`` over contiguous chunks.

    ``kernel`` is one of ``family``'s kernels, ready to call. ``inputs`` and ``outputs``
    are 1-D arrays of one length. Small inputs run in the calling thread; larger ones in
    ``_WORKERS`` chunks on a thread pool. Each point is computed by the same code either
    way, so results are bit-identical. Returns the kernel's count of bad points, summed.
    """
    n = inputs[0].size

    def one(ins, outs):
        if kernel is family.inverse:
            return inverse_chunk(head, ins, outs, tail, family=family, ready=ready)
        return int(kernel(*head, *ins, *outs, *tail))

    if n < THREAD_MIN:  # the calling thread, on the arrays as given
        return one(inputs, outputs)

    def call(lo, hi):
        return one(tuple(a[lo:hi] for a in inputs), tuple(a[lo:hi] for a in outputs))

    parts = min(_WORKERS, n // (THREAD_MIN // 2))
    if parts < 2:
        return int(call(0, n))
    bounds = np.linspace(0, n, parts + 1).astype(int)
    futures = [_pool().submit(call, int(a), int(b)) for a, b in itertools.pairwise(bounds)]
    return int(sum(f.result() for f in futures))
