"""The first calls of a process: no wait for numba to compile the kernels.

numba compiles each kernel of :mod:`wfc3gwcs.fast.kernels` on first use (4-7 s each
here) unless it is in numba's on-disk cache, which is empty after every install or
upgrade and on every fresh worker, container or batch node; loading it from there costs
~0.7 s too (importing numba and setting up its compiler). So the first calls of a process,
of up to :data:`INTERPRET_MAX` points each, run the same kernels interpreted
(:mod:`wfc3gwcs.fast.interpreted`: the same source, the same results to 5e-13 px, slower
a point but with nothing to compile or load) until they have taken
:data:`INTERPRET_BUDGET` seconds in all. Then, or at the first larger call, each kernel is
loaded from the cache; if it is not there, one background *process* compiles every kernel
into the cache (compiling holds the GIL: a thread would stall the caller's own work) while
small calls stay interpreted, and each kernel is loaded as soon as it is there. A larger
call compiles its kernel in the calling process, as without this module.

:func:`warm_up` compiles (or loads) every kernel in the calling process, now: for a dask
worker (``client.run(wfc3gwcs.warm_up)``), a CI image or a batch job's first step.
:func:`background_compile` (or ``WFC3GWCS_BACKGROUND_COMPILE=0`` in the environment)
switches the background process and the interpreted first calls off: kernels then load or
compile in the calling process on first use. Nothing starts at ``import wfc3gwcs``; the
background process is stopped at the interpreter's exit if it is still compiling (what it
has finished stays cached). Where numba cannot cache at all (a read-only install without
a writable cache folder), there is no background process: the kernels compile in the
calling process, in memory.
"""

from __future__ import annotations

import atexit
import logging
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from . import interpreted, kernels, threads

__all__ = ["ENV", "INTERPRET_BUDGET", "INTERPRET_MAX", "background_compile", "first_call",
           "warm_up"]

log = logging.getLogger(__name__)

#: The environment variable switching the background compilation off (``0``, ``no``,
#: ``off`` or ``false``); read at the first call needing a kernel.
ENV = "WFC3GWCS_BACKGROUND_COMPILE"

#: Calls of up to this many points run interpreted while their kernel is not compiled
#: (~1 s forward, ~2 s inverse; compiling takes 4-7 s a kernel); larger calls compile.
INTERPRET_MAX: int = 20_000

#: Seconds of interpreted calls after which a process loads the compiled kernels from
#: numba's cache even though they are there: what loading them costs (importing numba,
#: its compiler's set-up: ~0.7 s here), so that a job never pays more than twice the
#: better of the two (a small job, ~0.5 s interpreted, never loads them).
INTERPRET_BUDGET: float = 0.75

#: The kernels in the order the background process compiles them (the order a WCS
#: job needs them in), by their name in :mod:`wfc3gwcs.fast.kernels`.
KERNELS: tuple[str, ...] = ("forward", "inverse", "inverse_points", "jacobian",
                            "tan_forward", "tan_inverse")

_LOCK = threading.RLock()
_ENABLED: bool | None = None  # None: read ENV
_CHILD: subprocess.Popen | None = None
_CHILD_PID_OWNER = 0  # the process that started _CHILD
_TRIED: dict[str, float] = {}  # kernel -> mtime of its cache index at the last miss
_NO_PROBE = False  # this numba's cache cannot be probed without compiling
_SPENT = [0.0]  # seconds spent in interpreted calls so far


def background_compile(enabled: bool | None = None) -> bool:
    """Whether kernels not in numba's cache are compiled in a background process (and
    small calls answered by the interpreted kernels meanwhile); set it with ``enabled``.

    Parameters
    ----------
    enabled : bool, optional
        True to allow the background process, False to compile each kernel in the
        calling process on its first use (as with ``WFC3GWCS_BACKGROUND_COMPILE=0``).
        Without it, only returns the current setting.

    Returns
    -------
    bool
        The setting now in force (by default on, unless the environment variable says
        ``0``, ``no``, ``off`` or ``false``).
    """
    global _ENABLED
    with _LOCK:
        if enabled is not None:
            _ENABLED = bool(enabled)
        if _ENABLED is None:
            value = os.environ.get(ENV, "1").strip().lower()
            return value not in ("0", "no", "off", "false")
        return _ENABLED


def _kernel(name: str):
    """The numba dispatcher of the kernel ``name`` (numba imported if it is not yet)."""
    return kernels.compiled(getattr(kernels, name))


def _cacheable(kernel) -> bool:
    """Whether numba caches ``kernel`` on disk (False for a kernel compiled in memory:
    no locator, a read-only install without a writable cache folder)."""
    from numba.core.caching import NullCache

    return not isinstance(getattr(kernel, "_cache", None), NullCache)


