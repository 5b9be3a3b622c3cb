"""distortion_model: the whole chain against an independent transcription of the released
routine and values worked by hand."""

import numpy as np
import pytest
from astropy.modeling import CompoundModel
from astropy.modeling.models import AffineTransformation2D, Polynomial2D, Shift
from released_reference import DATA, line_points, released_meta

import wfc3gwcs
from wfc3gwcs.distortion import chip_to_meta_model, correction_model
from wfc3gwcs.examples import example_model, example_solution_with_tables
from wfc3gwcs.models import chip2_to_chip1, normalised_polynomial, polynomial_coefficients
from wfc3gwcs.solution import bundled_solution


def test_chip2_centre_lands_where_sect_5_1_says():
    # Sect. 5.1: chip[2]'s (2048, 1024), corrected, is at (2045.98, 3097.41) in chip[1]'s frame.
    lin = bundled_solution("F606W", 2).linear
    affine = chip2_to_chip1(lin.dx, lin.dy, lin.A, lin.B, lin.C, lin.D)
    x, y = affine(2048.0, 1024.0)
    assert (x, y) == pytest.approx((2045.98, 3097.41), abs=1e-9)


def test_meta_frame_of_the_sect_5_1_point_by_hand():
    # The released routine: X = 2048 + (xc1 + DX - 2048)/SCALE, Y = 2048 + (yc1 + DY -
    # 2048)/SCALE + 200 (DX, DY first, then the division about (2048, 2048)).
    for name in ("F606W", "F555W", "F850LP"):
        lin = bundled_solution(name, 2).linear
        X, Y = chip_to_meta_model(bundled_solution(name, 2))(2048.0, 1024.0)
        xc1, yc1 = 2048.0 + lin.dx, 1024.0 + lin.dy
        assert X == pytest.approx(2048 + (xc1 + lin.DX - 2048) / lin.scale, abs=1e-9)
        assert Y == pytest.approx(2048 + (yc1 + lin.DY - 2048) / lin.scale + 200, abs=1e-9)


def test_bundled_numbers_are_the_released_routines():
    sol = bundled_solution("F555W", 1)
    assert sol.table_origin == "released"
    assert sol.linear.DY == -0.685  # the routine's; Table 3 prints -0.535
    assert bundled_solution("F555W", 1, source="paper").linear.DY == -0.535
    assert sol.b == tuple(DATA["poly"]["F555W"]["1"]["b"])
    np.testing.assert_array_equal(sol.table_x, DATA["tables"]["F555W"]["1"]["dx"])
    np.testing.assert_array_equal(sol.table_y, DATA["tables"]["F555W"]["1"]["dy"])
    paper = bundled_solution("F555W", 1, source="paper")
    assert paper.table_origin == "zero" and not paper.table_x.any()
    with pytest.raises(ValueError, match="source must be one of"):
        bundled_solution("F555W", 1, source="fortran")


def _probe_points(chip, rng):
    y, x = np.mgrid[0:2052:16, 0:4097:16].astype(float)
    lx, ly = line_points(chip)
    xs = np.concatenate([np.clip(x.ravel(), 0, 4096), rng.uniform(0, 4096, 3000), lx])
    ys = np.concatenate([np.clip(y.ravel(), 0, 2051), rng.uniform(0, 2051, 3000), ly])
    return xs, ys  # paper convention


def test_matches_the_released_routine_every_filter_and_chip(filter_chip, rng):
    # A 16-px grid, random points, and points on and within 0.01 px of every line.
    x, y = _probe_points(filter_chip[1], rng)
    X, Y = wfc3gwcs.distortion_model(*filter_chip)(x - 0.5, y - 0.5)
    Xr, Yr = released_meta(*filter_chip, x, y)
    np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-9)
    np.testing.assert_allclose(Y, Yr, rtol=0, atol=1e-9)


def test_matches_the_released_routine_with_other_tables(rng):
    for chip in (1, 2):
        sol = example_solution_with_tables("F438W", chip)
        x, y = _probe_points(chip, rng)
        X, Y = wfc3gwcs.distortion_model("F438W", chip, solution=sol)(x - 0.5, y - 0.5)
        Xr, Yr = released_meta("F438W", chip, x, y, tables=(sol.table_x, sol.table_y))
        np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-9)
        np.testing.assert_allclose(Y, Yr, rtol=0, atol=1e-9)


def test_paper_numbers_use_the_same_formulas(rng):
    sol = bundled_solution("F775W", 2, source="paper")
    x, y = _probe_points(2, rng)
    X, Y = wfc3gwcs.distortion_model("F775W", 2, solution=sol)(x - 0.5, y - 0.5)
    lin = sol.linear
    meta = {"dx": lin.dx, "dy": lin.dy, "A": lin.A, "B": lin.B, "C": lin.C, "D": lin.D,
            "SCALE": lin.scale, "DX": lin.DX, "DY": lin.DY}
    Xr, Yr = released_meta("F775W", 2, x, y, poly={"a": sol.a, "b": sol.b}, meta=meta,
                           tables=(sol.table_x, sol.table_y))
    np.testing.assert_allclose(X, Xr, rtol=0, atol=1e-9)
    np.testing.assert_allclose(Y, Yr, rtol=0, atol=1e-9)


