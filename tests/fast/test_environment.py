"""Hostile environments (issue 11): no place to cache compiled kernels, or none but the
user's own (a read-only install, issue 13)."""

import os
import subprocess
import sys

SCRIPT = """
import numba.core.caching as caching
impl = getattr(caching, 'CacheImpl', None) or caching._CacheImpl  # renamed in numba 0.61
impl._locator_classes = []  # no locator: a read-only install, no HOME
import numpy as np
import wfc3gwcs
m = wfc3gwcs.distortion_model("F606W", 2)
X, Y = m(np.array([100.0, 2000.0]), np.array([50.0, 1500.0]))
x, y = m.inverse(X, Y)
assert abs(x[1] - 2000.0) < 1e-9 and abs(y[0] - 50.0) < 1e-9
print("ok")
"""


def test_import_and_run_without_any_cache_locator():
    # numba raises "cannot cache function ...: no locator available" at decoration time
    # when it has nowhere to write its cache; the kernels then compile in memory.
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.strip().endswith("ok")


READ_ONLY_SCRIPT = """
import numba.core.caching as caching
impl = getattr(caching, 'CacheImpl', None) or caching._CacheImpl  # renamed in numba 0.61
user_wide = (getattr(caching, 'UserWideCacheLocator', None)
             or caching._UserWideCacheLocator)
# what numba is left with when the installed source tree is not writable
impl._locator_classes = [user_wide]
import numpy as np
import wfc3gwcs
from wfc3gwcs.fast import kernels
m = wfc3gwcs.distortion_model("F606W", 2)
X, Y = m(np.array([100.0, 2000.0]), np.array([50.0, 1500.0]))
x, y = m.inverse(X, Y)
assert abs(x[1] - 2000.0) < 1e-9 and abs(y[0] - 50.0) < 1e-9
for k in (kernels.forward, kernels.inverse):
    s = k.stats
    print(k.py_func.__name__, sum(s.cache_hits.values()), sum(s.cache_misses.values()))
"""


def test_a_read_only_install_compiles_once_into_the_users_cache(tmp_path):
    # A read-only install: numba caches in the user's cache folder (~/.cache/numba), so
    # only the first process compiles; the next ones load the kernels from there.
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env["HOME"] = str(tmp_path)

    def run() -> dict:
        proc = subprocess.run([sys.executable, "-c", READ_ONLY_SCRIPT], capture_output=True,
                              text=True, timeout=600, env=env)
        assert proc.returncode == 0, proc.stderr[-2000:]
        lines = [line.split() for line in proc.stdout.strip().splitlines()]
        return {name: (int(hits), int(misses)) for name, hits, misses in lines}

    first = run()
    assert first == {"_forward": (0, 1), "_inverse": (0, 1)}, first
    cached = sorted(f.name for f in (tmp_path / ".cache" / "numba").rglob("*.nbi"))
    assert any(n.startswith("kernels._forward-") for n in cached), cached
    assert any(n.startswith("kernels._inverse-") for n in cached), cached
    second = run()
    assert second == {"_forward": (1, 0), "_inverse": (1, 0)}, second