def _index(kernel) -> Path | None:
    """The path of ``kernel``'s index in numba's cache (whether or not it exists)."""
    try:
        return Path(kernel._cache._cache_file._index_path)
    except AttributeError:
        return None


def load_cached(kernel) -> bool:
    """Load ``kernel``'s one signature from numba's on-disk cache if it is there, never
    compiling; True if the kernel is ready (loaded now or before)."""
    global _NO_PROBE
    kernel = kernels.compiled(kernel)
    if not kernel._can_compile:
        return True
    index = _index(kernel)
    if index is None or _NO_PROBE:
        return False
    try:
        stamp = index.stat().st_mtime
    except OSError:
        return False
    name = kernel.py_func.__name__
    if _TRIED.get(name) == stamp:  # this index did not have it
        return False
    from numba.core.compiler_lock import global_compiler_lock

    with kernels._READY_LOCK:
        if not kernel._can_compile:
            return True
        sig = kernels._signatures()[kernel]
        try:
            with global_compiler_lock:  # what numba's Dispatcher.compile does on a hit
                cres = kernel._cache.load_overload(sig, kernel.targetctx)
                if cres is not None:
                    kernel._cache_hits[sig] += 1
                    kernel.targetctx.insert_user_function(cres.entry_point, cres.fndesc,
                                                          [cres.library])
                    kernel.add_overload(cres)
        except (AttributeError, TypeError) as err:  # another numba: compile as before
            log.debug("cannot probe numba's cache (%s); kernels compile on first use", err)
            _NO_PROBE = True
            return False
        if cres is None:
            _TRIED[name] = stamp
            return False
        kernel.disable_compile()
    log.info("kernel %s loaded from numba's cache", name)
    return True


def _interpreted(kernel) -> Callable[[tuple, tuple, tuple, tuple], int]:
    """``run(head, inputs, outputs, tail)`` of ``kernel``'s interpreted twin."""
    mod = interpreted.module()
    twin = getattr(mod, kernel.py_func.__name__)  # the function itself, uncompiled

    def run(head: tuple, inputs: tuple, outputs: tuple, tail: tuple) -> int:
        t0 = time.perf_counter()
        try:
            with np.errstate(all="ignore"):
                return threads.execute(twin, head, inputs, outputs, tail, family=mod)
        except Exception as err:
            # Python raises where compiled code gives NaN (math.sqrt(-1.0), int(nan)...):
            # the compiled kernel, compiled here and now, computes the whole call again
            log.debug("interpreted %s raised %r; compiling it", kernel.py_func.__name__,
                      err)
            kernels._ready(kernel)
            return threads.execute(kernels.compiled(kernel), head, inputs, outputs, tail,
                                   family=kernels, ready=ensure)
        finally:
            _SPENT[0] += time.perf_counter() - t0

    return run


def first_call(kernel, n: int) -> Callable[[tuple, tuple, tuple, tuple], int] | None:
    """For a call of ``n`` points to ``kernel`` while it is not compiled: None once the
    kernel is ready (loaded from the cache, or compiled), or a function running the call
    interpreted.

    Small calls run interpreted until they have taken :data:`INTERPRET_BUDGET` seconds
    in all, without touching numba's machinery (what loading compiled kernels costs);
    then, and for a large call, the kernel is loaded from numba's cache. If it is not
    there, a background process compiles the kernels; small calls stay interpreted until
    theirs is cached, a large call takes turns with that process (:func:`ensure`).
    """
    with _LOCK:
        if not background_compile():
            kernels._ready(kernel)
            return None
        if n <= INTERPRET_MAX and _SPENT[0] < INTERPRET_BUDGET:
            return _interpreted(kernel)
        kernel = kernels.compiled(kernel)
        if load_cached(kernel):
            return None
        if _NO_PROBE or not _cacheable(kernel):
            kernels._ready(kernel)
            return None
        if _CHILD is None:
            _start_child()
        if n <= INTERPRET_MAX and _child_running():
            return _interpreted(kernel)
    ensure(kernel)
    return None


#: While another process compiles a kernel, the kernels to compile here meanwhile: those
#: a call of it needs next (the inverse hands points at lines to ``inverse_points``).
COMPANIONS: dict[str, tuple[str, ...]] = {"inverse": ("inverse_points",)}


def ensure(kernel) -> str:
    """Make ``kernel`` ready in this process: loaded from numba's cache, or compiled here
    (and saved there), taking turns with other processes doing the same (one lock file
    per kernel in the cache folder): while another compiles it, this one compiles a
    kernel that will be needed next (:data:`COMPANIONS`), then loads it. Returns
    ``"ready"``, ``"loaded"`` or ``"compiled"``."""
    kernel = kernels.compiled(kernel)
    if not kernel._can_compile:
        return "ready"
    if load_cached(kernel):
        return "loaded"
    if _NO_PROBE or not _cacheable(kernel):
        kernels._ready(kernel)
        return "compiled"
    done = _compile_unless_busy(kernel)
    if done is not None:
        return done
    name = _name(kernel)
    for other in COMPANIONS.get(name, ()):
        _compile_unless_busy(_kernel(other))
    with _kernel_lock(kernel, wait=True):
        if load_cached(kernel):
            return "loaded"
        kernels._ready(kernel)
        return "compiled"


