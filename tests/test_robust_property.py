"""Property-based: random bad values of every kind never crash, hang or become numbers.

Each public function and command touched by issue 11 is fed NaN, inf, huge numbers,
masked values, text, None, wrong shapes and empty arrays; it must give a documented error
(``ValueError`` and its subclasses ``HeaderError``, ``PointingFitError``,
``FileFormatError``; exit code 2 on the command line) or NaN/masked output where that is
documented, never another exception and never a finite number for a bad input.
"""

from __future__ import annotations

import contextlib
import io
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from astropy.io import fits
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import wfc3gwcs
from wfc3gwcs.asdf import FileFormatError
from wfc3gwcs.catalog import correct_frame
from wfc3gwcs.cli import main
from wfc3gwcs.examples import example_table
from wfc3gwcs.pointing.fit import PointingFitError
from wfc3gwcs.wcs import HeaderError, bundled_exposure_path, wcs_from_exposure

SETTINGS = settings(max_examples=50, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])

#: Numbers that are never a position on the chip (astropy pixels).
BAD_NUMBERS = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 1e20, -5e3,
                               5e4, 4096.0, -0.6])
TEXT = st.sampled_from(["abc", "", " ", "1,2", "nan?", "--", "0x10"])
GOOD_X = st.floats(0.0, 4095.0)
GOOD_Y = st.floats(0.0, 2050.0)
KINDS = ["number", "masked", "text", "none", "shape", "empty"]


@st.composite
def positions_with_one_bad(draw, kinds=KINDS):
    """``(kind, x, y, i)``: good raw positions with one bad value at index ``i`` of x."""
    n = draw(st.integers(1, 6))
    x = np.array(draw(st.lists(GOOD_X, min_size=n, max_size=n)))
    y = np.array(draw(st.lists(GOOD_Y, min_size=n, max_size=n)))
    i = draw(st.integers(0, n - 1))
    kind = draw(st.sampled_from(kinds))
    if kind == "number":
        x[i] = draw(BAD_NUMBERS)
    elif kind == "masked":
        x = np.ma.array(x, mask=np.arange(n) == i)
        x.data[i] = draw(BAD_NUMBERS)  # what is under the mask must not matter
    elif kind in ("text", "none"):
        x = x.astype(object)
        x[i] = draw(TEXT) if kind == "text" else None
    elif kind == "shape":  # shapes that do not broadcast: (n,) and (n + 1,), n >= 2
        x = np.append(x, 100.0) if n == 1 else x
        y = np.append(np.resize(y, x.size), 100.0)
    else:
        x, y = np.array([]), np.array([])
    return kind, x, y, i


def _check_pair(kind, x, y, i, call, nan_ok: bool):
    """Run ``call(x, y)`` and check the documented outcome of ``kind``."""
    try:
        X, Y = call(x, y)
    except ValueError:
        assert kind in ("number", "text", "none", "shape"), kind
        return
    if kind == "empty":
        assert np.shape(X) == (0,)
    elif kind == "masked":
        assert np.ma.isMaskedArray(X) and bool(X.mask[i]) and bool(Y.mask[i])
        assert np.isnan(np.ma.filled(X)[i])
        assert np.isfinite(np.ma.filled(X, 0)).all()
    else:
        assert kind == "number" and nan_ok, (kind, X)
        assert np.isnan(X[i]) and np.isnan(Y[i])
        good = np.arange(np.size(X)) != i
        assert np.isfinite(X[good]).all() and np.isfinite(Y[good]).all()


@SETTINGS
@given(positions_with_one_bad(), st.sampled_from(wfc3gwcs.FILTERS), st.sampled_from([1, 2]))
def test_correct_never_turns_a_bad_value_into_a_number(case, filter, chip):
    kind, x, y, i = case
    _check_pair(kind, x, y, i,
                lambda a, b: wfc3gwcs.correct(a, b, filter=filter, chip=chip), nan_ok=False)


@SETTINGS
@given(positions_with_one_bad(["number", "masked", "text", "none", "shape", "empty"]),
       st.sampled_from(["F606W", "F225W", "F850LP"]), st.sampled_from([1, 2]), st.booleans())
def test_distortion_model_never_turns_a_bad_value_into_a_number(case, filter, chip,
                                                                bounds_error):
    kind, x, y, i = case
    model = wfc3gwcs.distortion_model(filter, chip, bounds_error=bounds_error)
    if kind in ("text", "none"):
        try:  # numpy makes NaN of None and refuses text before the model runs
            x = np.asarray(x, dtype=float)
        except (ValueError, TypeError):
            assert kind == "text"
            return
        kind = "number"
    _check_pair(kind, x, y, i, model, nan_ok=not bounds_error)


