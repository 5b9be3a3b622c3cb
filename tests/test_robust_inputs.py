"""Masked, blank, missing and malformed inputs never become numbers; outputs never mix
with or overwrite what was there."""

from __future__ import annotations

import subprocess
import sys

import dask.dataframe as dd
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from astropy.table import MaskedColumn, Table

import wfc3gwcs
from wfc3gwcs.catalog import correct_catalog, correct_frame

# --- correct(): masked in -> masked out -------------------------------------------------


@pytest.mark.parametrize("kind", ["numpy", "MaskedColumn", "astropy Masked"])
def test_correct_keeps_the_mask_and_never_evaluates_masked_points(kind):
    from astropy.utils.masked import Masked

    data, mask = np.array([100.0, 1e9, 300.0]), np.array([False, True, False])
    x = {"numpy": lambda: np.ma.array(data, mask=mask),
         "MaskedColumn": lambda: MaskedColumn(data, mask=mask),
         "astropy Masked": lambda: Masked(data, mask=mask)}[kind]()
    y = np.array([50.0, 60.0, 70.0])
    X, Y = wfc3gwcs.correct(x, y, filter="F606W", chip=1)  # 1e9 is off-chip: not evaluated
    assert np.ma.isMaskedArray(X) and np.ma.isMaskedArray(Y)
    assert X.mask.tolist() == Y.mask.tolist() == mask.tolist()
    Xe, Ye = wfc3gwcs.correct(data[~mask], y[~mask], filter="F606W", chip=1)
    np.testing.assert_array_equal(X.compressed(), Xe)
    np.testing.assert_array_equal(Y.compressed(), Ye)
    assert np.isnan(X.filled()[1]) and np.isnan(Y.filled()[1])  # never a finite fill


def test_correct_mask_of_either_input_masks_the_output():
    x = np.ma.array([100.0, 200.0], mask=[False, False])
    y = np.ma.array([50.0, 60.0], mask=[False, True])
    X, _ = wfc3gwcs.correct(x, y, filter="F814W", chip=2)
    assert X.mask.tolist() == [False, True]


def test_correct_refuses_text_and_booleans():
    with pytest.raises(ValueError, match="x must hold numbers"):
        wfc3gwcs.correct(["a", "b"], [1.0, 2.0], filter="F606W", chip=1)
    with pytest.raises(ValueError, match="booleans"):
        wfc3gwcs.correct(np.array([True]), np.array([1.0]), filter="F606W", chip=1)


# --- the fast WCS and the fused models: masked in -> masked out ---------------------------

MASKED_KINDS = ["numpy", "astropy Masked"]


def _masked(kind, data, mask):
    from astropy.utils.masked import Masked

    return np.ma.array(data, mask=mask) if kind == "numpy" else Masked(data, mask=mask)


def _assert_masked_like(out, expected, mask):
    for o, e in zip(out, expected, strict=True):
        assert np.ma.isMaskedArray(o), type(o)
        assert o.mask.tolist() == mask.tolist()
        np.testing.assert_array_equal(o.compressed(), e[~mask])
        assert np.isnan(np.ma.getdata(o)[mask]).all()  # under the mask NaN, never a number


@pytest.mark.parametrize("kind", MASKED_KINDS)
def test_fast_wcs_keeps_the_mask_both_ways_and_never_evaluates_masked_points(kind):
    from wfc3gwcs.examples import example_wcs

    w = example_wcs()
    x, y = np.array([100.0, 2000.0, 3000.0, 50.0]), np.array([100.0, 1000.0, 1500.0, 9.0])
    mask = np.array([False, True, False, True])
    ra, dec = w(x, y)
    # under the mask: a good position (must still be masked) and one off the chip
    data = np.array([100.0, 2000.0, 3000.0, 1e9])
    _assert_masked_like(w(_masked(kind, data, mask), y), (ra, dec), mask)
    _assert_masked_like(w(x, _masked(kind, y, mask)), (ra, dec), mask)
    back = w.invert(ra, dec)
    _assert_masked_like(w.invert(_masked(kind, ra, mask), dec), back, mask)
    _assert_masked_like(w.world_to_pixel_values(ra, _masked(kind, dec, mask)), back, mask)
    _assert_masked_like(w(np.ma.array(data, mask=mask), y, with_bounding_box=False),
                        w(x, y, with_bounding_box=False), mask)


