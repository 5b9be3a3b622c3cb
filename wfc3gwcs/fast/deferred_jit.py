"""numba's ``njit``, deferred: the kernels' module imports without importing numba.

:mod:`wfc3gwcs.fast.kernels` decorates its kernels and helpers with :func:`njit` of this
module, which records the function and numba's options in a :class:`Deferred`. numba is
imported (~0.2 s) and the dispatchers made only when a kernel is loaded or compiled
(:func:`materialise`): a job answered by the interpreted kernels
(:mod:`wfc3gwcs.fast.interpreted`) never imports it.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

__all__ = ["Deferred", "materialise", "njit"]

_LOCK = threading.Lock()


class Deferred:
    """A function to be compiled by numba with ``options``, once numba is imported.

    Until :func:`materialise`, it stands in for the dispatcher: ``py_func`` is the
    function, ``_can_compile`` is True and ``signatures`` empty (nothing compiled yet);
    anything else (calling it, ``stats``...) materialises the module first.
    """

    def __init__(self, func: Callable, options: dict[str, Any]):
        self.py_func = func
        self.options = options
        self.__name__ = func.__name__
        self.__doc__ = func.__doc__
        self.dispatcher: Any = None
        self.namespace: dict[str, Any] = func.__globals__

    @property
    def _can_compile(self) -> bool:
        return True if self.dispatcher is None else self.dispatcher._can_compile

    @property
    def signatures(self) -> Any:
        return () if self.dispatcher is None else self.dispatcher.signatures

    def compiled(self) -> Any:
        """The numba dispatcher (numba imported and the module materialised if needed)."""
        if self.dispatcher is None:
            materialise(self.namespace)
        return self.dispatcher

    def build(self, numba_njit: Callable) -> Any:
        """The dispatcher: ``numba.njit(**options)(func)``; where numba has nowhere to
        cache (``cache=True`` raises "no locator available": a read-only install without
        a writable cache folder), compiled in memory instead."""
        try:
            return numba_njit(**self.options)(self.py_func)
        except RuntimeError:
            if not self.options.get("cache"):
                raise
            return numba_njit(**{**self.options, "cache": False})(self.py_func)

    def __call__(self, *args: Any) -> Any:
        return self.compiled()(*args)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.compiled(), name)

    def __repr__(self) -> str:
        return f"<Deferred numba function {self.__name__}>"


def njit(*args: Any, **options: Any) -> Any:
    """``numba.njit``'s signature: ``njit(func)`` or ``njit(**options)(func)``; returns
    a :class:`Deferred`."""
    if len(args) == 1 and callable(args[0]) and not options:
        return Deferred(args[0], {})

    def decorate(func: Callable) -> Deferred:
        return Deferred(func, options)

    return decorate


def materialise(namespace: dict[str, Any]) -> None:
    """Import numba and replace every :class:`Deferred` in ``namespace`` (a module's
    globals) by its dispatcher, which numba then finds when it compiles the others."""
    with _LOCK:
        found = [(k, v) for k, v in namespace.items() if isinstance(v, Deferred)]
        if not found:
            return
        from numba import njit as numba_njit

        for name, deferred in found:
            if deferred.dispatcher is None:
                deferred.dispatcher = deferred.build(numba_njit)
            namespace[name] = deferred.dispatcher
