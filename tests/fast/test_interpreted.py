"""The interpreted kernels (issue 26) give what the compiled ones give, on every kind of
input: the same source run by the Python interpreter (``fast/interpreted.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from wfc3gwcs.fast import dispatch, kernels, threads
from wfc3gwcs.fast.interpreted import module
from wfc3gwcs.fast.pieces import EDGE_SLACK, ZONE_SLACK
from wfc3gwcs.wcs import bundled_exposure_path, wcs_from_exposure

#: one unit in the last place of a right ascension near 360 deg, in pixels (~5e-9 px):
#: the float64 floor of anything computed from the sky (the compiled kernels may fuse
#: ``a * b + c`` into one rounding, the interpreter does not)
SKY_FLOOR_PX = 2 * np.spacing(360.0) * 3600 / 0.04


@pytest.fixture(scope="module")
def wcs():
    return wcs_from_exposure(bundled_exposure_path()).wcs["SCI,1"]


def _pixels(rng):
    """Points on the chip, on and beside its lines and edges, off it, NaN and inf
    (astropy pixels)."""
    n = 600
    x = np.concatenate([rng.uniform(-0.5, 4095.5, n), [2047.5, 2048.0, 2047.5 + 1e-9,
                        -0.5, 4095.5, -0.6, 4095.6, np.nan, 10.0, np.inf, -np.inf, 1e30]])
    y = np.concatenate([rng.uniform(-0.5, 2050.5, n), [100.0, 1024.5, 1025.0, -0.5,
                        2050.5, 10.0, 10.0, 10.0, np.nan, 5.0, 5.0, 5.0]])
    return x, y


def _both(kernel, head, inputs, tail, count=2):
    out = []
    twin = getattr(module(), kernel.__name__)
    runs = (lambda outs: dispatch.run(kernel, head, inputs, outs, tail),
            lambda outs: threads.execute(twin, head, inputs, outs, tail, family=module()))
    for run in runs:
        outs = tuple(np.empty_like(inputs[0]) for _ in range(count))
        with np.errstate(all="ignore"):
            bad = run(outs)
        out.append((bad, outs))
    return out


def _same(compiled, interpreted, atol=0.0, ulps=0):
    """The same bad count, NaN at the same points, the rest within ``atol`` (pixels) or
    ``ulps`` units in the last place (sky coordinates, degrees)."""
    (bad_c, outs_c), (bad_i, outs_i) = compiled, interpreted
    assert bad_c == bad_i
    for c, i in zip(outs_c, outs_i, strict=True):
        nan = np.isnan(c)
        np.testing.assert_array_equal(nan, np.isnan(i))
        if ulps:
            np.testing.assert_array_max_ulp(i[~nan], c[~nan], maxulp=ulps)
        else:
            np.testing.assert_allclose(i, c, rtol=0, atol=atol)


@pytest.mark.parametrize("mode", [0, kernels.FORWARD_DELTA, kernels.USE_BOX])
def test_forward_to_meta_equals_the_compiled_kernel(wcs, rng, mode):
    plan = wcs._fast_plan()
    p, t, s = plan.forward()
    g, tx, ty, use = plan.dist.table_arrays()[:4]
    box = np.array([100.0, 3000.0, -0.5, 1500.0])
    x, y = _pixels(rng)
    got = _both(kernels.forward, (p, g, tx, ty, use, t, s, box, mode), (x, y), (np.nan,))
    _same(*got, atol=1e-12)
    assert np.isnan(got[1][1][0]).sum() >= 7  # the points off the chip, NaN and inf


def test_forward_to_the_sky_equals_the_compiled_kernel(wcs, rng):
    plan = wcs._fast_plan()
    p, t, s = plan.forward()
    g, tx, ty, use = plan.dist.table_arrays()[:4]
    x, y = _pixels(rng)
    got = _both(kernels.forward, (p, g, tx, ty, use, t, s, kernels.NO_BOX,
                                  kernels.FORWARD_SKY), (x, y), (np.nan,))
    _same(*got, ulps=2)  # the float64 floor of (ra, dec): ~1e-9 px


@pytest.mark.parametrize("sky", [False, True])
def test_inverse_equals_the_compiled_kernel(wcs, rng, sky):
    plan = wcs._fast_plan()
    q, p, tol, max_iter, tinv, s = plan.inverse()
    g, tx, ty, use, reach, curv = plan.dist.table_arrays()
    x, y = _pixels(rng)
    if sky:
        a, b = wcs(x, y, with_bounding_box=False)
        head = (q, p, g, tx, ty, use, reach, curv, tinv, s, kernels.NO_BOX,
                kernels.INVERSE_SKY)
    else:
        a, b = plan.dist(x, y, with_bounding_box=True)
        head = (q, p, g, tx, ty, use, reach, curv, kernels.NO_T, kernels.NO_S,
                kernels.NO_BOX, 0)
    # also the meta positions just beyond what the chip maps to, and far off
    a = np.concatenate([a, a[:5] + (1e-3 if sky else 3.0), [np.nan, np.inf]])
    b = np.concatenate([b, b[:5], [1.0, 1.0]])
    got = _both(kernels.inverse, head, (a, b), (np.nan, tol, max_iter, ZONE_SLACK,
                                                EDGE_SLACK))
    _same(*got, atol=SKY_FLOOR_PX if sky else 1e-12)


def test_jacobian_equals_the_compiled_kernel(wcs, rng):
    plan = wcs._fast_plan()
    p = plan.forward()[0]
    g, tx, ty, use = plan.dist.table_arrays()[:4]
    x, y = _pixels(rng)
    got = _both(kernels.jacobian, (p, g, tx, ty, use), (x, y), (np.nan,), count=4)
    _same(*got, atol=1e-12)
