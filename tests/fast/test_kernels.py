"""The compiled kernels themselves (issue 13): one signature each, and the series used near
the tangent point equal to the general (de)projection formulas."""

import math

import numpy as np
import pytest
from numba import njit

import wfc3gwcs
from wfc3gwcs.examples import example_wcs
from wfc3gwcs.fast import kernels, threads

# the test functions below compile the kernels' helpers into their own: numba must see the
# helpers' dispatchers (made when the first kernel loads or compiles, issue 26)
kernels.load_numba()

#: degrees per pixel of the meta frame (39.773 mas)
PX_DEG = 0.039773 / 3600.0


@njit
def _forward_both(s, xi, eta, near_a, near_d, far, gen_a, gen_d):
    for i in range(xi.size):
        near_a[i], near_d[i], far[i] = kernels._tan_to_sky_near(s, xi[i], eta[i])
        gen_a[i], gen_d[i] = kernels._tan_to_sky(s, xi[i], eta[i])


@njit
def _inverse_both(s, tinv, a, d, near_x, near_y, far, gen_x, gen_y):
    for i in range(a.size):
        near_x[i], near_y[i], far[i] = kernels._sky_to_meta_near(s, tinv, a[i], d[i])
        gen_x[i], gen_y[i] = kernels._sky_to_tan(s, a[i], d[i])


#: meta -> tangent as the identity: the near deprojection then gives (xi, eta) themselves
IDENTITY_T = np.array([0.0, 0.0, 1.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0])


TANGENT_POINTS = [(10.0, 20.0), (359.9999, -45.0), (0.0001, 5.0), (180.0, 89.9),
                  (50.0, -89.999), (123.0, 0.0), (271.3, -63.2)]


@pytest.mark.parametrize(("ra0", "dec0"), TANGENT_POINTS)
def test_sky_series_near_the_tangent_point_equal_the_general_formulas(ra0, dec0, rng):
    s = kernels.sky_params(1.0 / 3600.0, 1.0 / 3600.0, ra0, dec0, 180.0)
    n = 20000
    # standard coordinates (arcsec) out to 0.05 deg (a WFC3 chip: ~0.02 deg), then far
    # beyond the series' region (up to 3 deg) where the general formulas must be used
    xi = np.concatenate([rng.uniform(-180, 180, n), rng.uniform(-1e4, 1e4, n)])
    eta = np.concatenate([rng.uniform(-180, 180, n), rng.uniform(-1e4, 1e4, n)])
    out = [np.empty(2 * n) for _ in range(4)]
    far = np.empty(2 * n, dtype=np.bool_)
    _forward_both(s, xi, eta, out[0], out[1], far, out[2], out[3])
    near_a, near_d, gen_a, gen_d = out
    # on a chip the series serve every point, except near a pole (where right ascensions
    # spread: the general formulas there)
    assert far[:n].any() == (abs(dec0) > 80.0)
    assert far[n:].sum() > n // 2
    # what is not flagged is within the region (|x|, |y| <~ NEAR: a radius of sqrt(2) NEAR)
    assert np.all(far[n:] | (np.hypot(xi[n:], eta[n:]) < 1.5 * kernels.NEAR * 206265))
    use = ~far
    dra = ((near_a - gen_a + 180.0) % 360.0 - 180.0) * np.cos(np.radians(gen_d))
    sep = np.hypot(dra, near_d - gen_d)[use] / PX_DEG
    assert sep.max() < 1e-8  # px; the float64 rounding of degrees near 360 is ~6e-9 px
    assert np.all((near_a[use] >= 0.0) & (near_a[use] < 360.0))

    # and back: the series from (ra, dec) against the general deprojection
    back = [np.empty(2 * n) for _ in range(4)]
    far_b = np.empty(2 * n, dtype=np.bool_)
    _inverse_both(s, kernels.tan_inverse_params(IDENTITY_T, s), gen_a, gen_d, back[0],
                  back[1], far_b, back[2], back[3])
    assert far_b[:n].any() == (abs(dec0) > 80.0)
    use = ~far_b
    dx = np.hypot(back[0] - back[2], back[1] - back[3])[use] * (1.0 / 3600.0) / PX_DEG
    assert dx.max() < 1e-8
    # the general formulas themselves invert each other
    assert np.max(np.hypot(back[2] - xi, back[3] - eta)[:n]) / 3600.0 / PX_DEG < 1e-8


