"""Where the per-exposure work runs: in process, on dask threads, or on a dask.distributed client.

Each iteration of :func:`~wfc3gwcs.calibration.self_calibrate` maps one independent task per
exposure (correct its stars, fit its conformal transformation, compute its residuals). This
module hides where those tasks run.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["Mapper", "make_mapper"]

log = logging.getLogger(__name__)

Mapper = Callable[[Callable[..., Any], Sequence[tuple]], list]


def make_mapper(scheduler: Any = "threads") -> Mapper:
    """Return ``map(func, argument_tuples) -> list of results`` for ``scheduler``.

    Parameters
    ----------
    scheduler : {"threads", "sync"} or dask.distributed.Client
        ``"threads"`` (default): dask's local threaded scheduler (falls back to ``"sync"``
        with a log message if dask is not installed; install the ``dask`` extra);
        ``"sync"``: a plain loop in this process; a ``dask.distributed.Client`` (anything with
        ``map`` and ``gather``): one future per task on that cluster.
    """
    if scheduler in (None, "sync", "synchronous"):
        return lambda func, args: [func(*a) for a in args]
    if isinstance(scheduler, str):
        if scheduler != "threads":
            raise ValueError(f"scheduler must be 'threads', 'sync' or a dask.distributed "
                             f"Client, got {scheduler!r}")
        try:
            import dask
        except ImportError:  # pragma: no cover - dask is a test dependency
            log.info("dask not installed; running per-exposure work in process")
            return lambda func, args: [func(*a) for a in args]

        def threaded(func, args):
            tasks = [dask.delayed(func, pure=False)(*a) for a in args]
            return list(dask.compute(*tasks, scheduler="threads"))

        return threaded
    if hasattr(scheduler, "map") and hasattr(scheduler, "gather"):
        def distributed(func, args):
            if not args:
                return []
            futures = scheduler.map(func, *zip(*args, strict=True), pure=False)
            return scheduler.gather(futures)

        return distributed
    raise TypeError(f"scheduler must be 'threads', 'sync' or a dask.distributed Client, "
                    f"got {type(scheduler).__name__}")
