"""Self-calibration on simulated catalogs: recovery, fixed point, failure modes.

The CI configuration (SimulationConfig.small: 3 rolls x 4 dithers, 100 000 stars, ~150
measurements per table cell) runs in well under a minute on 2 cores.
"""

import dataclasses

import distributed
import numpy as np
import pytest
from astropy.table import vstack

import wfc3gwcs
from wfc3gwcs.calibration import (
    ConvergenceWarning,
    DegeneracyError,
    SimulationConfig,
    SparseCellWarning,
    compare_corrections,
    filter_offset,
    normalise_gauge,
    self_calibrate,
    simulate,
    truth_solutions,
)
from wfc3gwcs.calibration.gauge import table_projection
from wfc3gwcs.examples import example_solution_with_tables
from wfc3gwcs.models import LithographicGrid

BRIGHT = -13.0  # magnitude limit of the "bright" stars (injected sigma 0.011-0.012 px)


@pytest.fixture(scope="module")
def sim():
    return simulate(SimulationConfig.small())


@pytest.fixture(scope="module")
def result(sim):
    return self_calibrate(sim.catalogs)


@pytest.fixture(scope="module")
def tiny():
    """A sparse, fast data set for the failure modes (most cells under-populated)."""
    return simulate(SimulationConfig.small(n_stars=6000))


# ----------------------------------------------------------------- recovery


@pytest.mark.parametrize("chip", [1, 2])
def test_recovered_distortion_matches_truth(result, sim, chip):
    diff = compare_corrections(result.solutions[chip], sim.truth[chip], step=16)
    assert diff["rms_x"] <= 0.005, diff
    assert diff["rms_y"] <= 0.005, diff


def test_meta_frame_with_recovered_chip_linear_terms(result, sim):
    # Both chips in the meta frame with ONE conformal map removed: checks dx, dy, A..D.
    diff = compare_corrections([result.solutions[1], result.solutions[2]],
                               [sim.truth[1], sim.truth[2]], step=16, meta=True)
    for chip in (1, 2):
        assert diff[f"rms_x_chip{chip}"] <= 0.005, diff
        assert diff[f"rms_y_chip{chip}"] <= 0.005, diff


@pytest.mark.parametrize("chip", [1, 2])
def test_table_values_where_cells_hold_100_stars(result, sim, chip):
    well = result.counts[chip] >= 100
    assert well.sum() > 500  # most of the 684 cells
    # The truth is in the canonical gauge (tables orthogonal to the cubics); the fit keeps
    # the initial (released) tables' cubic content, so compare in the same gauge.
    sol, truth = normalise_gauge(result.solutions[chip]), sim.truth[chip]
    for name in ("table_x", "table_y"):
        err = (getattr(sol, name) - getattr(truth, name))[well]
        assert np.sqrt(np.mean(err**2)) <= 0.005, (name, np.sqrt(np.mean(err**2)))


def test_bright_star_rms_matches_injected_noise(result, sim):
    cat = vstack([c["mag", "sigma", "outlier"] for c in sim.catalogs], metadata_conflicts="silent")
    sel = (np.asarray(cat["mag"]) < BRIGHT) & ~np.asarray(cat["outlier"])
    injected = float(np.sqrt(np.mean(np.asarray(cat["sigma"])[sel] ** 2)))
    for measured in result.bright_rms(BRIGHT):
        assert abs(measured / injected - 1) <= 0.10, (measured, injected)


def test_result_is_usable_and_diagnosed(result, sim):
    assert result.converged
    chip_stage = [d for d in result.diagnostics if d.stage == "chip"]
    assert chip_stage[-1].rms_change < 2e-4
    assert chip_stage[-1].rms_x < chip_stage[0].rms_x
    assert [d.stage for d in result.diagnostics].count("linear") >= 1
    for chip, sol in result.solutions.items():
        assert sol.table_origin == "fitted"
        assert sol.a[0] == 0.0 and sol.a[1] == 0.0
        assert result.counts[chip].shape == (18, 38)
        # counts are after clipping: never more than the stars in the cell (refused cells:
        # fewer than min_stars before clipping, so fewer after it too).
        assert np.all(result.counts[chip][result.refused[chip]] < 30)
        model = wfc3gwcs.distortion_model("F606W", chip, solution=sol)
        X, Y = model([100.0, 2047.5], [100.0, 1023.5])
        xi, yi = model.inverse(X, Y)
        np.testing.assert_allclose([xi, yi], [[100.0, 2047.5], [100.0, 1023.5]], atol=1e-6)
    assert len(result.transforms) == len(sim.catalogs)  # one joint map per exposure
    assert set(result.master.colnames) == {"star", "X", "Y", "n"}
    assert np.all(result.master["n"] >= 3)