def test_series_flag_points_beyond_their_region():
    s = kernels.sky_params(1.0, 1.0, 10.0, 20.0, 180.0)
    lim = math.degrees(kernels.NEAR)
    xi = np.array([0.0, 0.5 * lim, 1.5 * lim, 0.0, 30.0])
    eta = np.array([0.0, 0.0, 0.0, -1.5 * lim, 80.0])
    out = [np.empty(5) for _ in range(4)]
    far = np.empty(5, dtype=np.bool_)
    _forward_both(s, xi, eta, out[0], out[1], far, out[2], out[3])
    assert far.tolist() == [False, False, True, True, True]


def test_each_kernel_is_compiled_for_one_signature():
    model = wfc3gwcs.distortion_model("F606W", 2)
    w = example_wcs()
    x = np.linspace(10.0, 4000.0, 50)
    y = np.linspace(20.0, 2000.0, 50)
    ro_x, ro_y = np.broadcast_to(x, x.shape), np.broadcast_to(y, y.shape)
    assert not ro_x.flags.writeable
    for args in [(x, y), (ro_x, ro_y), (100.0, 200.0), (x[::2], y[::2])]:
        X, Y = model(*args)
        model.inverse(X, Y)
        ra, dec = w(*args)
        w.invert(ra, dec)
    np.testing.assert_array_equal(model(ro_x, ro_y)[0], model(x, y)[0])
    assert len(kernels.forward.signatures) == 1
    assert len(kernels.inverse.signatures) == 1
    assert len(kernels.inverse_points.signatures) <= 1  # compiled only when needed


def test_a_call_that_does_not_convert_is_refused_not_compiled():
    kernels._ready(kernels.forward)
    x32 = np.zeros(3, dtype=np.float32)
    p = np.zeros(kernels.N_PARAMS)
    grid = kernels.unbounded_grid()
    table = np.zeros((1, 1))
    with pytest.raises(TypeError):
        kernels.forward(p, grid, table, table, False, kernels.NO_T, kernels.NO_S,
                        kernels.NO_BOX, 0, x32, x32, np.empty(3), np.empty(3), np.nan)
    assert len(kernels.forward.signatures) == 1


def test_strided_inputs_give_the_contiguous_results():
    """1-D inputs of any stride go to the kernels as they are (not copied first)."""
    model = wfc3gwcs.distortion_model("F555W", 1)
    w = example_wcs("F555W", 1)
    x = np.linspace(3.0, 4090.0, 3 * 9000)
    y = np.linspace(2.0, 2045.0, 3 * 9000)
    xs, ys = x[::3], y[::3]  # > THREAD_MIN points: split over the pool as well
    assert not xs.flags.c_contiguous
    X, Y = model(xs, ys)
    Xc, Yc = model(xs.copy(), ys.copy())
    np.testing.assert_array_equal(X, Xc)
    np.testing.assert_array_equal(Y, Yc)
    ra, dec = w(xs, ys)
    rc, dc = w(xs.copy(), ys.copy())
    np.testing.assert_array_equal(ra, rc)
    np.testing.assert_array_equal(dec, dc)
    back = w.invert(np.repeat(ra, 2)[::2], np.repeat(dec, 2)[::2])
    np.testing.assert_array_equal(back[0], w.invert(ra, dec)[0])
    assert np.max(np.abs(back[0] - xs)) < 1e-6
    u, v = model.inverse(np.repeat(X, 2)[::2], np.repeat(Y, 2)[::2])
    assert np.max(np.hypot(u - xs, v - ys)) < 1e-6