@SETTINGS
@given(positions_with_one_bad(["number", "masked", "shape", "empty"]), st.booleans(),
       st.booleans())
def test_fast_wcs_never_turns_a_bad_value_into_a_number(case, bbox, invert):
    from wfc3gwcs.examples import example_wcs

    kind, x, y, i = case
    w = _FAST_WCS.setdefault("wcs", example_wcs())
    if invert:  # the same bad value among sky positions of good pixels
        data = np.ma.getdata(x).copy()
        good = np.isfinite(data) & (np.abs(data) < 4096)
        data[~good] = 0.0
        ra, dec = w(data, np.resize(y, data.shape))
        ra[~good] = np.ma.getdata(x)[~good]
        x = np.ma.array(ra, mask=np.ma.getmaskarray(x)) if kind == "masked" else ra
        y = dec if kind != "shape" else np.append(dec, 0.0)

        def call(a, b):
            return w.invert(a, b, with_bounding_box=bbox)
    else:
        def call(a, b):
            return w(a, b, with_bounding_box=bbox)
    _check_pair(kind, x, y, i, call, nan_ok=True)


_FAST_WCS: dict = {}

BAD_FILTERS = st.one_of(TEXT, st.none(), st.integers(), st.floats(allow_nan=True),
                        st.sampled_from(["F999W", "F606", "606W", "UVIS"]))
BAD_CHIPS = st.one_of(st.sampled_from([0, 3, -1, 1.7, math.nan, math.inf, True, "1", None]),
                      st.integers().filter(lambda c: c not in (1, 2)))


@SETTINGS
@given(BAD_FILTERS, BAD_CHIPS, st.booleans())
def test_bad_filter_or_chip_is_a_value_error(filter, chip, bad_filter_only):
    good_chip = 1 if bad_filter_only else chip
    with pytest.raises(ValueError):
        wfc3gwcs.distortion_model(filter, good_chip)
    with pytest.raises(ValueError):
        wfc3gwcs.correct([100.0], [100.0], filter="F606W", chip=chip)


CELLS = {
    "x": st.one_of(BAD_NUMBERS, TEXT, st.none()),
    "chip": st.one_of(BAD_CHIPS, TEXT),
    "filter": st.one_of(TEXT, st.none(), st.sampled_from(["F999W", 3, 2.5])),
}


