"""Scale: dask arrays stay lazy; Parquet catalogs through dask, on a LocalCluster too."""

import dask.array as da
import dask.dataframe as dd
import numpy as np
import pandas as pd
import pytest
from dask import distributed

import wfc3gwcs
from wfc3gwcs.examples import example_wcs


def test_correct_numpy_matches_distortion_model(rng):
    x, y = rng.uniform(0, 4095, 1000), rng.uniform(0, 2050, 1000)
    X, Y = wfc3gwcs.correct(x, y, filter="F814W", chip=2)
    Xm, Ym = wfc3gwcs.distortion_model("F814W", 2)(x, y)
    np.testing.assert_array_equal(X, Xm)
    np.testing.assert_array_equal(Y, Ym)
    X1, _ = wfc3gwcs.correct(x + 1, y + 1, filter="F814W", chip=2, origin="1")
    np.testing.assert_allclose(X1, Xm, rtol=0, atol=1e-9)


def test_correct_dask_is_lazy_and_identical(rng):
    x, y = rng.uniform(0, 4095, 100_000), rng.uniform(0, 2050, 100_000)
    calls = []

    def source(block):
        calls.append(block.size)  # runs only when the graph is computed
        return block

    dx = da.from_array(x, chunks=30_000).map_blocks(source, meta=np.array((), dtype=float))
    dy = da.from_array(y, chunks=30_000)
    model = wfc3gwcs.distortion_model("F606W", 1)
    X, Y = wfc3gwcs.correct(dx, dy, filter="F606W", chip=1)
    assert isinstance(X, da.Array) and X.shape == x.shape
    assert calls == []
    np.testing.assert_array_equal(X.compute(), model(x, y)[0])
    assert sum(calls) == x.size
    np.testing.assert_array_equal(Y.compute(), model(x, y)[1])


def test_models_and_wcs_take_dask_arrays_lazily(rng):
    x, y = rng.uniform(0, 4095, 50_000), rng.uniform(0, 2050, 50_000)
    dx, dy = da.from_array(x, chunks=20_000), da.from_array(y, chunks=20_000)
    model = wfc3gwcs.distortion_model("F438W", 2)
    X, Y = model(dx, dy)
    assert isinstance(X, da.Array) and isinstance(Y, da.Array)
    np.testing.assert_array_equal(X.compute(), model(x, y)[0])
    w = example_wcs()
    ra, dec = w(dx, dy)
    assert isinstance(ra, da.Array)
    ra_np, dec_np = w(x, y)
    np.testing.assert_array_equal(ra.compute(), ra_np)
    xi, yi = w.invert(ra, dec)
    assert isinstance(xi, da.Array)
    np.testing.assert_array_equal(xi.compute(), w.invert(ra_np, dec_np)[0])
    np.testing.assert_array_equal(yi.compute(), w.invert(ra_np, dec_np)[1])
    rv, dv = w.pixel_to_world_values(dx, dy)
    assert isinstance(rv, da.Array) and isinstance(dv, da.Array)


def _catalog(rng, n=40_000):
    return pd.DataFrame({
        "x": rng.uniform(-3, 4098, n), "y": rng.uniform(0, 2050, n),
        "chip": rng.integers(1, 3, n),
        "filter": rng.choice(["F606W", "f814w"], n),
    })


def test_correct_catalog_parquet_on_local_cluster(tmp_path, rng):
    frame = _catalog(rng)
    src = tmp_path / "in.parquet"
    dd.from_pandas(frame, npartitions=4).to_parquet(src, write_index=False)
    w = example_wcs()
    wcs = {1: w, 2: w}
    expected = wfc3gwcs.catalog.correct_frame(frame, wcs=wcs)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster):
        wfc3gwcs.correct_catalog(src, tmp_path / "out.parquet", wcs=wcs)
    got = pd.read_parquet(tmp_path / "out.parquet")
    assert list(got.columns) == ["x", "y", "chip", "filter", "X", "Y", "ra", "dec"]
    got = got.sort_values(["x", "y"]).reset_index(drop=True)
    expected = expected.sort_values(["x", "y"]).reset_index(drop=True)
    for col in ("X", "Y", "ra", "dec"):
        np.testing.assert_array_equal(got[col].to_numpy(), expected[col].to_numpy())
    # off-chip rows (x < -0.5 or > 4095.5) are NaN, the rest finite
    off = (frame["x"] < -0.5) | (frame["x"] > 4095.5)
    assert off.any()
    exp_sorted = frame.assign(off=off).sort_values(["x", "y"])["off"].to_numpy()
    assert np.isnan(got["X"].to_numpy()[exp_sorted]).all()
    assert np.isfinite(got["X"].to_numpy()[~exp_sorted]).all()
    # per-row check against distortion_model
    row = got[(got["chip"] == 2) & (got["filter"] == "F606W") & (got["x"] > 0)].iloc[0]
    X, Y = wfc3gwcs.distortion_model("F606W", 2)(row["x"], row["y"])
    assert (row["X"], row["Y"]) == (X, Y)


def test_correct_catalog_lazy_and_errors(rng):
    frame = dd.from_pandas(_catalog(rng, 1000), npartitions=2)
    lazy = wfc3gwcs.correct_catalog(frame)
    assert isinstance(lazy, dd.DataFrame)
    assert "X" in lazy.columns
    bad = dd.from_pandas(_catalog(rng, 100).assign(filter="F999W"), npartitions=1)
    with pytest.raises(ValueError, match="F999W"):
        wfc3gwcs.correct_catalog(bad).compute()
    with pytest.raises(ValueError, match="no WCS for chip"):
        wfc3gwcs.correct_catalog(frame, wcs={1: example_wcs()}).compute()