@njit
def _cells_both(g, v, axis, own_z, own_i, scan_z, scan_i):
    gf, gi, ax, ay = kernels._grid(g)
    a = ax if axis == 0 else ay
    for k in range(v.size):
        own_z[k], own_i[k] = kernels._own_cell(gf, gi, a, v[k])
        scan_z[k] = kernels._zone(gf, gi, a, v[k])
        scan_i[k] = kernels._interval(gf, gi, a, scan_z[k], v[k])


@pytest.mark.parametrize("chip", [1, 2])
def test_cell_bucket_lookup_equals_zone_then_interval(chip, rng):
    # the one-comparison lookup of a point's cell and the zone-then-interval arithmetic
    # agree everywhere: at every node and line, one ulp either side, and at random
    grid = wfc3gwcs.distortion_model("F814W", chip).table.grid
    g = grid.kernel_arrays
    for axis, (edges, nodes) in enumerate([(grid.x_edges, grid.x_nodes),
                                           (grid.y_edges, grid.y_nodes)]):
        marks = np.concatenate([np.asarray(edges, float), np.asarray(nodes, float)])
        v = np.concatenate([marks, np.nextafter(marks, np.inf), np.nextafter(marks, -np.inf),
                            rng.uniform(edges[0] - 50, edges[-1] + 50, 200_000),
                            [-1e9, 1e9]])
        out = [np.empty(v.size, dtype=np.int64) for _ in range(4)]
        _cells_both(g, v, axis, *out)
        np.testing.assert_array_equal(out[0], out[2])
        np.testing.assert_array_equal(out[1], out[3])


def test_a_grid_too_fine_for_the_cell_buckets_is_refused_by_name():
    # a zone 1e-9 px wide would need 8e12 buckets: refused, naming the two positions
    grid = wfc3gwcs.models.LithographicGrid(
        x_edges=np.array([0.0, 100.0, 100.0 + 1e-9, 4096.0]), x_cells=np.array([1, 1, 2]),
        y_edges=np.array([0.0, 2051.0]), y_cells=np.array([2]))
    with pytest.raises(ValueError, match=r"100\.0.* px apart"):
        kernels.grid_arrays(grid)


def test_points_left_to_the_per_point_kernel_all_come_back(monkeypatch):
    # 30000 points on a lithographic line all go to inverse_points; with room for one
    # chunk of them at a time the inverse stops and resumes 15 times: the same numbers,
    # and each point's own position back
    model = wfc3gwcs.distortion_model("F775W", 2)
    y = np.linspace(1.0, 2049.0, 30000)
    x = np.full_like(y, 23.5 - 0.5 + 675.0)  # astropy pixels, on the line x = 698.5
    X, Y = model(x, y)
    xi, yi = model.inverse(X, Y)
    monkeypatch.setattr(threads, "PENDING", kernels.CHUNK)
    xj, yj = model.inverse(X, Y)
    np.testing.assert_array_equal(xi, xj)
    np.testing.assert_array_equal(yi, yj)
    assert np.max(np.abs(xi - x)) < 1e-6 and np.max(np.abs(yi - y)) < 1e-6


