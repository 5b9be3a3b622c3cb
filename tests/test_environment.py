"""Hostile environments (issue 11): no place to cache compiled kernels."""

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
