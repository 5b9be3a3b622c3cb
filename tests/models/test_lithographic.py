"""Look-up-table geometry (Sect. 3), interpolation, discontinuities and fitting."""

import numpy as np
import pytest
from astropy.modeling.models import Identity

from wfc3gwcs.examples import example_table
from wfc3gwcs.models import LithographicGrid, LithographicTable, fit_table

LINES = [23.5, 698.5, 1373.5, 2048.5, 2723.5, 3398.5, 4073.5]


@pytest.mark.parametrize("chip", [1, 2])
def test_grid_counts_and_shape(chip):
    grid = LithographicGrid.for_chip(chip)
    assert grid.shape == (18, 38)
    assert grid.x_nodes.size == 38 and grid.y_nodes.size == 18
    assert np.all(np.diff(grid.x_nodes) >= 0) and np.all(np.diff(grid.y_nodes) >= 0)


def test_x_lines_and_strip_widths():
    grid = LithographicGrid.for_chip(1)
    assert list(grid.x_edges[1:-1]) == LINES
    assert grid.x_edges[1] - grid.x_edges[0] == 23.5  # left strip
    assert grid.x_edges[-1] - grid.x_edges[-2] == 22.5  # right strip, by the same lines
    assert set(np.diff(grid.x_edges[1:-1])) == {675.0}


def test_x_nodes_of_a_segment_move_to_the_lines():
    nodes = LithographicGrid.for_chip(1).x_nodes
    seg = nodes[1:7]  # first 675-px segment, 23.5 .. 698.5, six 112.5-px cells
    expected = [23.5, 23.5 + 1.5 * 112.5, 23.5 + 2.5 * 112.5, 23.5 + 3.5 * 112.5,
                23.5 + 4.5 * 112.5, 698.5]
    np.testing.assert_array_equal(seg, expected)
    assert nodes[0] == 0.0 and nodes[-1] == 4096.0  # strips: the detector-edge columns
    # every segment starts and ends on a line
    for k in range(6):
        assert nodes[1 + 6 * k] == LINES[k] and nodes[6 + 6 * k] == LINES[k + 1]


@pytest.mark.parametrize(("chip", "line", "below", "above"),
                         [(1, 911.0, (8, 113.875), (10, 114.0)),
                          (2, 1140.0, (10, 114.0), (8, 113.875))])
def test_y_nodes(chip, line, below, above):
    grid = LithographicGrid.for_chip(chip)
    assert list(grid.y_edges) == [0.0, line, 2051.0]
    n1, w1 = below
    n2, w2 = above
    assert line == n1 * w1 and 2051 - line == n2 * w2
    lower = grid.y_nodes[:n1]
    upper = grid.y_nodes[n1:]
    assert lower[0] == 0.0 and lower[-1] == line
    assert upper[0] == line and upper[-1] == 2051.0
    np.testing.assert_allclose(np.diff(lower[1:-1]), w1)
    np.testing.assert_allclose(lower[1], 1.5 * w1)
    np.testing.assert_allclose(upper[1], line + 1.5 * w2)


def test_table_reproduces_node_values_inside_segments():
    table = example_table(1)
    grid = table.grid
    xs, ys = np.meshgrid(grid.x_nodes, grid.y_nodes)
    # Nodes on a line belong to the zone above/right: compare with that zone's column/row.
    dx, dy = table(np.minimum(xs + 1e-9, 4096.0), np.minimum(ys + 1e-9, 2051.0))
    # Node columns 1..36 that start a segment are 1, 7, ...: the nudge keeps them in it.
    keep_cols = [c for c in range(38) if c not in (6, 12, 18, 24, 30, 36)]
    keep_rows = [r for r in range(18) if r not in (7, 17)]
    sub = np.ix_(keep_rows, keep_cols)
    np.testing.assert_allclose(dx[sub], table.table_x[sub], atol=1e-9)
    np.testing.assert_allclose(dy[sub], table.table_y[sub], atol=1e-9)


def test_continuous_across_cell_borders_inside_a_segment(rng):
    table = example_table(2, amplitude=0.05)
    # Cell borders inside the segment 698.5 .. 1373.5, any y away from the line at 1140.
    borders = 698.5 + 112.5 * np.arange(1, 6)
    y = rng.uniform(0, 1100, borders.size)
    eps = 1e-7
    left = np.array(table(borders - eps, y))
    right = np.array(table(borders + eps, y))
    np.testing.assert_allclose(left, right, atol=1e-8)


def test_jumps_at_lithographic_lines_with_no_leakage():
    grid = LithographicGrid.for_chip(1)
    tx = np.zeros(grid.shape)
    tx[:, 7:13] = 1.0  # only the segment 698.5 .. 1373.5
    table = LithographicTable(tx, np.zeros(grid.shape), grid=grid)
    y = np.linspace(0, 2051, 50)
    for x, expected in [(698.5 - 1e-9, 0.0), (698.5, 1.0), (1373.5 - 1e-9, 1.0),
                        (1373.5, 0.0), (1000.0, 1.0), (600.0, 0.0), (1400.0, 0.0)]:
        dx, dy = table(np.full_like(y, x), y)
        assert np.all(dx == expected), x
        assert np.all(dy == 0.0)