@pytest.mark.parametrize("kind", MASKED_KINDS)
@pytest.mark.parametrize("bounds_error", [True, False])
def test_distortion_model_keeps_the_mask_both_ways(kind, bounds_error):
    model = wfc3gwcs.distortion_model("F606W", 2, bounds_error=bounds_error)
    x, y = np.array([100.0, 1e9, 300.0]), np.array([50.0, 60.0, 70.0])
    mask = np.array([False, True, False])
    X, Y = model(x[~mask], y[~mask])  # 1e9 is off the chip: it must not be evaluated
    expected = (np.array([X[0], np.nan, X[1]]), np.array([Y[0], np.nan, Y[1]]))
    out = model(_masked(kind, x, mask), y)
    _assert_masked_like(out, expected, mask)
    data = expected[0].copy()
    data[1] = 1e9  # under the mask: no preimage on the chip, must not be evaluated
    back = model.inverse(_masked(kind, data, mask), expected[1])
    for b, e in zip(back, (x, y), strict=True):
        assert np.ma.isMaskedArray(b) and b.mask.tolist() == mask.tolist()
        np.testing.assert_allclose(b.compressed(), e[~mask], atol=1e-6)
        assert np.isnan(np.ma.getdata(b)[1])


def test_a_wcs_read_back_from_asdf_gives_nan_where_the_fast_wcs_does(tmp_path):
    """The detector step's inverse, reloaded as a plain model chain (no fused kernel), is
    as lenient as the fast path: a non-finite sky position is NaN, not an error."""
    import asdf

    from wfc3gwcs.examples import example_wcs

    w = example_wcs()
    ra, dec = w(np.array([100.0, 200.0]), np.array([5.0, 6.0]))
    ra[1] = np.nan
    asdf.AsdfFile({"wcs": w}).write_to(tmp_path / "w.asdf")
    with asdf.open(tmp_path / "w.asdf", lazy_load=False, memmap=False) as af:
        back = af["wcs"]
    expected = w.invert(ra, dec)
    assert np.isnan(expected[0][1]) and np.isnan(expected[1][1])
    got = back.invert(ra, dec)
    np.testing.assert_allclose(got, expected, atol=1e-7)  # NaN where NaN


# --- wfc3gwcs correct on tables ----------------------------------------------------------


