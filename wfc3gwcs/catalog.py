"""Correcting positions at scale: arrays (numpy or dask) and catalogs (Parquet, dask).

* :func:`correct` maps raw positions of one filter and chip to the meta frame; a dask
  array input gives a lazy dask array output (nothing is computed until asked).
* :func:`correct_catalog` adds meta (and, given WCSs, sky) columns to a catalog of
  ``x, y, chip, filter`` rows: a Parquet file or directory, or a dask DataFrame, written as
  Parquet partition by partition, one partition per Parquet row group, so the memory used
  is bounded by the row-group size times the number of workers, not by the catalog. It
  runs on whatever dask scheduler is active (threads by default; a ``dask.distributed``
  Client when one exists).

Measured (2 cores, a 2e7-row, 334 MB Parquet file of 20 row groups written by pyarrow's
defaults, columns x, y, chip, filter): peak resident memory 0.68 GB on the synchronous
scheduler and 0.95 GB on the default threaded one (20-22 s); with dask's
``split_row_groups="infer"`` (the earlier default) the file was one partition and the peak
4.6 GB. Bad rows are never turned into numbers: off-chip, NaN and missing positions give
NaN, and a bad chip, filter or a missing column raises ``ValueError`` naming it.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._masks import split_mask
from .conventions import to_paper_offset
from .distortion import distortion_model
from .fast.fused import is_dask, lazy_pair
from .solution import normalize_chip, normalize_filter
from .solutions import solution_for

__all__ = ["correct", "correct_catalog", "correct_frame"]


def _is_masked(a) -> bool:
    return split_mask(a)[1] is not None


def _unmasked(a) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(values, mask)`` of a numpy masked array, astropy ``Masked`` or plain array."""
    data, mask = split_mask(a)
    data = np.asarray(data)
    return data, np.zeros(data.shape, dtype=bool) if mask is None else mask


def _as_float(values, what: str) -> np.ndarray:
    arr = np.asarray(values)
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number)
                                   or arr.dtype == bool):
        try:
            arr = arr.astype(float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{what} must hold numbers (pixels), got {arr.dtype}"
                             f" values such as {arr.ravel()[:3].tolist()!r}") from exc
    if arr.dtype == bool:
        raise ValueError(f"{what} must hold numbers (pixels), got booleans")
    return arr.astype(float)


def correct(x, y, *, filter: str, chip: int, origin: str | int = "0", solution=None):
    """Return meta-frame ``(X, Y)`` (paper convention) of raw positions ``(x, y)``.

    Parameters
    ----------
    x, y : array_like, numpy masked array, astropy ``MaskedColumn`` or dask.array.Array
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
        or non-finite positions raise ``ValueError`` (numpy) or give NaN (dask, evaluated
        per chunk). A masked input (numpy masked array, astropy ``MaskedColumn`` or
        ``Masked``) gives numpy masked arrays masked where either input is masked (their
        data there are NaN); only the unmasked points are evaluated (and checked).
    """
    shift = to_paper_offset(origin) - to_paper_offset("0")
    sol = solution_for(solution, filter, chip, what="the positions")
    if is_dask(x) or is_dask(y):
        model = distortion_model(filter, chip, solution=sol, bounds_error=False)
        return lazy_pair(lambda a, b: model(a + shift, b + shift), x, y)
    model = distortion_model(filter, chip, solution=sol)
    if _is_masked(x) or _is_masked(y):
        # the fused model evaluates (and checks) only the unmasked points and masks its
        # outputs where either input is masked
        (xv, xm), (yv, ym) = _unmasked(x), _unmasked(y)
        return model(np.ma.array(_as_float(xv, "x") + shift, mask=xm),
                     np.ma.array(_as_float(yv, "y") + shift, mask=ym))
    return model(_as_float(x, "x") + shift, _as_float(y, "y") + shift)


def _show(value) -> str:
    return repr(value.item() if isinstance(value, np.generic) else value)


def _where(i: int, partition_info: dict | None) -> str:
    if partition_info is not None and "number" in partition_info:
        return f"row {i} of partition {partition_info['number']}"
    return f"row {i}"