def test_rotations_of_the_exposures_are_recovered(result, sim):
    # The per-exposure maps take the frames to the first exposure: their rotations must
    # differ by the simulated roll differences.
    rot = np.asarray(result.transforms["rotation"])
    true = np.array([e["roll"] for e in sim.exposures])
    d = (rot - rot[0]) - (true - true[0])
    np.testing.assert_allclose((d + 180) % 360 - 180, 0, atol=0.01)


# ----------------------------------------------------------------- fixed point


# The paper's chip[2]-to-chip[1] terms are not exactly conformal (F606W: A - D = -0.004,
# B + C = -0.004 px): a self-calibration of chip[2] on its own (Sect. 2) makes chip[2]'s frame
# conformal with the sky, so that skew (< 0.003 px at the chip corners) moves from Table 3
# into chip[2]'s b_1, b_2 and the fitted chip[2]-to-chip[1] terms take it back out. The map
# into the meta frame is unchanged. Chip[2] on its own is therefore compared modulo an
# affine map.
REMOVE = {1: "conformal", 2: "affine"}


def test_released_solution_is_a_fixed_point_noiseless():
    # Truth = the bundled released solution (real tables, polynomial at the table-corrected
    # position), no noise: starting from it, the iteration must stay there (tables,
    # polynomial and chip[2] terms) to < 0.001 px everywhere.
    cfg = SimulationConfig.small(n_stars=40000, table_amplitude=0.0).noiseless()
    sim = simulate(cfg)
    released = {c: wfc3gwcs.bundled_solution("F606W", c) for c in (1, 2)}
    assert all(sim.truth[c] == released[c] for c in (1, 2))
    assert all(s.table_origin == "released" and s.table_x.any() for s in released.values())
    res = self_calibrate(sim.catalogs, initial=released, min_stars=10)
    for chip in (1, 2):
        diff = compare_corrections(res.solutions[chip], released[chip], step=16,
                                   remove=REMOVE[chip])
        assert max(diff["max_x"], diff["max_y"]) < 0.001, diff
    meta = compare_corrections([res.solutions[1], res.solutions[2]],
                               [released[1], released[2]], step=16, meta=True)
    assert max(meta["max_x"], meta["max_y"]) < 0.001, meta


def test_paper_solution_is_a_fixed_point_noiseless():
    # The paper's printed numbers (zero tables), evaluated in the released form, too.
    cfg = SimulationConfig.small(n_stars=40000, table_amplitude=0.0, source="paper")
    sim = simulate(cfg.noiseless())
    assert not sim.truth[1].table_x.any()
    res = self_calibrate(sim.catalogs, initial=sim.truth, min_stars=10)
    for chip in (1, 2):
        diff = compare_corrections(res.solutions[chip], sim.truth[chip], step=16,
                                   remove=REMOVE[chip])
        assert max(diff["max_x"], diff["max_y"]) < 0.001, diff
    meta = compare_corrections([res.solutions[1], res.solutions[2]],
                               [sim.truth[1], sim.truth[2]], step=16, meta=True)
    assert max(meta["max_x"], meta["max_y"]) < 0.001, meta


def test_paper_polynomial_is_a_fixed_point_with_noise():
    # With noise the polynomial alone (the paper's first stage) moves by < 0.001 px rms.
    sim = simulate(SimulationConfig.small(n_stars=40000, table_amplitude=0.0))
    bundled = {c: wfc3gwcs.bundled_solution("F606W", c) for c in (1, 2)}
    res = self_calibrate(sim.catalogs, initial=bundled, fit_tables=False)
    for chip in (1, 2):
        diff = compare_corrections(res.solutions[chip], bundled[chip], step=16,
                                   remove=REMOVE[chip])
        assert max(diff["rms_x"], diff["rms_y"]) < 0.001, diff
    meta = compare_corrections([res.solutions[1], res.solutions[2]],
                               [bundled[1], bundled[2]], step=16, meta=True)
    assert max(meta["rms_x"], meta["rms_y"]) < 0.001, meta


# ----------------------------------------------------------------- failure modes


def test_too_few_exposures(tiny):
    with pytest.raises(DegeneracyError, match="at least 3"):
        self_calibrate(tiny.catalogs[:2])


def test_single_roll_is_degenerate(tiny):
    one_roll = [c for c in tiny.catalogs if c.meta["exposure"].startswith("roll0")]
    with pytest.raises(DegeneracyError, match="roll angle"):
        self_calibrate(one_roll, min_stars=5)