def test_each_coefficient_is_its_terms_largest_contribution(filter_chip):
    sol = bundled_solution(*filter_chip)
    y, x = np.mgrid[0:2051:8, 0:4097:8].astype(float)  # paper convention, whole chip
    y = np.append(y.ravel(), 2051.0)
    x = np.append(x.ravel(), 4096.0)
    for w in range(9):
        for coeffs in (sol.a, sol.b):
            single = [0.0] * 9
            single[w] = coeffs[w]
            if coeffs[w] == 0:
                continue
            dx, dy = normalised_polynomial(single, [0.0] * 9)(x, y)
            peak = np.abs(dx).max()
            # |x~| <= 1 and |y~| <= 1026/1025 over the chip (centre and scale 1025): the
            # peak is the coefficient, up to the 0.1% the chip extends past y~ = 1.
            assert abs(coeffs[w]) <= peak * (1 + 1e-12)
            assert peak <= abs(coeffs[w]) * (1026 / 1025) ** 3 * (1 + 1e-12)
            assert dy.max() == 0


def test_polynomial2d_carries_normalised_coefficients():
    sol = bundled_solution("F606W", 1)
    poly = normalised_polynomial(sol.a, sol.b)
    px, py = poly["poly_x"], poly["poly_y"]
    assert isinstance(px, Polynomial2D) and px.degree == 3
    assert polynomial_coefficients(px) == sol.a and polynomial_coefficients(py) == sol.b
    assert (py.c1_0.value, py.c0_1.value, py.c2_0.value) == sol.b[:3]
    assert py.c0_0.value == 0 and px.c0_0.fixed


def test_correction_is_added():
    # '+' sign (checked against the official solution, issue 2): at paper (4096, 1025)
    # with zero tables, x~ = 1, y~ = 0, y is corrected by + b1 + b3 + b6 (Table A).
    corr = correction_model(bundled_solution("F606W", 1, source="paper"))
    xc, yc = corr(4096.0, 1025.0)
    assert yc == pytest.approx(1025 + 129.384 + 0.622 + 0.026, abs=1e-12)
    assert xc == pytest.approx(4096 + 12.044 + 0.183, abs=1e-12)


def test_table_comes_first_and_the_polynomial_sees_its_correction():
    sol = bundled_solution("F606W", 1)
    corr = correction_model(sol)
    x, y = 100.0, 1500.0
    (dxt,), (dyt,) = wfc3gwcs.LithographicGrid.for_chip(1).interpolate(
        sol.table_x, sol.table_y, [x], [y])
    poly = normalised_polynomial(sol.a, sol.b)
    px, py = poly(x + dxt, y + dyt)
    assert corr(x, y) == pytest.approx((x + dxt + px, y + dyt + py), abs=1e-12)


def test_chip2_map_is_near_conformal_with_2048_normalisation():
    # The paper's A ~ D and B ~ -C hold for the matrix only with phx = (xc2 - 2048)/2048.
    for name in wfc3gwcs.FILTERS:
        lin = bundled_solution(name, 2).linear
        m = chip2_to_chip1(lin.dx, lin.dy, lin.A, lin.B, lin.C, lin.D).matrix.value
        assert abs(m[0, 0] - m[1, 1]) < 1e-5 and abs(m[0, 1] + m[1, 0]) < 4e-5
        # with 4096 the diagonal would differ by |A|/4096 ~ 0.003
        assert abs((1 + lin.A / 4096) - m[1, 1]) > 2e-3


def test_model_structure_is_inspectable():
    model = wfc3gwcs.distortion_model("F606W", 2)
    assert isinstance(model, CompoundModel)
    assert model.inputs == ("x", "y") and model.outputs == ("X", "Y")
    assert isinstance(model["chip2_to_chip1"], AffineTransformation2D)
    assert isinstance(model["to_meta"], AffineTransformation2D)
    assert isinstance(model["lithographic_table"], wfc3gwcs.LithographicTable)
    assert model.name == "wfc3uvis_f606w_chip2"
    assert "chip2_to_chip1" not in [m.name for m in wfc3gwcs.distortion_model("F606W", 1)]
    bbox = model.bounding_box
    assert (bbox["x"].lower, bbox["x"].upper) == (-0.5, 4095.5)
    assert (bbox["y"].lower, bbox["y"].upper) == (-0.5, 2050.5)