def _missing_column(name: str, option: str, columns) -> ValueError:
    return ValueError(f"no column {name!r} in the catalog (columns: {list(columns)}); name"
                      f" the column with {option}=...")


def _numbers(frame, name: str, option: str, partition_info=None) -> np.ndarray:
    """Return column ``name`` as float64, missing values (NaN, None, pd.NA) as NaN.

    Text that is not a number and booleans raise ``ValueError`` naming column and row.
    """
    import pandas as pd

    if name not in frame.columns:
        raise _missing_column(name, option, frame.columns)
    column = frame[name]
    if pd.api.types.is_bool_dtype(column.dtype):
        raise ValueError(f"column {name!r} holds booleans; needs numbers")
    values = pd.to_numeric(column, errors="coerce")
    bad = np.asarray(values.isna() & column.notna())
    if column.dtype == object:  # True/False among numbers are not numbers either
        bad = bad | np.asarray(column.map(lambda v: isinstance(v, (bool, np.bool_))),
                               dtype=bool)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"column {name!r}, {_where(i, partition_info)}: {_show(column.iloc[i])}"
                         " is not a number")
    return values.to_numpy(dtype=float, na_value=np.nan)


def _chips(frame, name: str, partition_info=None) -> np.ndarray:
    """Return the chip column as int (1 or 2); anything else raises naming column and row."""
    values = _numbers(frame, name, "chip", partition_info)
    bad = ~np.isin(values, (1.0, 2.0))
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"column {name!r}, {_where(i, partition_info)}: chip"
                         f" {_show(frame[name].iloc[i])}; needs 1 (chip[1] = UVIS2) or 2"
                         " (chip[2] = UVIS1) on every row")
    return values.astype(int)


def _filters(frame, name: str, filter: str | None, partition_info=None) -> np.ndarray:
    """Return the canonical filter of every row (refusing unknown or missing ones)."""
    import pandas as pd

    n = len(frame)
    if name not in frame.columns:
        if filter is None:
            raise ValueError(f"no column {name!r} in the catalog (columns:"
                             f" {list(frame.columns)}) and no filter= given; name the"
                             " column with filter_column=... or give filter=...")
        return np.full(n, normalize_filter(filter))
    column = frame[name]
    missing = np.asarray(column.isna())
    if missing.any():
        i = int(np.argmax(missing))
        raise ValueError(f"column {name!r}, {_where(i, partition_info)}: the filter is"
                         f" missing ({_show(column.iloc[i])})")
    names = np.asarray(column.astype(str) if isinstance(column.dtype, pd.CategoricalDtype)
                       else column).astype(str)
    out = np.empty(n, dtype=object)
    for value in np.unique(names):
        try:
            canonical = normalize_filter(value)
        except ValueError as exc:
            i = int(np.argmax(names == value))
            raise ValueError(f"column {name!r}, {_where(i, partition_info)}: {exc}") from exc
        out[names == value] = canonical
    return out