@SETTINGS
@given(st.sampled_from(list(CELLS)), st.data(), st.integers(2, 5))
def test_correct_frame_bad_cells_give_nan_or_an_error_naming_the_column(column, data, n):
    frame = pd.DataFrame({"x": np.linspace(10, 4000, n), "y": np.linspace(10, 2000, n),
                          "chip": [1, 2] * (n // 2) + [1] * (n % 2), "filter": "F606W"})
    i = data.draw(st.integers(0, n - 1))
    value = data.draw(CELLS[column])
    frame[column] = frame[column].astype(object)
    frame.loc[i, column] = value
    reference = correct_frame(frame.drop(index=i).reset_index(drop=True))
    try:
        out = correct_frame(frame)
    except ValueError as exc:
        assert repr(column) in str(exc) or "column" in str(exc), str(exc)
        assert not (column == "x" and isinstance(value, float)), "a bad number must give NaN"
        return
    # only a bad position may become NaN (and a chip spelled as text, "1", is a chip)
    assert column == "x" or (column == "chip" and str(value).strip() in ("1", "2")), (
        column, value)
    if column == "chip":
        return
    assert math.isnan(out["X"][i]) and math.isnan(out["Y"][i])
    rest = out.drop(index=i).reset_index(drop=True)
    np.testing.assert_array_equal(rest["X"], reference["X"])


def _run(*argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main([str(a) for a in argv])
    return code, err.getvalue()


CSV_CELLS = st.sampled_from(["", "nan", "NaN", "inf", "-inf", "1e300", "-5000", "5000",
                             "abc", "1,5", "--", "  "])


@settings(max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(CSV_CELLS, st.integers(0, 2), st.sampled_from(["x", "y"]), st.booleans())
def test_cli_correct_bad_csv_cell_is_refused_or_nan(tmp_path, cell, row, column, nan_flag):
    src = tmp_path / "in.csv"
    rows = [["100", "200"], ["300", "400"], ["500", "600"]]
    rows[row][0 if column == "x" else 1] = f'"{cell}"' if "," in cell else cell
    src.write_text("x,y\n" + "\n".join(",".join(r) for r in rows) + "\n")
    out = tmp_path / "out.ecsv"
    flags = ["--off-chip", "nan"] if nan_flag else []
    code, err = _run("correct", src, "--filter", "F606W", "--chip", "1", "-o", out,
                     "--overwrite", *flags)
    assert code in (0, 2), err
    if code == 2:
        assert f"row {row}" in err or "not a number" in err or "column" in err, err
        return
    assert nan_flag, f"a bad cell {cell!r} was accepted without --off-chip nan"
    from astropy.table import Table

    X = np.ma.filled(np.asarray(Table.read(out)["X"], dtype=float), np.nan)
    assert math.isnan(X[row])
    assert np.isfinite(np.delete(X, row)).all()


def _bundled() -> fits.HDUList:
    with fits.open(bundled_exposure_path()) as h:
        return fits.HDUList([x.copy() for x in h])


HEADER_KEYS = ["CRVAL1", "CRVAL2", "CRPIX1", "CD1_1", "CD2_1", "CCDCHIP", "EXTVER",
               "VAFACTOR", "LTV1", "LTV2", "SIZAXIS1", "NAXIS1", "FILTER", "INSTRUME",
               "DETECTOR", "BINAXIS1", "LTM1_1", "CTYPE1", "A_ORDER", "A_2_0"]
HEADER_VALUES = st.one_of(
    st.sampled_from(["abc", "", "F999W", "RA---XYZ", True, False, 0, -1, 3, 1e300,
                     -1e300, 1e-300, 2.5, "DELETE"]),
    st.floats(-1e6, 1e6))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(HEADER_KEYS), HEADER_VALUES, st.sampled_from([1, 4]),
       st.booleans())
def test_wcs_from_exposure_bad_header_value_is_refused_or_fits_well(key, value, ext, primary):
    h = _bundled()
    header = h[0].header if primary and key in ("FILTER", "INSTRUME", "DETECTOR") else (
        h[ext].header)
    try:
        if value == "DELETE":
            header.remove(key, ignore_missing=True, remove_all=True)
        else:
            header[key] = value
    except (ValueError, TypeError):
        assume(False)  # astropy itself refuses to write this value
    try:
        exposure = wcs_from_exposure(h, step=256)
    except (HeaderError, PointingFitError):
        return
    # Accepted: then the header is one the solution applies to, and the fit shows it.
    assert exposure.fit.rms_px <= 0.5
    assert abs(exposure.fit.scale_offset) <= 1e-3
    assert len(exposure.wcs) == 2  # both chips, under their own (distinct) labels


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.sampled_from(HEADER_KEYS), HEADER_VALUES, st.sampled_from([1, 4]))
def test_cli_attach_bad_header_exits_0_or_2(tmp_path, key, value, ext):
    h = _bundled()
    try:
        if value == "DELETE":
            h[ext].header.remove(key, ignore_missing=True, remove_all=True)
        else:
            h[ext].header[key] = value
        path = tmp_path / "x_flt.fits"
        h.writeto(path, overwrite=True, output_verify="exception")
    except (ValueError, TypeError, fits.verify.VerifyError):
        assume(False)
    out = tmp_path / "x_gwcs.asdf"
    out.unlink(missing_ok=True)
    code, err = _run("attach", path, "--step", "256", "-o", out)
    assert code in (0, 2), err
    assert out.exists() == (code == 0)


@pytest.fixture(scope="module")
def saved_file(tmp_path_factory) -> tuple[Path, bytes]:
    path = wfc3gwcs.save(example_table(2), tmp_path_factory.mktemp("p") / "t.asdf")
    return path, path.read_bytes()


MUTATIONS = st.sampled_from(["truncate", "flip", "overwrite", "insert"])


@SETTINGS
@given(MUTATIONS, st.data())
def test_load_of_a_damaged_file_is_a_file_format_error_or_loads(saved_file, tmp_path_factory,
                                                                 mutation, data):
    from asdf import constants

    _, good = saved_file
    raw = bytearray(good)
    pos = data.draw(st.integers(0, len(raw) - 1))
    if mutation == "truncate":
        raw = raw[:pos]
    elif mutation == "flip":
        raw[pos] ^= data.draw(st.integers(1, 255))
    elif mutation == "overwrite":
        chunk = data.draw(st.binary(min_size=1, max_size=64))
        raw[pos:pos + len(chunk)] = chunk
    else:
        raw[pos:pos] = data.draw(st.binary(min_size=1, max_size=64))
    path = tmp_path_factory.mktemp("d") / "t.asdf"
    path.write_bytes(bytes(raw))
    first_block = bytes(good).index(constants.BLOCK_MAGIC)
    last_end = bytes(good).index(b"#ASDF BLOCK INDEX") if b"#ASDF BLOCK INDEX" in good else (
        len(good))
    must_fail = (mutation == "truncate" and pos < last_end) or (
        mutation == "flip" and first_block <= pos < last_end)
    try:
        obj = wfc3gwcs.load(path)
    except FileFormatError:
        return
    assert not must_fail, f"{mutation} at byte {pos} loaded silently"
    assert hasattr(obj, "evaluate")  # a model
