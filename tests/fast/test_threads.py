"""The kernels called from several Python threads at once (issue 11: numba's workqueue
threading layer aborted the process there; the kernels now use no threading layer)."""

from concurrent.futures import ThreadPoolExecutor

import numpy as np

import wfc3gwcs
from wfc3gwcs.examples import example_wcs
from wfc3gwcs.fast.threads import THREAD_MIN


def test_concurrent_calls_from_python_threads_give_the_serial_results(rng):
    model = wfc3gwcs.distortion_model("F606W", 2)
    wcs = example_wcs("F606W", 2)
    n = 25_000
    assert n > THREAD_MIN  # each call is split over the kernels' own pool as well
    inputs = [(rng.uniform(0, 4095, n), rng.uniform(0, 2050, n)) for _ in range(6)]
    expected = []
    for x, y in inputs:
        X, Y = model(x, y)
        ra, dec = wcs(x, y)
        expected.append((X, Y, *model.inverse(X, Y), ra, dec, *wcs.invert(ra, dec)))

    def work(k):
        x, y = inputs[k]
        X, Y = model(x, y)
        ra, dec = wcs(x, y)
        return (X, Y, *model.inverse(X, Y), ra, dec, *wcs.invert(ra, dec))

    with ThreadPoolExecutor(max_workers=6) as pool:
        for _ in range(3):
            results = list(pool.map(work, range(len(inputs))))
            for got, want in zip(results, expected, strict=True):
                for a, b in zip(got, want, strict=True):
                    np.testing.assert_array_equal(a, b)
    # and the results are the right ones: round trips exact away from the lithographic
    # lines (astropy pixels; the real tables jump there)
    x, y = inputs[0]
    xi, yi = expected[0][2:4]
    lines = np.array([23.5 + 675.0 * k for k in range(7)]) - 0.5
    away = (np.abs(lines[:, None] - x).min(axis=0) > 0.5) & (np.abs(1140.0 - 0.5 - y) > 0.5)
    assert away.sum() > n // 2
    assert np.abs(xi - x)[away].max() < 1e-6 and np.abs(yi - y)[away].max() < 1e-6