def correct_frame(frame, *, origin: str | int = "0", wcs: Mapping[Any, Any] | None = None,
                  filter: str | None = None, x: str = "x", y: str = "y",
                  chip: str = "chip", filter_column: str = "filter", solution=None,
                  partition_info: dict | None = None):
    """Return a pandas DataFrame with meta columns ``X, Y`` (and ``ra, dec``) added.

    Rows are grouped by chip and filter; positions use ``origin`` (see :func:`correct`);
    off-chip, NaN or missing (``None``, ``pd.NA``) positions get NaN. ``wcs`` maps a chip
    (1 or 2) to a WCS whose detector frame takes the same positions in astropy pixels (e.g.
    ``ExposureWCS.wcs`` values keyed by chip): ``ra, dec`` (ICRS degrees) are added from
    it. ``filter`` overrides a missing filter column. A missing column, a chip other than
    1 or 2 (1.7, NaN, missing), a missing or unknown filter, or text in a position column
    raise ``ValueError`` naming the column and the row. A categorical (e.g. Parquet
    dictionary-encoded) filter column comes back as plain strings. ``solution`` replaces
    the bundled solution (see :func:`correct`).
    """
    import pandas as pd

    for name, option in ((x, "x"), (y, "y"), (chip, "chip")):
        if name not in frame.columns:
            raise _missing_column(name, option, frame.columns)
    out = frame.copy()
    n = len(out)
    X, Y = np.full(n, np.nan), np.full(n, np.nan)
    ra, dec = np.full(n, np.nan), np.full(n, np.nan)
    shift = to_paper_offset(origin) - to_paper_offset("0")
    chips = _chips(out, chip, partition_info)
    filters = _filters(out, filter_column, filter, partition_info)
    if filter_column in out.columns and isinstance(out[filter_column].dtype,
                                                   pd.CategoricalDtype):
        out[filter_column] = out[filter_column].astype(str)
    xs = _numbers(out, x, "x", partition_info) + shift
    ys = _numbers(out, y, "y", partition_info) + shift
    for name in np.unique(filters):
        for c in np.unique(chips):
            sel = (filters == name) & (chips == c)
            if not sel.any():
                continue
            sol = solution_for(solution, name, int(c), what=f"rows of chip {int(c)}")
            model = distortion_model(name, normalize_chip(int(c)), solution=sol,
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


def _same_path(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def _check_output(source, output: Path, overwrite: bool) -> None:
    if isinstance(source, (str, Path)) and _same_path(Path(source), output):
        raise ValueError(f"the output {output} is the input catalog; write elsewhere")
    if not output.exists():
        return
    if output.is_dir() and not any(output.iterdir()):
        return
    if not overwrite:
        raise FileExistsError(f"{output} exists and is not empty (an earlier output?);"
                              " pass overwrite=True to replace its content")
    if not output.is_dir():
        output.unlink()


def correct_catalog(source, output: str | Path | None = None, *, origin: str | int = "0",
                    wcs: Mapping[Any, Any] | None = None, filter: str | None = None,
                    compute: bool = True, solution=None, overwrite: bool = False,
                    split_row_groups: bool | str | int = True, **columns):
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
    overwrite : bool
        Replace the content of an existing, non-empty ``output`` (default: refuse with
        ``FileExistsError``; old part files are never mixed with new ones).
    split_row_groups : bool, "infer" or int
        Passed to :func:`dask.dataframe.read_parquet`: by default one partition per
        Parquet row group, so the memory used is bounded by the row-group size (pyarrow
        writes at most 1,048,576 rows per group), not by the file's size.

    Returns
    -------
    dask.dataframe.DataFrame or the write's result
        The corrected catalog (lazy) when ``output`` is None.

    Raises
    ------
    ValueError
        For a missing column (checked before anything is computed), or when computed a
        bad chip, filter or position naming the column, row and partition (see
        :func:`correct_frame`).
    """
    import dask.dataframe as dd
    import pandas as pd

    if isinstance(source, (str, Path)):
        if output is not None:  # before anything is read
            _check_output(source, Path(output), overwrite)
        frame = dd.read_parquet(source, split_row_groups=split_row_groups)
    else:
        frame = source
    names = {"x": columns.get("x", "x"), "y": columns.get("y", "y"),
             "chip": columns.get("chip", "chip")}
    for option, name in names.items():
        if name not in frame.columns:
            raise _missing_column(name, option, frame.columns)
    filter_column = columns.get("filter_column", "filter")
    if filter_column not in frame.columns and filter is None:
        raise ValueError(f"no column {filter_column!r} in the catalog (columns:"
                         f" {list(frame.columns)}) and no filter= given")
    meta = frame._meta.copy()
    if filter_column in meta.columns and isinstance(meta[filter_column].dtype,
                                                    pd.CategoricalDtype):
        meta[filter_column] = meta[filter_column].astype(str)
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
    if not isinstance(source, (str, Path)):
        _check_output(None, Path(output), overwrite)
    return result.to_parquet(str(output), compute=compute, write_index=False,
                             overwrite=overwrite and Path(output).exists())