def _compile_unless_busy(kernel) -> str | None:
    """Load or compile ``kernel`` unless another process holds its lock (None then)."""
    with _kernel_lock(kernel, wait=False) as got:
        if not got:
            return None
        if not kernel._can_compile:
            return "ready"
        if load_cached(kernel):
            return "loaded"
        kernels._ready(kernel)
        return "compiled"


def _name(kernel) -> str:
    return next(n for n in KERNELS if _kernel(n) is kernel)


@contextmanager
def _kernel_lock(kernel, *, wait: bool) -> Iterator[bool]:
    """An exclusive lock on compiling ``kernel`` between processes (a lock file beside
    its cache index); yields False if ``wait`` is False and another process holds it.
    Where no lock file can be made (no fcntl, a read-only folder), yields True."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield True
        return
    index = _index(kernel)
    handle = None
    if index is not None:
        try:
            index.parent.mkdir(parents=True, exist_ok=True)
            handle = open(index.parent / f"wfc3gwcs-{_name(kernel)}.lock", "a+b")
        except OSError:
            handle = None
    if handle is None:
        yield True
        return
    with handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        try:
            yield True
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def _child_running() -> bool:
    return _CHILD is not None and _CHILD.poll() is None


def _start_child() -> bool:
    """Start the background process compiling every kernel into numba's cache."""
    global _CHILD, _CHILD_PID_OWNER
    env = dict(os.environ)
    env[ENV] = "0"  # the child compiles in its own process, and starts none
    # where this ``wfc3gwcs`` is importable, last on the child's path (shadowing nothing)
    root = str(Path(__file__).resolve().parents[2])
    code = (f"import sys; sys.path.append({root!r}); "
            "from wfc3gwcs.fast.warmup import warm_up; warm_up()")
    try:
        _CHILD = subprocess.Popen([sys.executable, "-c", code], env=env,
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, close_fds=True)
    except OSError as err:
        log.info("cannot start a process compiling the kernels (%s); compiling here", err)
        return False
    _CHILD_PID_OWNER = os.getpid()
    atexit.register(_stop_child)
    log.info(
        "numba's cache has no compiled wfc3gwcs kernels: compiling them in a background"
        " process (pid %d); meanwhile calls of up to %d points run them interpreted"
        " (the same results, slower a point); wfc3gwcs.warm_up() compiles them here, %s=0"
        " switches this off", _CHILD.pid, INTERPRET_MAX, ENV)
    return True


def _stop_child() -> None:
    """At exit: stop the background process if it is still compiling (no process is
    left behind; what it has finished stays in the cache)."""
    child = _CHILD
    if child is None or os.getpid() != _CHILD_PID_OWNER or child.poll() is not None:
        return
    child.terminate()
    try:
        child.wait(timeout=5)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def wait_for_background(timeout: float | None = None) -> bool:
    """Wait for the background process, if one was started; True if none is running."""
    child = _CHILD
    if child is None:
        return True
    try:
        child.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        return False
    return True


def warm_up(*, jacobian: bool = True) -> dict[str, Any]:
    """Compile (or load from numba's cache) every kernel now, in this process.

    After it, no call of this process waits for a compile or runs interpreted, and the
    kernels are in numba's on-disk cache for the next processes (where numba can cache).
    For a dask cluster: ``client.run(wfc3gwcs.warm_up)``; for a CI image or a batch
    node: ``python -c "import wfc3gwcs; wfc3gwcs.warm_up()"`` once after installing.
    Processes warming up at once on one cache share the work (each compiles what no
    other is compiling, then loads the rest). No pixel positions are involved.

    Parameters
    ----------
    jacobian : bool, optional
        Also the Jacobian kernel (pixel areas, the self-calibration). Default True.

    Returns
    -------
    dict
        For each kernel ``"loaded"`` (from the cache), ``"compiled"`` or ``"ready"``
        (already in this process), and ``"seconds"``: the wall time it took.
    """
    t0 = time.perf_counter()
    out: dict[str, Any] = {}
    names = [n for n in KERNELS if jacobian or n != "jacobian"]
    later = []
    for name in names:  # what no other process is compiling now, then the rest
        done = _compile_unless_busy(_kernel(name))
        if done is None:
            later.append(name)
        else:
            out[name] = done
    for name in later:
        out[name] = ensure(_kernel(name))
    out["seconds"] = time.perf_counter() - t0
    log.info("kernels warmed up in %.1f s: %s", out["seconds"],
             ", ".join(f"{n} {out[n]}" for n in names))
    return out