def test_no_dithers_is_degenerate():
    sim = simulate(SimulationConfig.small(n_stars=6000, rolls=(0.0,), dither=0.0,
                                          dither_jitter=2.0))
    chip1 = [c[c["chip"] == 1] for c in sim.catalogs]
    with pytest.raises(DegeneracyError, match="pointings span"):
        self_calibrate(chip1, fix_skew=True)


def test_disconnected_exposure(tiny):
    cats = [c.copy() for c in tiny.catalogs]
    cats[3]["star"] += 10**7
    with pytest.raises(DegeneracyError, match="share fewer"):
        self_calibrate(cats)


def test_sparse_cells_and_non_convergence_warn(tiny):
    with pytest.warns(SparseCellWarning, match="min_stars") as sparse, \
            pytest.warns(ConvergenceWarning, match="did not converge"):
        res = self_calibrate(tiny.catalogs, max_iterations=2, linear_iterations=1,
                             scheduler="sync", min_stars=12)
    assert all(res.refused[c].any() for c in (1, 2))
    assert not res.converged
    # One warning, with the final counts (those of res.refused).
    messages = [str(w.message) for w in sparse if w.category is SparseCellWarning]
    assert len(messages) == 1
    final = {c: int(res.refused[c].sum()) for c in (1, 2)}
    assert messages[0].startswith(f"{final} cell(s)"), (messages, final)
    assert res.diagnostics[0].stage == "chip"
    assert all(0 < n < 684 for n in final.values())


def test_mismatched_filters(tiny):
    cats = [c.copy() for c in tiny.catalogs]
    cats[1].meta["filter"] = "F814W"
    with pytest.raises(ValueError, match="mix filters"):
        self_calibrate(cats)
    wrong = {c: wfc3gwcs.bundled_solution("F814W", c) for c in (1, 2)}
    with pytest.raises(ValueError, match="mix filters"):
        self_calibrate(tiny.catalogs, initial=wrong)


def test_bad_catalogs(tiny):
    cats = [c.copy() for c in tiny.catalogs]
    cats[0].remove_column("star")
    with pytest.raises(ValueError, match="star"):
        self_calibrate(cats)
    cats = [c.copy() for c in tiny.catalogs]
    with pytest.raises(ValueError, match="off the chip"):
        self_calibrate(cats, origin="1")  # FITS positions 0.5 px lower: some fall off


# ----------------------------------------------------------------- schedulers, gauge, simulator


def test_schedulers_agree(tiny):
    kw = dict(max_iterations=2, linear_iterations=1, min_stars=5)
    with pytest.warns(ConvergenceWarning):
        sync = self_calibrate(tiny.catalogs, scheduler="sync", **kw)
    with pytest.warns(ConvergenceWarning):
        threads = self_calibrate(tiny.catalogs, scheduler="threads", **kw)
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2,
                            dashboard_address=None) as client, \
            pytest.warns(ConvergenceWarning):
        dist = self_calibrate(tiny.catalogs, scheduler=client, **kw)
    for other in (threads, dist):
        for c in (1, 2):
            assert other.solutions[c] == sync.solutions[c]


def test_single_table_input_and_progress(tiny):
    table = vstack([c for c in tiny.catalogs], metadata_conflicts="silent")
    table["exposure"] = np.concatenate([[c.meta["exposure"]] * len(c) for c in tiny.catalogs])
    table.meta = {"filter": "F606W"}
    seen = []
    with pytest.warns(ConvergenceWarning):
        res = self_calibrate(table, max_iterations=1, linear_iterations=1, min_stars=5,
                             progress=seen.append)
    assert [d.stage for d in seen] == ["chip", "linear"]
    assert len(res.transforms) == len(tiny.catalogs)


def test_gauge_preserves_the_map_and_fixes_the_degenerate_terms():
    sol = example_solution_with_tables("F606W", 2)
    norm = normalise_gauge(sol)
    assert norm.a[0] == 0.0 and norm.a[1] == 0.0
    grid = LithographicGrid.for_chip(2)
    for table in (norm.table_x, norm.table_y):
        coeffs, _ = table_projection(table, grid)
        assert np.abs(coeffs).max() < 1e-12
    # Same map up to a conformal transformation (and the bilinear sampling of the
    # polynomial part moved out of the table).
    diff = compare_corrections(sol, norm, step=16)
    assert max(diff["rms_x"], diff["rms_y"]) < 2e-4, diff
    # Idempotent.
    again = normalise_gauge(norm)
    np.testing.assert_allclose(again.table_x, norm.table_x, atol=1e-12)
    np.testing.assert_allclose(again.b, norm.b, atol=1e-10)