def cli(*args):
    return subprocess.run([sys.executable, "-m", "wfc3gwcs", "correct", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def test_cli_blank_csv_cell_is_refused_naming_the_row(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("x,y\n100,200\n,1000\n300,400\n")
    run = cli(src, "--filter", "F606W", "--chip", "1")
    assert run.returncode == 2
    assert "row 1 blank or NaN" in run.stderr and "--off-chip nan" in run.stderr
    assert not (tmp_path / "in_meta.csv").exists()


def test_cli_off_chip_nan_writes_nan_for_blank_nan_and_off_chip_rows(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("x,y\n100,200\n,1000\n300,400\nnan,5\n5000,5\n")
    run = cli(src, "--filter", "F606W", "--chip", "1", "--off-chip", "nan")
    assert run.returncode == 0, run.stderr
    assert "3 blank/NaN/off-chip rows written as NaN" in run.stdout
    out = Table.read(tmp_path / "in_meta.csv", format="ascii.csv")
    X = np.ma.filled(np.asarray(out["X"], dtype=float), np.nan)
    good = np.array([True, False, True, False, False])
    assert np.all(np.isnan(X[~good]))
    Xe, _ = wfc3gwcs.correct([100.0, 300.0], [200.0, 400.0], filter="F606W", chip=1)
    np.testing.assert_allclose(X[good], Xe, rtol=1e-12)


def test_cli_off_chip_row_is_refused_by_default_naming_the_flag(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("x,y\n100,200\n5000,5\n")
    run = cli(src, "--filter", "F606W", "--chip", "1")
    assert run.returncode == 2
    assert "row 1 outside the chip" in run.stderr and "--off-chip nan" in run.stderr


def test_cli_blank_chip_cell_and_bad_chip_value(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("x,y,chip\n100,200,1\n300,400,\n")
    run = cli(src, "--filter", "F606W", "--chip-column", "chip")
    assert run.returncode == 2 and "row 1 blank or NaN" in run.stderr
    src.write_text("x,y,chip\n100,200,1\n300,400,1.7\n")
    run = cli(src, "--filter", "F606W", "--chip-column", "chip")
    assert run.returncode == 2 and "chip must be 1 or 2" in run.stderr and "1.7" in run.stderr


def test_cli_text_in_a_position_column_names_the_rows(tmp_path):
    src = tmp_path / "in.csv"
    src.write_text("x,y\n100,200\nabc,300\n")
    run = cli(src, "--filter", "F606W", "--chip", "1")
    assert run.returncode == 2 and "row 1 not a number" in run.stderr and "'abc'" in run.stderr


@pytest.mark.parametrize("spelled", ["same", "relative"])
def test_cli_refuses_to_overwrite_its_own_input(tmp_path, spelled):
    src = tmp_path / "in.csv"
    src.write_text("x,y\n100,200\n300,400\n")
    before = src.read_bytes()
    target = src if spelled == "same" else tmp_path / "." / "in.csv"
    run = cli(src, "--filter", "F606W", "--chip", "1", "-o", target, "--overwrite")
    assert run.returncode == 2 and "is the input table" in run.stderr
    assert src.read_bytes() == before


# --- correct_catalog ---------------------------------------------------------------------


def frame(**changes):
    f = pd.DataFrame({"x": [100.0, 200.0, 300.0], "y": [100.0, 200.0, 300.0],
                      "chip": [1, 2, 1], "filter": ["F606W", "F606W", "f814w"]})
    for k, v in changes.items():
        f[k] = v
    return f


@pytest.mark.parametrize(("chips", "words"), [
    ([1, 1.7, 2], ["'chip'", "row 1", "1.7", "needs 1"]),
    ([1, 2, np.nan], ["'chip'", "row 2", "nan"]),
    ([1, "two", 2], ["'chip'", "row 1", "'two'", "not a number"]),
])
def test_correct_frame_refuses_bad_chips_naming_column_and_row(chips, words):
    with pytest.raises(ValueError) as info:
        correct_frame(frame(chip=pd.Series(chips, dtype=object if "two" in chips else None)))
    for word in words:
        assert word in str(info.value), (word, str(info.value))


def test_correct_catalog_refuses_bad_chip_naming_the_partition():
    df = dd.from_pandas(frame(chip=[1.0, 2.0, 1.7]), npartitions=1)
    with pytest.raises(ValueError, match=r"'chip', row 2 of partition 0: chip 1\.7"):
        correct_catalog(df).compute()


def test_missing_column_is_a_clear_error_before_anything_is_computed():
    df = dd.from_pandas(frame().drop(columns="y"), npartitions=1)
    with pytest.raises(ValueError, match=r"no column 'y' in the catalog.*y=\.\.\."):
        correct_catalog(df)
    with pytest.raises(ValueError, match="no column 'xpos'"):
        correct_frame(frame(), x="xpos")


def test_missing_or_unknown_filter_names_the_row():
    with pytest.raises(ValueError, match="'filter', row 1: the filter is missing"):
        correct_frame(frame(filter=["F606W", None, "F606W"]))
    with pytest.raises(ValueError, match=r"'filter', row 2: .*F999W"):
        correct_frame(frame(filter=["F606W", "F606W", "F999W"]))


def test_missing_positions_give_nan_not_numbers():
    f = frame(x=pd.array([100.0, None, 300.0], dtype="Float64"))
    out = correct_frame(f)
    assert np.isnan(out["X"][1]) and np.isnan(out["Y"][1])
    assert np.isfinite(out["X"][[0, 2]]).all()


def test_dictionary_encoded_filter_written_by_pyarrow(tmp_path):
    f = frame()
    table = pa.table({"x": f.x, "y": f.y, "chip": f.chip,
                      "filter": pa.array(f["filter"]).dictionary_encode()})
    pq.write_table(table, tmp_path / "dict.parquet")
    correct_catalog(tmp_path / "dict.parquet", tmp_path / "out")
    got = dd.read_parquet(tmp_path / "out").compute()
    expected = correct_frame(f)
    np.testing.assert_array_equal(got["X"], expected["X"])
    assert list(got["filter"]) == list(f["filter"])


def _write_source(tmp_path, n=10):
    src = tmp_path / "in.parquet"
    frame().sample(n, replace=True, random_state=1).to_parquet(src, index=False)
    return src


def test_output_directory_with_earlier_output_is_refused_then_cleared(tmp_path):
    out = tmp_path / "out"
    correct_catalog(_write_source(tmp_path, 1500), out)
    small = tmp_path / "small"
    small.mkdir()
    src = _write_source(small, 10)
    with pytest.raises(FileExistsError, match="overwrite=True"):
        correct_catalog(src, out)
    assert len(dd.read_parquet(out)) == 1500  # untouched
    correct_catalog(src, out, overwrite=True)
    assert len(dd.read_parquet(out)) == 10  # the old part files are gone


def test_output_directory_is_refused_for_a_dask_frame_too(tmp_path):
    out = tmp_path / "out"
    df = dd.from_pandas(frame(), npartitions=1)
    correct_catalog(df, out)
    with pytest.raises(FileExistsError):
        correct_catalog(df, out)


def test_output_equal_to_the_source_is_refused(tmp_path):
    src = tmp_path / "cat"
    dd.from_pandas(frame(), npartitions=1).to_parquet(src, write_index=False)
    with pytest.raises(ValueError, match="is the input catalog"):
        correct_catalog(src, src, overwrite=True)
    assert len(dd.read_parquet(src)) == 3


def test_one_partition_per_row_group(tmp_path):
    n = 5000
    big = frame().sample(n, replace=True, random_state=2)
    pq.write_table(pa.Table.from_pandas(big, preserve_index=False), tmp_path / "big.parquet",
                   row_group_size=1000)
    result = correct_catalog(tmp_path / "big.parquet")
    assert result.npartitions == 5
    got = result.compute()
    np.testing.assert_array_equal(got["X"], correct_frame(big.reset_index(drop=True))["X"])
