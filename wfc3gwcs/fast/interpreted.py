"""The kernels of :mod:`wfc3gwcs.fast.kernels` run by the Python interpreter.

The same source file, executed a second time as a module of its own in which numba's
``njit`` is replaced by a decorator that returns the function unchanged: every formula is
the one the compiled kernels use (no second copy), and the module needs no compiling. It
answers small calls while the compiled kernels are not yet in numba's on-disk cache
(:mod:`wfc3gwcs.fast.warmup`): ~40 us a point forward and ~100 us a point inverse
instead of a compile of 4-7 s per kernel. Arguments are those of the compiled kernels
(built by :mod:`wfc3gwcs.fast.kernels`; pixel conventions as documented there), and so
are the results, to the rounding of one multiply-add (the compiled kernels may fuse
``a * b + c``): within 5e-13 px from pixels or the meta frame, within the float64 floor
of a sky position (a unit in the last place of a right ascension, ~5e-9 px) from the sky.
The ``math`` functions give NaN where Python's raise (``sqrt(-1.0)``, ``sin(inf)``), as
the C library's do in the compiled kernels.
"""

from __future__ import annotations

import builtins
import math
import threading
import types
from collections.abc import Callable
from typing import Any

from . import kernels

__all__ = ["module"]

_MODULE: types.ModuleType | None = None
_LOCK = threading.Lock()


def _njit(*args: Any, **options: Any) -> Any:
    """numba's ``njit`` for the interpreter: the function itself, marked as having no
    compiler (:func:`wfc3gwcs.fast.dispatch.run` and ``kernels._ready`` then leave it as
    it is)."""
    def mark(func: Callable) -> Callable:
        func._can_compile = False  # type: ignore[attr-defined]
        func.signatures = ()  # type: ignore[attr-defined]
        return func

    if len(args) == 1 and callable(args[0]) and not options:
        return mark(args[0])
    return mark


_NUMBA = types.ModuleType("numba")
_NUMBA.njit = _njit  # type: ignore[attr-defined]


class _Never:
    """No object is one: nothing in the interpreted module is deferred."""


#: :mod:`wfc3gwcs.fast.deferred_jit` for the interpreter: ``njit`` as the identity.
_DEFERRED = types.ModuleType("deferred_jit")
_DEFERRED.njit = _njit  # type: ignore[attr-defined]
_DEFERRED.Deferred = _Never  # type: ignore[attr-defined]
_DEFERRED.materialise = lambda namespace: None  # type: ignore[attr-defined]


def _libm(func: Callable[..., float]) -> Callable[..., float]:
    """``func`` of :mod:`math` giving NaN for a domain error, as the C library does."""
    def call(*args: float) -> float:
        try:
            return func(*args)
        except ValueError:
            return math.nan

    return call


#: :mod:`math` as the compiled kernels see it: NaN out of a domain error, not ValueError.
_MATH = types.ModuleType("math")
_MATH.__dict__.update({k: v for k, v in vars(math).items() if not k.startswith("__")})
for _name in ("sqrt", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "hypot",
              "log", "degrees", "radians"):
    setattr(_MATH, _name, _libm(getattr(math, _name)))


def _import(name: str, globals: Any = None, locals: Any = None, fromlist: Any = (),
            level: int = 0) -> Any:
    if level == 0 and (name == "numba" or name.startswith("numba.")):
        return _NUMBA
    if level == 0 and name == "math":
        return _MATH
    if level == 1 and name == "deferred_jit":
        return _DEFERRED
    return builtins.__import__(name, globals, locals, fromlist, level)


def module() -> types.ModuleType:
    """The interpreted kernels: :mod:`wfc3gwcs.fast.kernels` executed with numba's
    ``njit`` as the identity and :mod:`math` giving NaN for domain errors (built once,
    on first use: ~30 ms)."""
    global _MODULE
    with _LOCK:
        if _MODULE is None:
            path = kernels.__file__
            assert path is not None
            with open(path, encoding="utf-8") as f:
                code = compile(f.read(), path, "exec")
            mod = types.ModuleType(f"{__name__}._kernels")
            mod.__file__ = path
            mod.__package__ = __package__
            own = dict(vars(builtins))
            own["__import__"] = _import
            mod.__dict__["__builtins__"] = own
            exec(code, mod.__dict__)
            _MODULE = mod
        return _MODULE