def test_a_native_pole_longitude_other_than_180_deg_matches_gwcs(rng):
    # no WFC3 header has one; the kernels then use the general (de)projection formulas,
    # and the inverse takes every point through inverse_points
    from astropy.modeling.rotations import RotateNative2Celestial
    from gwcs import WCS

    w = example_wcs()
    rot = [m for m in w.pipeline[-2].transform.traverse_postorder()
           if isinstance(m, RotateNative2Celestial)]
    assert len(rot) == 1
    rot[0].lon_pole = 170.0
    x, y = rng.uniform(0.0, 4095.0, 5000), rng.uniform(0.0, 2050.0, 5000)
    ra, dec = w(x, y)
    ra_g, dec_g = WCS.__call__(w, x, y)
    assert np.max(np.abs(ra - ra_g) * np.cos(np.radians(dec_g))) < 1e-8 * PX_DEG
    assert np.max(np.abs(dec - dec_g)) < 1e-8 * PX_DEG
    xi, yi = w.invert(ra, dec)
    xg, yg = WCS.invert(w, ra, dec)
    assert np.max(np.abs(xi - xg)) < 1e-8 and np.max(np.abs(yi - yg)) < 1e-8
    assert np.max(np.abs(xi - x)) < 1e-8 and np.max(np.abs(yi - y)) < 1e-8


def _pending_and_outputs(w, x, y):
    """Run the branch-free inverse kernel on the sky positions of (x, y): its outputs,
    the indices it leaves to the per-point kernel, and that kernel's outputs for all."""
    from wfc3gwcs.fast.pieces import EDGE_SLACK, ZONE_SLACK

    plan = w._fast_plan()
    q, p, tol, max_iter, tinv, s = plan.inverse()
    g, tx, ty, use_table, reach, curv = plan.dist.table_arrays()
    ra, dec = w(x, y)
    head = (q, p, g, tx, ty, use_table, reach, curv, tinv, s, kernels.NO_BOX,
            kernels.INVERSE_SKY, ra, dec)
    tail = (np.nan, tol, max_iter, ZONE_SLACK, EDGE_SLACK)
    out_x, out_y = np.empty_like(ra), np.empty_like(dec)
    pending = np.empty(threads.PENDING, dtype=np.int64)
    kernels._ready(kernels.inverse)
    kernels._ready(kernels.inverse_points)
    start, left = 0, []
    while start < ra.size:
        _, npend, start = kernels.inverse(*head, out_x, out_y, *tail, pending, start)
        left += pending[:npend].tolist()
    slow_x, slow_y = np.empty_like(ra), np.empty_like(dec)
    kernels.inverse_points(*head, np.arange(ra.size), slow_x, slow_y, *tail)
    return out_x, out_y, np.array(left, dtype=int), slow_x, slow_y, reach


@pytest.mark.parametrize(("filter", "chip"), [("F606W", 1), ("F225W", 2), ("F850LP", 2)])
def test_branch_free_inverse_passes_take_the_points_away_from_lines(filter, chip):
    """The seed, the one Newton step of the polynomial and the table's cell step accept
    the points farther than 2 px from a line (from the sky, the series): at most 0.1% are
    left to the per-point kernel (measured: 0 for these chip 2 solutions; 189 of 680064 for
    F606W chip 1, where the table is steep enough that its cell step's error bound is not
    met). The per-point kernel would give the same numbers, slowly, so only this count
    shows the fast passes at work."""
    from wfc3gwcs.models.lithographic import X_LINES, Y_LINE

    w = example_wcs(filter, chip)
    assert w._fast_plan().dist.table_arrays()[3]  # use_table
    y, x = np.mgrid[3.0:2048.0:3.7, 3.0:4093.0:3.3]
    paper_x, paper_y = x + 0.5, y + 0.5
    far = (np.min(np.abs(paper_x[..., None] - np.array(X_LINES)), axis=-1) > 2.0) & (
        np.abs(paper_y - Y_LINE[chip]) > 2.0)
    x, y = x[far], y[far]
    out_x, out_y, left, _, _, _ = _pending_and_outputs(w, x, y)
    assert len(left) <= 1e-3 * x.size
    done = np.ones(x.size, dtype=bool)
    done[left] = False
    assert np.max(np.hypot(out_x - x, out_y - y)[done]) < 1e-6


