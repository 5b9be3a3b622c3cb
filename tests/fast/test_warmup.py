"""First calls with an empty numba cache (issue 26): answered at once by the interpreted
kernels while a background process fills the cache; ``warm_up()``; two processes warming
up at once. Each case in fresh processes with an empty ``NUMBA_CACHE_DIR`` (not timed)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

#: The small job of issue 26, first with an empty cache, then again once the background
#: process has filled it (the compiled kernels loaded): both results, and the state.
SMALL_JOB = """
import json, logging, os
import numpy as np
records = []
logging.basicConfig(level=logging.INFO)
logging.getLogger("wfc3gwcs.fast.warmup").addHandler(
    type("H", (logging.Handler,), {"emit": lambda self, r: records.append(r.getMessage())})())
import wfc3gwcs
from wfc3gwcs.fast import kernels, warmup
from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure
warmup.INTERPRET_BUDGET = 0.0  # look in the cache at once: start the background process

def job():
    w = wcs_from_exposure(bundled_exposure_path()).wcs["SCI,1"]
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-0.5, 4095.5, 1000), rng.uniform(-0.5, 2050.5, 1000)
    x[:3], y[:3] = [np.nan, 5000.0, 2047.5], [10.0, 10.0, 1024.5]  # NaN, off chip, lines
    sky = w.pixel_to_world(x, y)
    xb, yb = w.world_to_pixel(sky)
    m = wfc3gwcs.distortion_model("F606W", 1, bounds_error=False)
    X, Y = m(x, y)
    xm, ym = m.inverse(X, Y)
    return [np.asarray(v).tolist() for v in (sky.ra.deg, sky.dec.deg, xb, yb, X, Y, xm, ym)]

first = job()
compiled_then = {n: not getattr(kernels, n)._can_compile for n in warmup.KERNELS}
child = warmup._CHILD
assert warmup.wait_for_background(600)
again = job()
print(json.dumps({"first": first, "again": again, "compiled_then": compiled_then,
                  "child": child.pid if child else None,
                  "child_rc": child.returncode if child else None,
                  "compiled_now": {n: not getattr(kernels, n)._can_compile
                                   for n in ("forward", "inverse")},
                  "log": records}))
"""

WARM_UP = """
import json
import wfc3gwcs
print(json.dumps(wfc3gwcs.warm_up()))
"""


def _env(cache) -> dict:
    env = dict(os.environ)
    env["NUMBA_CACHE_DIR"] = str(cache)
    env["WFC3GWCS_BACKGROUND_COMPILE"] = "1"
    return env


def _run(code: str, cache) -> dict:
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=900, env=_env(cache))
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_first_results_with_an_empty_cache_are_those_of_the_compiled_kernels(tmp_path):
    import numpy as np

    out = _run(SMALL_JOB, tmp_path)
    # the first job ran without compiling in the process, a background process compiled
    assert out["compiled_then"] == dict.fromkeys(out["compiled_then"], False)
    assert out["child"] is not None and out["child_rc"] == 0
    assert out["compiled_now"] == {"forward": True, "inverse": True}
    assert any("background process" in line for line in out["log"])
    assert any("loaded from numba's cache" in line for line in out["log"])
    first = [np.array(v, dtype=float) for v in out["first"]]
    again = [np.array(v, dtype=float) for v in out["again"]]
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))  # NaN stays NaN
    ra, _dec, xb, yb, X, _y, xm, ym = first
    # detector -> meta and back: the same to 1e-12 px
    for a, b in zip(first[4:], again[4:], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    # on the sky: to the float64 floor of (ra, dec); from the sky to the floor's pixels
    for a, b in zip(first[:2], again[:2], strict=True):
        ok = ~np.isnan(a)
        np.testing.assert_array_max_ulp(a[ok], b[ok], maxulp=2)
    floor_px = 2 * np.spacing(360.0) * 3600 / 0.04
    for a, b in zip(first[2:4], again[2:4], strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=floor_px)
    # and correct: the NaN and the off-chip point NaN, the rest round trips
    assert np.isnan(X[:2]).all() and np.isnan(ra[:2]).all() and np.isfinite(X[2])
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-0.5, 4095.5, 1000), rng.uniform(-0.5, 2050.5, 1000)
    x[:3], y[:3] = [np.nan, 5000.0, 2047.5], [10.0, 10.0, 1024.5]
    assert np.nanmax(np.abs(xm - x)) < 1e-9 and np.nanmax(np.abs(ym - y)) < 1e-9
    assert np.nanmax(np.abs(xb - x)) < 1e-7 and np.nanmax(np.abs(yb - y)) < 1e-7
    assert not _alive(out["child"])


def test_no_background_process_is_left_behind(tmp_path):
    # a short job ends while the background process is still compiling: it is stopped
    code = """
