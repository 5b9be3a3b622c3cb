"""The exact inverse: round trips, lithographic jumps, off-chip behaviour."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import wfc3gwcs
from wfc3gwcs.examples import example_model, example_solution_with_tables

MODELS = {(f, c): wfc3gwcs.distortion_model(f, c) for f in wfc3gwcs.FILTERS for c in (1, 2)}
TABLED = {c: example_model("F606W", c, tables=True) for c in (1, 2)}
X_LINES = np.array([23.5, 698.5, 1373.5, 2048.5, 2723.5, 3398.5, 4073.5]) - 0.5  # astropy
Y_LINES = {1: 911.0 - 0.5, 2: 1140.0 - 0.5}

xs = st.floats(-0.5, 4095.5, allow_nan=False)
ys = st.floats(-0.5, 2050.5, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(MODELS)), xs, ys)
def test_round_trip_every_filter_and_chip(key, x, y):
    model = MODELS[key]
    xi, yi = model.inverse(*model(x, y))
    assert abs(xi - x) < 1e-6 and abs(yi - y) < 1e-6


@settings(max_examples=300, deadline=None)
@given(st.sampled_from([1, 2]), xs, ys)
def test_round_trip_with_tables_away_from_lines(chip, x, y):
    # The synthetic tables jump by up to ~0.1 px at the lines; away from them the
    # forward map is continuous and the inverse exact.
    if np.abs(X_LINES - x).min() < 0.5 or abs(Y_LINES[chip] - y) < 0.5:
        return
    model = TABLED[chip]
    xi, yi = model.inverse(*model(x, y))
    assert abs(xi - x) < 1e-6 and abs(yi - y) < 1e-6


def test_round_trip_dense_grid_both_chips():
    y, x = np.mgrid[-0.5:2050.5:25.3, -0.5:4095.5:25.3]
    for chip in (1, 2):
        model = MODELS["F814W", chip]
        xi, yi = model.inverse(*model(x, y))
        assert np.abs(xi - x).max() < 1e-6 and np.abs(yi - y).max() < 1e-6


@pytest.mark.parametrize("chip", [1, 2])
def test_inverse_near_lines_is_defined_and_close(chip, rng):
    # Points within 0.05 px of every line: the inverse returns a point whose forward
    # image is within the local jump of the target, and never NaN or garbage.
    model = TABLED[chip]
    sol = example_solution_with_tables("F606W", chip)
    jump = 2 * np.abs(np.concatenate([sol.table_x.ravel(), sol.table_y.ravel()])).max()
    x = np.repeat(X_LINES, 40) + rng.uniform(-0.05, 0.05, X_LINES.size * 40)
    y = rng.uniform(0, 2050, x.size)
    xh = rng.uniform(0, 4095, 200)
    yh = Y_LINES[chip] + rng.uniform(-0.05, 0.05, 200)
    x, y = np.concatenate([x, xh]), np.concatenate([y, yh])
    X, Y = model(x, y)
    xi, yi = model.inverse(X, Y)
    assert np.all(np.isfinite(xi)) and np.all(np.isfinite(yi))
    assert np.hypot(xi - x, yi - y).max() < 0.05 + jump
    X2, Y2 = model(xi, yi)
    assert np.hypot(X2 - X, Y2 - Y).max() <= jump


def test_inverse_in_a_gap_returns_midpoint_on_the_line():
    # Build a table with a pure +0.1 px jump in x at the line x = 1373.5 (paper): the
    # forward map leaves a 0.1-px gap there; its inverse must land on the line.
    grid = wfc3gwcs.LithographicGrid.for_chip(1)
    tx = np.zeros(grid.shape)
    tx[:, 13:19] = 0.1  # segment 1373.5 .. 2048.5 shifted right by 0.1 px
    sol = wfc3gwcs.bundled_solution("F606W", 1).replace(table_x=tx, table_origin="fitted")
    model = wfc3gwcs.distortion_model("F606W", 1, solution=sol)
    y0 = 500.0
    left = model(1373.0 - 1e-7, y0)     # astropy: paper x = 1373.5 - 1e-7
    right = model(1373.0, y0)
    Xm = 0.5 * (left[0] + right[0])
    Ym = 0.5 * (left[1] + right[1])
    xi, yi = model.inverse(Xm, Ym)
    assert abs(xi - 1373.0) < 0.06
    assert np.isfinite(yi)


def test_far_off_chip_raises_or_fills_without_hanging():
    model = MODELS["F606W", 1]
    with pytest.raises(ValueError, match="no preimage on the chip"):
        model.inverse(1e7, -1e7)
    with pytest.raises(ValueError, match="no preimage on the chip"):
        model.inverse(np.nan, 1000.0)
    with pytest.raises(ValueError, match="no preimage"):
        model.inverse(-300.0, 1000.0)
    lenient = wfc3gwcs.distortion_model("F606W", 1, bounds_error=False)
    xi, yi = lenient.inverse(np.array([1e7, 2000.0, np.nan, -300.0]),
                             np.array([-1e7, 1200.0, 5.0, 1000.0]))
    assert np.isnan(xi[[0, 2, 3]]).all() and np.isnan(yi[[0, 2, 3]]).all()
    assert np.isfinite(xi[1]) and np.isfinite(yi[1])


@pytest.mark.parametrize("chip", [1, 2])
def test_pixel_centres_on_lines_round_trip_exactly(chip):
    # The lines run through pixel centres (paper x = 2048.5 is astropy x = 2048): with a
    # table that jumps there, the inverse must return the pixel, not its twin across the line.
    model = TABLED[chip]
    y = np.arange(0.0, 2051.0, 7.0)
    x = np.repeat(X_LINES, y.size)
    yy = np.tile(y, X_LINES.size)
    xh = np.arange(0.0, 4096.0, 11.0)
    x = np.concatenate([x, xh])
    yy = np.concatenate([yy, np.full(xh.size, Y_LINES[chip])])
    xi, yi = model.inverse(*model(x, yy))
    assert np.abs(xi - x).max() < 1e-6 and np.abs(yi - yy).max() < 1e-6


@pytest.mark.parametrize("chip", [1, 2])
def test_table_inverse_of_every_bundled_table_is_exact(chip, rng):
    # The table Newton stops by the table's curvature bound after a step inside one
    # bilinear cell: it must still be exact to the tolerance, for every real table.
    x = rng.uniform(0.0, 4096.0, 4000)
    y = rng.uniform(0.0, 2051.0, x.size)
    for name in wfc3gwcs.FILTERS:
        sol = wfc3gwcs.bundled_solution(name, chip)
        table = wfc3gwcs.LithographicTable(sol.table_x, sol.table_y, chip=chip)
        inverse = wfc3gwcs.TableInverse(table, bounds_error=False)
        dx, dy = table(x, y)
        xi, yi = inverse(x + dx, y + dy)
        ok = np.isfinite(xi)
        away = (np.abs(X_LINES[:, None] + 0.5 - x).min(axis=0) > 0.3) & (
            np.abs(Y_LINES[chip] + 0.5 - y) > 0.3)
        assert ok[away].all()
        assert np.abs(xi - x)[away].max() < 1e-9 and np.abs(yi - y)[away].max() < 1e-9


@pytest.mark.parametrize("chip", [1, 2])
def test_forward_of_inverse_is_exact_on_and_near_lines(chip, rng):
    # On a line, and 1e-9 .. 1e-3 px either side of it, forward(inverse(X)) = X to 1e-9 px
    # for the real tables (the preimage in the zone that owns the point is found).
    model = wfc3gwcs.distortion_model("F606W", chip)
    offsets = np.array([0.0, 1e-9, -1e-9, 1e-6, -1e-6, 1e-3, -1e-3])
    y = rng.uniform(0.0, 2050.0, X_LINES.size * offsets.size)
    x = np.repeat(X_LINES, offsets.size) + np.tile(offsets, X_LINES.size)
    xh = rng.uniform(0.0, 4095.0, offsets.size * 20)
    yh = Y_LINES[chip] + np.tile(offsets, 20)
    x, y = np.concatenate([x, xh]), np.concatenate([y, yh])
    X, Y = model(x, y)
    X2, Y2 = model(*model.inverse(X, Y))
    assert np.abs(X2 - X).max() < 1e-9 and np.abs(Y2 - Y).max() < 1e-9


def test_results_do_not_depend_on_the_order_of_points(rng):
    # The kernels reuse the previous point's table cell: any order gives the same numbers.
    model = wfc3gwcs.distortion_model("F814W", 2)
    y, x = np.mgrid[-0.5:2050.5:3.7, -0.5:4095.5:3.7]
    x, y = x.ravel(), y.ravel()
    order = rng.permutation(x.size)
    X, Y = model(x, y)
    Xs, Ys = model(x[order], y[order])
    np.testing.assert_array_equal(Xs, X[order])
    np.testing.assert_array_equal(Ys, Y[order])
    xi, yi = model.inverse(X, Y)
    xs, ys = model.inverse(X[order], Y[order])
    np.testing.assert_array_equal(xs, xi[order])
    np.testing.assert_array_equal(ys, yi[order])
