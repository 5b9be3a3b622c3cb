"""Correcting positions at scale: arrays (numpy or dask) and catalogs (Parquet, dask).

* :func:`correct` maps raw positions of one filter and chip to the meta frame; a dask
  array input gives a lazy dask array output (nothing is computed until asked).
* :func:`correct_catalog` adds meta (and, given WCSs, sky) columns to a catalog of
  ``x, y, chip, filter`` rows: a Parquet file or directory, or a dask DataFrame, written as
  Parquet partition by partition, so the catalog never needs to fit in memory. It runs on
  whatever dask scheduler is active (threads by default; a ``dask.distributed`` Client
  when one exists).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .conventions import to_paper_offset
from .distortion import distortion_model
from .fast.fused import is_dask, lazy_pair
from .solution import normalize_chip, normalize_filter
from .solutions import solution_for

__all__ = ["correct", "correct_catalog", "correct_frame"]


def correct(x, y, *, filter: str, chip: int, origin: str | int = "0", solution=None):
    """Return meta-frame ``(X, Y)`` (paper convention) of raw positions ``(x, y)``.

    Parameters
    ----------
    x, y : array_like or dask.array.Array
        Raw positions on the chip in the convention ``origin``.
    filter : str
        One of :data:`wfc3gwcs.FILTERS`.
    chip : int
        1 (chip[1] = UVIS2) or 2 (chip[2] = UVIS1).
    origin : {"0", "1", "paper"}
        Pixel convention of ``x, y``: ``"0"`` astropy (centre of first pixel at 0,
        default), ``"1"`` FITS, ``"paper"`` Bellini et al. (at 0.5).
    solution : Solution, mapping {chip: Solution} or ASDF path, optional
        Your own solution instead of the bundled one (see :mod:`wfc3gwcs.solutions`);
        refused if it is for another filter or lacks ``chip``.

    Returns
    -------
    X, Y
        Same type and shape as the inputs (dask arrays stay lazy, chunk by chunk). Off-chip
        positions raise ``ValueError`` (numpy) or give NaN (dask, evaluated per chunk).
    """
    shift = to_paper_offset(origin) - to_paper_offset("0")
    sol = solution_for(solution, filter, chip, what="the positions")
    if is_dask(x) or is_dask(y):
        model = distortion_model(filter, chip, solution=sol, bounds_error=False)
        return lazy_pair(lambda a, b: model(a + shift, b + shift), x, y)
    model = distortion_model(filter, chip, solution=sol)
    return model(np.asarray(x, dtype=float) + shift, np.asarray(y, dtype=float) + shift)


def correct_frame(frame, *, origin: str | int = "0", wcs: Mapping[Any, Any] | None = None,
                  filter: str | None = None, x: str = "x", y: str = "y",
                  chip: str = "chip", filter_column: str = "filter", solution=None):
    """Return a pandas DataFrame with meta columns ``X, Y`` (and ``ra, dec``) added.

    Rows are grouped by chip and filter; positions use ``origin`` (see :func:`correct`);
    off-chip rows get NaN. ``wcs`` maps a chip (1 or 2) to a WCS whose detector frame takes
    the same positions in astropy pixels (e.g. ``ExposureWCS.wcs`` values keyed by chip):
    ``ra, dec`` (ICRS degrees) are added from it. ``filter`` overrides a missing filter
    column. ``solution`` replaces the bundled solution (see :func:`correct`).
    """
    out = frame.copy()
    n = len(out)
    X, Y = np.full(n, np.nan), np.full(n, np.nan)
    ra, dec = np.full(n, np.nan), np.full(n, np.nan)
    shift = to_paper_offset(origin) - to_paper_offset("0")
    chips = np.asarray(out[chip])
    if filter_column in out.columns:
        filters = np.asarray(out[filter_column]).astype(str)
    elif filter is not None:
        filters = np.full(n, normalize_filter(filter))
    else:
        raise ValueError(f"no column {filter_column!r} and no filter= given")
    xs = np.asarray(out[x], dtype=float) + shift
    ys = np.asarray(out[y], dtype=float) + shift
    for name in np.unique(filters):
        canonical = normalize_filter(name)
        for c in np.unique(chips):
            sel = (filters == name) & (chips == c)
            sol = solution_for(solution, canonical, int(c), what=f"rows of chip {int(c)}")
            model = distortion_model(canonical, normalize_chip(int(c)), solution=sol,
                                     bounds_error=False)
            X[sel], Y[sel] = model(xs[sel], ys[sel])
            if wcs is not None:
                if int(c) not in wcs:
                    raise ValueError(f"no WCS for chip {int(c)}; given for {sorted(wcs)}")
                ra[sel], dec[sel] = wcs[int(c)](xs[sel], ys[sel])
    out["X"], out["Y"] = X, Y
    if wcs is not None:
        out["ra"], out["dec"] = ra, dec
    return out


def correct_catalog(source, output: str | Path | None = None, *, origin: str | int = "0",
                    wcs: Mapping[Any, Any] | None = None, filter: str | None = None,
                    compute: bool = True, solution=None, **columns):
    """Add meta (and sky) columns to a catalog larger than memory, partition by partition.

    Parameters
    ----------
    source : str, Path or dask.dataframe.DataFrame
        Parquet file/directory or a dask DataFrame with columns ``x, y, chip, filter``
        (names changeable through ``columns``: ``x=, y=, chip=, filter_column=``).
    output : str or Path, optional
        Parquet directory to write. Without it the lazy dask DataFrame is returned.
    origin, wcs, filter, solution
        As for :func:`correct_frame` (``filter`` is used when the catalog has no filter
        column).
    compute : bool
        With ``output``: write now (default) or return the delayed write.

    Returns
    -------
    dask.dataframe.DataFrame or the write's result
        The corrected catalog (lazy) when ``output`` is None.
    """
    import dask.dataframe as dd

    frame = dd.read_parquet(source) if isinstance(source, (str, Path)) else source
    meta = frame._meta.copy()
    meta["X"], meta["Y"] = np.float64(0), np.float64(0)
    if wcs is not None:
        meta["ra"], meta["dec"] = np.float64(0), np.float64(0)
    if solution is not None:
        from .solutions import solutions_by_chip

        solution = solutions_by_chip(solution)  # read an ASDF file once, not per partition
    result = frame.map_partitions(correct_frame, origin=origin, wcs=wcs, filter=filter,
                                  solution=solution, meta=meta.iloc[:0], **columns)
    if output is None:
        return result
    return result.to_parquet(str(output), compute=compute, write_index=False)