def test_y_line_is_a_discontinuity():
    grid = LithographicGrid.for_chip(1)
    ty = np.zeros(grid.shape)
    ty[8:, :] = 0.5  # rows above y = 911
    table = LithographicTable(np.zeros(grid.shape), ty, grid=grid)
    x = np.linspace(0, 4096, 40)
    # released routine: a point on the y line belongs to the zone below it
    assert np.all(table(x, np.full_like(x, 911.0))[1] == 0.0)
    assert np.all(table(x, np.full_like(x, np.nextafter(911.0, 2051)))[1] == 0.5)


def test_edge_strips_are_linear_in_y_only(rng):
    table = example_table(1, amplitude=0.05, seed=3)
    y = rng.uniform(0, 2051, 30)
    for x0, x1 in [(0.0, 23.4), (4073.5, 4096.0)]:
        a = np.array(table(np.full_like(y, x0), y))
        b = np.array(table(np.full_like(y, x1), y))
        np.testing.assert_array_equal(a, b)
    # linear in y between two nodes of the left strip
    grid = table.grid
    y0, y1 = grid.y_nodes[2], grid.y_nodes[3]
    mid = table(5.0, 0.5 * (y0 + y1))[0]
    assert mid == pytest.approx(0.5 * (table.table_x[2, 0] + table.table_x[3, 0]), abs=1e-12)


def test_off_chip_and_non_finite_raise_by_default():
    table = example_table(1)
    with pytest.raises(ValueError, match="outside the look-up table's domain"):
        table([10.0, -0.1], [10.0, 10.0])
    with pytest.raises(ValueError, match="4096"):
        table(4096.5, 10.0)
    with pytest.raises(ValueError, match="outside"):
        table(np.nan, 10.0)


def test_fill_value_when_bounds_error_is_false():
    table = LithographicTable(chip=1, bounds_error=False)
    dx, dy = table([10.0, -1.0, np.nan], [10.0, 10.0, 5.0])
    assert dx[0] == 0.0 and np.isnan(dx[1:]).all() and np.isnan(dy[1:]).all()


def test_composes_as_correction():
    table = example_table(1)
    model = Identity(2) + table
    x, y = model(100.0, 200.0)
    dx, dy = table(100.0, 200.0)
    assert (x, y) == (100.0 + dx, 200.0 + dy)


def test_rejects_bad_tables_and_grids():
    with pytest.raises(ValueError, match="shape"):
        LithographicTable(np.zeros((18, 37)))
    with pytest.raises(ValueError, match="non-finite"):
        LithographicTable(np.full((18, 38), np.inf))
    with pytest.raises(ValueError, match="strictly increasing"):
        LithographicGrid([0, 10, 5], [1, 1], [0, 1], [1])
    with pytest.raises(ValueError, match="one positive integer per zone"):
        LithographicGrid([0, 10, 20], [1], [0, 1], [1])


def test_fit_table_recovers_cell_values(rng):
    truth = example_table(2, amplitude=0.02, seed=5)
    grid = truth.grid
    n = 200_000
    x, y = rng.uniform(0, 4096, n), rng.uniform(0, 2051, n)
    rows, cols = grid.cell("y", y), grid.cell("x", x)
    noise = 0.01
    dx = truth.table_x[rows, cols] + noise * rng.standard_normal(n)
    dy = truth.table_y[rows, cols] + noise * rng.standard_normal(n)
    outliers = rng.random(n) < 0.03
    dx[outliers] += 5.0
    fit = fit_table(x, y, dx, dy, chip=2, min_stars=30)
    assert not fit.refused.any()
    assert fit.n_stars.sum() == n  # before clipping
    # after clipping (issue 11): the 3 % outliers (5 px off) are gone from the counts
    assert np.all(fit.counts <= fit.n_stars)
    assert n - fit.counts.sum() >= 0.9 * outliers.sum()
    err = fit.table.table_x - truth.table_x
    # about 290 stars per cell: median error ~ 1.25 * 0.01 / sqrt(290) = 0.0007 px
    assert np.sqrt(np.mean(err**2)) < 0.0015
    assert np.abs(fit.table.table_y - truth.table_y).max() < 0.005


def test_fit_table_refuses_sparse_cells(rng):
    x, y = rng.uniform(0, 2000, 60_000), rng.uniform(0, 2051, 60_000)
    zeros = np.zeros_like(x)
    with pytest.raises(ValueError, match="fewer than min_stars=30"):
        fit_table(x, y, zeros, zeros, chip=1)
    fit = fit_table(x, y, zeros, zeros, chip=1, allow_refused=True)
    assert fit.refused[:, -1].all()  # nothing beyond x = 2000
    assert not fit.refused[:, 1].any()
    assert np.all(fit.table.table_x[fit.refused] == 0.0)
