"""The inverse kernel's bound of the chip's image (``_reject_box``): points outside it get
``fill`` at once, and nothing else changes (issue 25: output grids around a chip)."""

from __future__ import annotations

import numpy as np
import pytest

import wfc3gwcs
from wfc3gwcs.examples import example_wcs
from wfc3gwcs.fast import interpreted, kernels
from wfc3gwcs.fast.pieces import EDGE_SLACK


def sky_around(chip, margin: float, step: float):
    """Sky positions of a grid reaching ``margin`` px beyond the chip on each side."""
    y, x = np.mgrid[-margin:2050 + margin:step, -margin:4095 + margin:step]
    return chip(x.ravel(), y.ravel(), with_bounding_box=False)


@pytest.mark.parametrize("chip_no", [1, 2])
def test_large_calls_equal_small_ones_bit_for_bit(chip_no):
    """Calls below REJECT_MIN points never reject: in slices of 1000, the same numbers."""
    chip = example_wcs("F814W", chip_no)
    # forward of points off the chip is not defined; the sky of a wider grid instead
    grid = wfc3gwcs.output_grid(chip, padding=1500)
    ny, nx = grid.array_shape
    y, x = np.mgrid[0:ny:7.3, 0:nx:6.1]
    a, d = grid(x.ravel(), y.ravel())
    assert a.size > 50 * kernels.REJECT_MIN
    whole = chip.invert(a, d)
    sliced = [chip.invert(a[i:i + 1000], d[i:i + 1000]) for i in range(0, a.size, 1000)]
    sliced = tuple(np.concatenate([s[j] for s in sliced]) for j in range(2))
    assert np.array_equal(whole, sliced, equal_nan=True)
    finite = np.isfinite(whole[0])
    assert 0.05 < finite.mean() < 0.6  # most points off the chip, some on it


@pytest.mark.parametrize("filter", wfc3gwcs.FILTERS)
@pytest.mark.parametrize("chip_no", [1, 2])
def test_the_box_holds_the_chips_image(filter, chip_no):
    chip = example_wcs(filter, chip_no)
    plan = chip._fast_plan()
    p = plan.dist.forward_params()
    reach = plan.dist.table_arrays()[4]
    mod = interpreted.module()  # the same source, run by Python
    x_lo, x_hi, y_lo, y_hi = 0.5, 4096.5, 0.5, 2051.5
    grow = EDGE_SLACK + reach
    ok, bx0, bx1, by0, by1 = mod._reject_box(p, x_lo, x_hi, y_lo, y_hi, grow)
    assert ok
    # every corrected position of the grown chip, densely: inside the box
    v, u = np.mgrid[y_lo - grow:y_hi + grow:301j, x_lo - grow:x_hi + grow:601j]
    xc, yc = mod._poly_step(p, u, v)
    assert xc.min() > bx0 and xc.max() < bx1 and yc.min() > by0 and yc.max() < by1
    # and no wider than needed (1 px of margin)
    assert xc.min() - bx0 < 1.01 and bx1 - xc.max() < 1.01


def test_a_polynomial_folding_over_rejects_nothing():
    chip = example_wcs("F606W", 1)
    p = chip._fast_plan().dist.forward_params().copy()
    p[7] = -3000.0  # c1_0 of poly_x: d xc / du = 1 - 3000 / 2048 < 0.5
    mod = interpreted.module()
    assert mod._reject_box(p, 0.5, 4096.5, 0.5, 2051.5, 1.0)[0] is False
    p[7] = np.nan
    assert mod._reject_box(p, 0.5, 4096.5, 0.5, 2051.5, 1.0)[0] is False