@pytest.mark.parametrize("chip", [1, 2])
def test_points_within_reach_of_a_line_their_zone_owns_stay_in_the_fast_passes(chip, rng):
    """Within ``reach`` of a line, a table-corrected position (u, v) on the side of the
    zone that owns the line (right of an x line, below the y line) is solved in its cell
    by the branch-free passes: the per-point kernel tries that zone first and finds the
    same preimage. On the other side every point is left to the per-point kernel (the
    owner's preimage, if any, wins). Both give the per-point kernel's numbers."""
    from wfc3gwcs.models.lithographic import X_LINES, Y_LINE

    w = example_wcs("F606W", chip)
    table = wfc3gwcs.distortion_model("F606W", chip).table
    # detector points whose corrected positions fall on both sides of every line
    xl = np.repeat(np.array(X_LINES) - 0.5, 300) + rng.uniform(-0.3, 0.3, 300 * len(X_LINES))
    yl = rng.uniform(200.0, 1800.0, xl.size)
    xh = rng.uniform(100.0, 4000.0, 600)
    yh = Y_LINE[chip] - 0.5 + rng.uniform(-0.3, 0.3, xh.size)
    x, y = np.concatenate([xl, xh]), np.concatenate([yl, yh])
    dxt, dyt = table(x + 0.5, y + 0.5)
    u, v = x + 0.5 + dxt, y + 0.5 + dyt  # paper
    out_x, out_y, left, slow_x, slow_y, reach = _pending_and_outputs(w, x, y)
    # signed distance of (u, v) to its nearest line, > 0 on the owner's side
    lines = np.array(X_LINES)
    to_x = u - lines[np.argmin(np.abs(u[:, None] - lines), axis=1)]
    du = np.where(np.arange(x.size) < xl.size, to_x, Y_LINE[chip] - v)
    pending = np.zeros(x.size, dtype=bool)
    pending[left] = True
    owner = (du > 1e-6) & (du < reach)
    other = (du < 0) & (du > -reach)
    assert owner.sum() > 500 and other.sum() > 500
    assert pending[other].all()
    assert pending[owner].mean() < 0.05  # (a preimage across a node or the line: per point)
    fast = ~pending
    assert np.abs(out_x - slow_x)[fast].max() < 1e-9
    assert np.abs(out_y - slow_y)[fast].max() < 1e-9
    # (not always (x, y) itself: in an overlap of two zones the owner's preimage wins)


@pytest.mark.parametrize(("filter", "chip"), [("F775W", 1), ("F390W", 2), ("F606W", 1)])
def test_the_fast_passes_agree_with_the_per_point_kernel_at_lines_and_edges(filter, chip):
    """Pixels on, and 1e-9 and 0.25 px beside, every line, on the chip's edges and at its
    corners: every point the branch-free passes solve or fill gets the per-point kernel's
    answer (near a line a preimage off the chip is not the owner's to take: the per-point
    kernel then tries the other zone)."""
    from wfc3gwcs.models.lithographic import X_LINES, Y_LINE

    w = example_wcs(filter, chip)
    beside = np.array([-0.25, -1e-9, 0.0, 1e-9, 0.25])
    xs = np.concatenate([(np.array(X_LINES)[:, None] - 0.5 + beside).ravel(),
                         [-0.5, -0.5 + 1e-9, 2000.0, 4095.5 - 1e-9, 4095.5]])
    ys = np.concatenate([Y_LINE[chip] - 0.5 + beside,
                         [-0.5, -0.5 + 1e-9, 500.0, 2050.5 - 1e-9, 2050.5]])
    x, y = (a.ravel() for a in np.meshgrid(xs, ys))
    out_x, out_y, left, slow_x, slow_y, _ = _pending_and_outputs(w, x, y)
    fast = np.ones(x.size, dtype=bool)
    fast[left] = False
    assert fast.sum() > 50  # (most of the rest: within reach of a line on its far side)
    np.testing.assert_array_equal(np.isnan(out_x[fast]), np.isnan(slow_x[fast]))
    ok = fast & np.isfinite(slow_x)
    assert np.abs(out_x - slow_x)[ok].max() < 1e-9
    assert np.abs(out_y - slow_y)[ok].max() < 1e-9