def test_simulator_is_deterministic_and_tables_jump_at_lines():
    cfg = SimulationConfig.small(n_stars=3000)
    a, b = simulate(cfg), simulate(cfg)
    for ca, cb in zip(a.catalogs, b.catalogs, strict=True):
        assert ca.meta == cb.meta
        np.testing.assert_array_equal(ca["x"], cb["x"])
    c = simulate(SimulationConfig.small(n_stars=3000, seed=7))
    assert not np.array_equal(a.catalogs[0]["x"][:10], c.catalogs[0]["x"][:10])
    truth = truth_solutions("F606W", 0.02, seed=1)[1]
    model = wfc3gwcs.distortion_model("F606W", 1, solution=truth)
    # Across the line at x = 1373.5 (paper) = 1373.0 astropy, the correction jumps.
    eps = 1e-6
    y = np.linspace(50, 2000, 40)
    left = np.array(model(np.full(40, 1373.0 - eps), y))
    right = np.array(model(np.full(40, 1373.0 + eps), y))
    jump = np.abs(right - left).max(axis=0)
    assert np.median(jump) > 0.005
    # Both chips present with the ~35 px gap between them in the meta frame.
    cat = a.catalogs[0]
    assert set(np.unique(cat["chip"])) == {1, 2}


def test_scale_relative_to_a_reference_master_frame(tiny):
    kw = dict(min_stars=5, max_iterations=2, linear_iterations=2)
    with pytest.warns(ConvergenceWarning):
        first = self_calibrate(tiny.catalogs, **kw)
    ref = first.master.copy()
    k = 1.001  # the reference filter's pixels are 0.1 % smaller
    ref["X"] = 2048 + k * (ref["X"] - 2048)
    ref["Y"] = 1024 + k * (ref["Y"] - 1024)
    cats = [c.copy() for c in tiny.catalogs]
    for c in cats:
        c.meta["vafactor"] = 1.0002
    with pytest.warns(ConvergenceWarning):
        res = self_calibrate(cats, initial=first.solutions, reference=ref, **kw)
    # Per-exposure breathing (5e-5 rms) averages out to < 1e-4.
    assert res.solutions[1].linear.scale == pytest.approx(k / 1.0002, abs=1e-4)
    assert res.solutions[2].linear.scale == res.solutions[1].linear.scale


def test_one_chip_only(tiny):
    cats = [c[c["chip"] == 1] for c in tiny.catalogs]
    with pytest.warns(ConvergenceWarning):
        res = self_calibrate(cats, initial=wfc3gwcs.bundled_solution("F606W", 1),
                             max_iterations=2, min_stars=5)
    assert set(res.solutions) == {1}
    assert res.solutions[1].linear == wfc3gwcs.bundled_solution("F606W", 1).linear
    assert set(res.master["chip"]) == {1}
    assert np.isfinite(res.bright_rms(BRIGHT)).all()


def test_filter_offset_from_undithered_pairs(tiny):
    # The same raw catalogs "through two filters": a solution whose DX, DY are off by
    # (0.5, -0.3) px gets them back to the reference's.
    ref = tiny.truth
    off = {c: s.replace(linear=dataclasses.replace(s.linear, DX=0.5, DY=-0.3))
           for c, s in ref.items()}
    pairs = [(tiny.catalogs[0], tiny.catalogs[0]), (tiny.catalogs[5], tiny.catalogs[5])]
    DX, DY = filter_offset(pairs, off, ref)
    assert DX == pytest.approx(ref[1].linear.DX, abs=1e-9)
    assert DY == pytest.approx(ref[1].linear.DY, abs=1e-9)
    with pytest.raises(ValueError, match="share no stars"):
        cat = tiny.catalogs[1].copy()
        cat["star"] += 10**7
        filter_offset([(tiny.catalogs[0], cat)], off, ref)


def test_table_estimators_noiseless():
    # Noiseless, truth tables with jumps, starting from the truth: both table updates (the
    # cell medians improving each node, and the same medians divided by the cell
    # averaging, deconvolve=True) stay at the true tables: the truth is their common fixed
    # point. (The old rule, median of the total residual -> node, drifted 1.5e-3 px rms
    # off on these smooth segments and 0.004-0.007 px on the released tables.)
    sim = simulate(SimulationConfig.small(n_stars=40000).noiseless())
    errors = {}
    for deconvolve in (True, False):
        res = self_calibrate(sim.catalogs, initial=sim.truth, min_stars=10,
                             deconvolve=deconvolve, linear_iterations=1)
        err = []
        for chip in (1, 2):
            well = ~res.refused[chip]
            for name in ("table_x", "table_y"):
                d = (getattr(res.solutions[chip], name) - getattr(sim.truth[chip], name))[well]
                err.append(np.sqrt(np.mean(d**2)))
        errors[deconvolve] = max(err)
    assert errors[True] < 2e-4, errors
    assert errors[False] < 2e-4, errors
