"""Many exposures at once: one result per file, failures reported per file, progress on stderr.

:func:`run_batch` applies a function to every file of a list or glob pattern; a file that
fails (a corrupt header, a filter without a solution...) gets its error recorded in its
:class:`FileResult` and the others go on. :func:`expand_inputs` turns a glob pattern or a
list (of paths or patterns) into the file list, refusing a pattern that matches nothing.
"""

from __future__ import annotations

import glob
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from astropy.io import fits

__all__ = ["BatchResult", "FileResult", "expand_inputs", "is_many", "run_batch"]

#: Runs with at least this many files show a progress line on stderr by default.
PROGRESS_MIN_FILES: int = 5

_GLOB_CHARS = set("*?[")


def _is_pattern(item: Any) -> bool:
    return isinstance(item, str) and bool(_GLOB_CHARS & set(item)) and not os.path.exists(item)


def is_many(inputs: Any) -> bool:
    """True for a list/tuple of inputs or a glob pattern (a str with ``*``, ``?`` or ``[``).

    An open :class:`~astropy.io.fits.HDUList` (itself a list) is one input.
    """
    if isinstance(inputs, fits.HDUList):
        return False
    if isinstance(inputs, (list, tuple)):
        return True
    return _is_pattern(inputs)


def expand_inputs(inputs: str | os.PathLike | Iterable[Any]) -> list[Any]:
    """Return the files of a glob pattern or list (patterns expanded, sorted; order kept).

    Open :class:`~astropy.io.fits.HDUList` objects are passed through. A pattern matching
    no file raises ``FileNotFoundError`` naming it.
    """
    items = [inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs)
    out: list[Any] = []
    for item in items:
        if _is_pattern(item):
            matches = sorted(glob.glob(os.path.expanduser(item)))
            if not matches:
                raise FileNotFoundError(f"no file matches {item!r}")
            out.extend(matches)
        else:
            out.append(item)
    return out


@dataclass
class FileResult:
    """The outcome for one file of a batch.

    Attributes
    ----------
    source : str
        The file (or ``"<HDUList n>"`` for an open HDUList without a file name).
    value : object or None
        The function's result, None if it failed.
    error : BaseException or None
        The exception that stopped this file, None if it succeeded.
    seconds : float
        Wall time spent on this file.
    """

    source: str
    value: Any = None
    error: BaseException | None = None
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """True if the file succeeded."""
        return self.error is None

    def message(self) -> str:
        """One line: ``source: ok`` or ``source: ErrorType: message``."""
        if self.ok:
            return f"{self.source}: ok"
        return f"{self.source}: {type(self.error).__name__}: {self.error}"


class BatchResult(list):
    """A list of :class:`FileResult`, in input order, with summaries."""

    @property
    def succeeded(self) -> list[FileResult]:
        """The results that succeeded."""
        return [r for r in self if r.ok]

    @property
    def failed(self) -> list[FileResult]:
        """The results that failed."""
        return [r for r in self if not r.ok]

    @property
    def values(self) -> list[Any]:
        """The values of the files that succeeded, in order."""
        return [r.value for r in self if r.ok]

    def raise_first(self) -> None:
        """Re-raise the first failure, if any."""
        for r in self:
            if not r.ok:
                raise r.error

    def summary(self) -> str:
        """``"n files: k ok, m failed"`` and one line per failure."""
        lines = [f"{len(self)} file(s): {len(self.succeeded)} ok, {len(self.failed)} failed"]
        lines += [f"  {r.message()}" for r in self.failed]
        return "\n".join(lines)


def _name(item: Any, index: int) -> str:
    if isinstance(item, fits.HDUList):
        return item.filename() or f"<HDUList {index}>"
    return os.fspath(item) if isinstance(item, (str, os.PathLike)) else repr(item)


def _progress_line(done: int, total: int, name: str, failed: int, t0: float) -> str:
    width = 24
    filled = int(width * done / total) if total else width
    bar = "#" * filled + "-" * (width - filled)
    elapsed = time.monotonic() - t0
    eta = elapsed / done * (total - done) if done else 0.0
    return (f"\r[{bar}] {done}/{total} files, {failed} failed, {elapsed:.0f}s elapsed,"
            f" ~{eta:.0f}s left: {os.path.basename(name)[:40]}")


class _Unary:
    """``func(item)`` called as a task ``(item, shared)`` (picklable if ``func`` is)."""

    def __init__(self, func: Callable[[Any], Any]) -> None:
        self.func = func

    def __call__(self, item: Any, shared: Any) -> Any:
        return self.func(item)


_NOTHING = object()


def run_batch(func: Callable[..., Any], inputs: str | os.PathLike | Sequence[Any], *,
              progress: bool | None = None, what: str = "wfc3gwcs", stream=None,
              scheduler: Any = "sync", jobs: int | None = None,
              shared: Any = _NOTHING) -> BatchResult:
    """Apply ``func`` to every file of ``inputs``; one :class:`FileResult` per file.

    Parameters
    ----------
    func : callable
        Called with each file (path or HDUList), and with ``shared`` if that is given; its
        return value is kept. A module-level function for ``"processes"`` or a cluster.
    inputs : str, path-like or sequence
        A glob pattern, a file, or a list of files/patterns (see :func:`expand_inputs`).
    progress : bool, optional
        Show a progress line on ``stream``; default: when there are at least
        :data:`PROGRESS_MIN_FILES` files and the stream is a terminal.
    what : str
        Name shown on the progress line.
    stream : file, optional
        Where progress goes (default ``sys.stderr``).
    scheduler : {"sync", "threads", "processes"} or dask.distributed.Client
        Where the files are processed (:mod:`wfc3gwcs.scheduling`); default here.
    jobs : int, optional
        Threads or worker processes (default: the cores available).
    shared : object, optional
        A second argument of every call (a solution), sent once to each worker.

    Returns
    -------
    BatchResult
        In input order. Exceptions (``Exception`` subclasses) are caught per file, a
        worker process that dies fails only its file; ``KeyboardInterrupt`` stops the run.
    """
    from ..scheduling import completed

    items = expand_inputs(inputs)
    stream = sys.stderr if stream is None else stream
    if progress is None:
        progress = len(items) >= PROGRESS_MIN_FILES and getattr(stream, "isatty", bool)()
    task = _Unary(func) if shared is _NOTHING else func
    names = [_name(item, i) for i, item in enumerate(items)]
    slots: list[FileResult | None] = [None] * len(items)
    t0, failed = time.monotonic(), 0
    for done, outcome in enumerate(completed(task, items, scheduler=scheduler, jobs=jobs,
                                             shared=None if shared is _NOTHING else shared),
                                   start=1):
        name = names[outcome.index]
        slots[outcome.index] = FileResult(name, value=outcome.value, error=outcome.error,
                                          seconds=outcome.seconds)
        failed += outcome.error is not None
        if progress:
            stream.write(_progress_line(done, len(items), name, failed, t0))
            stream.flush()
    results = BatchResult(r for r in slots if r is not None)
    if progress:
        stream.write(f"\n{what}: {results.summary()}\n")
        stream.flush()
    return results