def _shifted_zone_solution(shift):
    """F606W chip 1 with a table that is ``shift`` px in x on the zone 1373.5 .. 2048.5
    (paper), 0.2 px in the first column, 0 elsewhere, and 0 in y."""
    grid = wfc3gwcs.LithographicGrid.for_chip(1)
    tx = np.zeros(grid.shape)
    tx[:, 13:19] = shift
    tx[:, 0] = 0.2
    return wfc3gwcs.bundled_solution("F606W", 1).replace(
        table_x=tx, table_y=np.zeros(grid.shape), table_origin="fitted")


def test_in_an_overlap_the_owner_wins_also_near_the_line():
    # The zone right of x = 1373.5 (paper), which owns the line, shifted 0.05 px left: the
    # corrected positions 0.05 px left of the line have two preimages, the owner's wins
    # (0.05 px right of them: per point), as right of the line (the branch-free passes).
    sol = _shifted_zone_solution(-0.05)
    model = wfc3gwcs.distortion_model("F606W", 1, solution=sol)
    table = model.table
    u = 1373.5 + np.concatenate([-np.linspace(0.001, 0.049, 49), np.linspace(0.0, 0.5, 51)])
    v = np.full(u.size, 500.0)
    inverse = wfc3gwcs.TableInverse(table, bounds_error=False)
    x, y = inverse(u, v)
    np.testing.assert_allclose(x, u + 0.05, atol=1e-9)
    np.testing.assert_allclose(y, v, atol=1e-9)


@njit
def _seed_at(q, p, xc, yc, out_u, out_v):
    for i in range(xc.size):
        out_u[i], out_v[i] = kernels._poly_seed(q, p, xc[i], yc[i])


def test_the_kernel_evaluates_the_seed_in_its_layout(rng):
    """``q[SEED_AT:]`` holds c_ij, i then j, i + j <= SEED_DEGREE, x then y."""
    d, n = kernels.SEED_DEGREE, kernels.N_SEED
    powers = [(i, j) for i in range(d + 1) for j in range(d + 1 - i)]
    assert len(powers) == n
    q = np.concatenate([np.zeros(kernels.SEED_AT), rng.normal(size=2 * n)])
    p = wfc3gwcs.distortion_model("F606W", 1).forward_params()
    xc, yc = rng.uniform(-50, 4150, 1000), rng.uniform(-50, 2100, 1000)
    u, v = np.empty_like(xc), np.empty_like(yc)
    _seed_at(q, p, xc, yc, u, v)
    S, T = (xc + p[2]) * p[4], (yc + p[3]) * p[5]
    c = q[kernels.SEED_AT:]
    eu = xc + sum(c[k] * S**i * T**j for k, (i, j) in enumerate(powers))
    ev = yc + sum(c[n + k] * S**i * T**j for k, (i, j) in enumerate(powers))
    np.testing.assert_allclose(u, eu, rtol=0, atol=1e-9)
    np.testing.assert_allclose(v, ev, rtol=0, atol=1e-9)


def test_the_kernels_assign_no_slices():
    # ``a[i:j] = b[i:j]`` in a numba kernel brings numba's shape-mismatch error, whose
    # message formatting took 2 s of the inverse's first compile (issue 13): the kernels
    # copy element by element instead
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(kernels))
    compiled = {obj.py_func.__name__ for obj in vars(kernels).values()
                if hasattr(obj, "py_func")}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name in compiled:
            for sub in ast.walk(node):
                targets = (sub.targets if isinstance(sub, ast.Assign)
                           else [sub.target] if isinstance(sub, ast.AugAssign) else [])
                found += [f"{node.name} line {sub.lineno}" for t in targets
                          if isinstance(t, ast.Subscript) and isinstance(t.slice, ast.Slice)]
    assert len(compiled) > 20  # the helpers and kernels were found
    assert found == []