import json
import numpy as np
import wfc3gwcs
from wfc3gwcs.fast import warmup
warmup.INTERPRET_BUDGET = 0.0  # look in the cache at once: start the background process
m = wfc3gwcs.distortion_model("F606W", 2)
m(np.array([100.0]), np.array([200.0]))
print(json.dumps({"child": warmup._CHILD.pid, "running": warmup._child_running()}))
"""
    out = _run(code, tmp_path)
    assert out["running"]
    for _ in range(100):  # reaped by the parent's exit handler, so gone at once
        if not _alive(out["child"]):
            break
        time.sleep(0.1)
    assert not _alive(out["child"])


def test_warm_up_fills_the_cache_and_two_processes_warming_at_once_both_succeed(tmp_path):
    procs = [subprocess.Popen([sys.executable, "-c", WARM_UP], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=_env(tmp_path))
             for _ in range(2)]
    outs = []
    for proc in procs:
        stdout, stderr = proc.communicate(timeout=900)
        assert proc.returncode == 0, stderr[-3000:]
        outs.append(json.loads(stdout.strip().splitlines()[-1]))
    kernels = ("forward", "inverse", "inverse_points", "jacobian")
    for out in outs:
        assert all(out[k] in ("compiled", "loaded") for k in kernels), out
    # they shared the work: each kernel compiled by one of them, loaded by the other
    for k in kernels:
        assert sorted(out[k] for out in outs) == ["compiled", "loaded"], outs
    assert any(p.name.startswith("kernels._forward-") for p in tmp_path.rglob("*.nbi"))
    # the next process loads every kernel from the cache
    nxt = _run(WARM_UP, tmp_path)
    assert {k: nxt[k] for k in kernels} == dict.fromkeys(kernels, "loaded")


def test_interpreted_calls_import_no_numba_and_start_no_process(tmp_path):
    # within the interpreted budget a job never touches numba (importing it and setting up
    # its compiler is what loading the compiled kernels costs); the budget is set beyond
    # reach here, so that the test does not depend on the machine's speed
    code = """
import json, sys
import numpy as np
import wfc3gwcs
from wfc3gwcs.fast import warmup
from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure
warmup.INTERPRET_BUDGET = float("inf")
w = wcs_from_exposure(bundled_exposure_path()).wcs["SCI,1"]
x, y = np.linspace(0, 4095, 1000), np.linspace(0, 2050, 1000)
xb, yb = w.world_to_pixel(w.pixel_to_world(x, y))
print(json.dumps({"numba": "numba" in sys.modules, "child": warmup._CHILD is not None,
                  "error": float(max(abs(xb - x).max(), abs(yb - y).max()))}))
"""
    out = _run(code, tmp_path)
    assert out == {"numba": False, "child": False, "error": out["error"]}
    assert out["error"] < 1e-7
    assert not list(tmp_path.rglob("*.nbi"))  # nothing compiled, nothing cached


def test_without_any_cache_locator_the_kernels_compile_here_and_no_process_starts(tmp_path):
    # a read-only install without a writable cache folder: numba cannot cache, so a
    # background process would be of no use; the calls still give the right numbers
    code = """
import json
import numba.core.caching as caching
impl = getattr(caching, 'CacheImpl', None) or caching._CacheImpl  # renamed in numba 0.61
impl._locator_classes = []
import numpy as np
import wfc3gwcs
from wfc3gwcs.fast import kernels, warmup
warmup.INTERPRET_BUDGET = 0.0  # look for the cache at once
m = wfc3gwcs.distortion_model("F606W", 2)
X, Y = m(np.array([100.0, 2000.0]), np.array([50.0, 1500.0]))
x, y = m.inverse(X, Y)
print(json.dumps({"child": warmup._CHILD is not None, "x": float(x[1]), "y": float(y[0]),
                  "compiled": not kernels.forward._can_compile}))
"""
    out = _run(code, tmp_path)
    assert out["child"] is False and out["compiled"] is True
    assert abs(out["x"] - 2000.0) < 1e-9 and abs(out["y"] - 50.0) < 1e-9