def test_composes_with_other_models():
    model = wfc3gwcs.distortion_model("F555W", 1)
    shifted = (Shift(10) & Shift(20)) | model
    assert shifted(0.0, 0.0) == model(10.0, 20.0)
    both = model & model
    assert both(1.0, 2.0, 3.0, 4.0) == (*model(1.0, 2.0), *model(3.0, 4.0))
    diff = model - model
    assert diff(100.0, 100.0) == (0.0, 0.0)
    assert isinstance(chip_to_meta_model(bundled_solution("F555W", 2)), CompoundModel)


@pytest.mark.parametrize("shape", [(), (7,), (3, 4), (2, 3, 5)])
def test_shapes_are_kept(shape, rng):
    model = wfc3gwcs.distortion_model("F336W", 2)
    x, y = rng.uniform(0, 4095, shape), rng.uniform(0, 2050, shape)
    X, Y = model(x, y)
    assert np.shape(X) == shape and np.shape(Y) == shape
    xi, yi = model.inverse(X, Y)
    assert np.shape(xi) == shape and np.shape(yi) == shape


def test_lists_and_scalar_broadcast():
    model = wfc3gwcs.distortion_model("F336W", 1)
    X, Y = model([1.0, 2.0, 3.0], 5.0)
    assert X.shape == (3,) and Y.shape == (3,)
    np.testing.assert_array_equal(X, model(np.array([1.0, 2.0, 3.0]), np.full(3, 5.0))[0])


def test_filter_case_and_errors():
    assert wfc3gwcs.distortion_model("f606w", 1)(5.0, 5.0) == (
        wfc3gwcs.distortion_model("F606W", 1)(5.0, 5.0))
    with pytest.raises(ValueError, match=r"'F600W'.*F225W"):
        wfc3gwcs.distortion_model("F600W", 1)
    with pytest.raises(ValueError, match="chip must be 1"):
        wfc3gwcs.distortion_model("F606W", 3)


def test_bad_inputs_raise():
    model = wfc3gwcs.distortion_model("F606W", 1)
    with pytest.raises(ValueError, match="outside"):
        model(np.nan, 5.0)
    with pytest.raises(ValueError, match="outside"):
        model([1.0, np.inf], [1.0, 1.0])
    with pytest.raises(ValueError, match="outside"):
        model(5000.0, 5.0)
    with pytest.raises(ValueError):
        model(np.zeros(3), np.zeros(4))


def test_bounds_error_false_gives_nan_off_chip():
    model = wfc3gwcs.distortion_model("F606W", 1, bounds_error=False)
    X, Y = model([10.0, -2.0], [10.0, 10.0])
    assert np.isfinite(X[0]) and np.isnan(X[1]) and np.isnan(Y[1])
    X, Y = model(np.array([10.0, -2.0]), np.array([10.0, 10.0]), with_bounding_box=True)
    assert np.isfinite(X[0]) and np.isnan(X[1])


def test_solution_must_match_filter_and_chip():
    sol = bundled_solution("F606W", 1)
    with pytest.raises(ValueError, match="F606W chip 1"):
        wfc3gwcs.distortion_model("F814W", 1, solution=sol)


def test_example_model_with_tables_differs_by_table_size():
    sol = example_solution_with_tables("F606W", 1)
    bare = wfc3gwcs.distortion_model("F606W", 1, solution=sol.replace(
        table_x=np.zeros((18, 38)), table_y=np.zeros((18, 38)), table_origin="zero"))
    tabled = example_model("F606W", 1, tables=True)
    x, y = np.linspace(0, 4095, 100), np.linspace(0, 2050, 100)
    d = np.hypot(*(np.array(tabled(x, y)) - np.array(bare(x, y))))
    reach = np.hypot(np.abs(sol.table_x).max(), np.abs(sol.table_y).max())
    assert 0 < d.max() < 1.05 * reach


def test_masked_inputs_give_masked_outputs_never_numbers():
    # Issue 11: a masked point must never become a number (it was evaluated before).
    model = wfc3gwcs.distortion_model("F606W", 1)
    x = np.ma.array([100.0, 200.0, 300.0], mask=[0, 1, 0])
    y = np.ma.array([100.0, 5000.0, 300.0], mask=[0, 1, 0])  # masked point off the chip
    X, Y = model(x, y)
    assert np.ma.isMaskedArray(X) and X.mask.tolist() == [False, True, False]
    assert X[0] == model(100.0, 100.0)[0] and Y[2] == model(300.0, 300.0)[1]
    xi, _ = model.inverse(X, Y)
    assert xi.mask.tolist() == [False, True, False]
    assert xi[0] == pytest.approx(100.0, abs=1e-9)
    # the look-up table model alone masks them too (astropy's compound arithmetic keeps
    # the first operand's data under a mask, so the unfused chain is not mask-safe: the
    # fused chain that distortion_model returns is)
    table = wfc3gwcs.LithographicTable(chip=1)
    for d in table(x + 0.5, y + 0.5):
        assert d.mask.tolist() == [False, True, False] and np.isnan(np.ma.getdata(d)[1])
