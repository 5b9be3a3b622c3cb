"""``wfc3gwcs correct``: add meta-frame columns X, Y to a table of raw positions."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from astropy.table import Table

from ..conventions import ORIGINS, to_paper_offset
from ..distortion import distortion_model
from ..solution import FILTERS, normalize_filter
from ..solutions import solution_for
from . import _options
from ._many import load_solution


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "correct",
        help="add meta-frame X, Y columns to a table of raw x, y",
        description=(
            "Read a CSV/ECSV/FITS table with raw positions and write it with the meta-frame "
            "columns X, Y added (paper convention: centre of pixel (1,1) at (0.5,0.5))."
        ),
    )
    p.add_argument("table", type=Path, help="input table (.csv, .ecsv, .fits)")
    p.add_argument("--filter", required=True, help=f"one of {', '.join(FILTERS)}")
    p.add_argument("--chip", type=int, choices=(1, 2),
                   help="chip of every row (1 = chip[1] = UVIS2, 2 = UVIS1)")
    p.add_argument("--chip-column", help="column holding the chip (1 or 2) of each row")
    p.add_argument("--x-column", default="x", help="column of raw x (default: x)")
    p.add_argument("--y-column", default="y", help="column of raw y (default: y)")
    p.add_argument("--origin", choices=ORIGINS, default="0",
                   help="pixel convention of x, y: 0 = astropy (centre of first pixel at 0, "
                        "default), 1 = FITS (at 1), paper = Bellini et al. (at 0.5)")
    p.add_argument("-o", "--output", type=Path,
                   help="output table (default: INPUT stem + '_meta' + suffix)")
    p.add_argument("--off-chip", choices=("error", "nan"), default="error",
                   help="rows whose position is blank, NaN or off the chip: 'error' (default)"
                        " refuses the table naming the rows; 'nan' writes NaN for X, Y there")
    p.add_argument("--overwrite", action="store_true",
                   help="replace an existing output (never the input table)")
    _options.add_solution(p)
    p.set_defaults(func=run)


def _read(path: Path) -> Table:
    if not path.exists():
        raise OSError(f"no such table: {path}")
    fmt = {".csv": "ascii.csv", ".ecsv": "ascii.ecsv"}.get(path.suffix.lower())
    return Table.read(path, format=fmt) if fmt else Table.read(path)


def _rows(mask: np.ndarray, limit: int = 10) -> str:
    """``"rows 3, 7 (2 rows)"``: the 0-based data rows (header excluded) where ``mask``."""
    rows = np.flatnonzero(mask)
    shown = ", ".join(str(r) for r in rows[:limit])
    more = f", ... ({rows.size} rows)" if rows.size > limit else ""
    return f"row{'s' if rows.size > 1 else ''} {shown}{more}"


def _values(table: Table, name: str, path: Path) -> np.ndarray:
    """Column ``name`` as float64 with NaN where it is blank (masked) or NaN.

    Text that is not a number raises ``ValueError`` naming the rows.
    """
    column = table[name]
    mask = np.asarray(getattr(column, "mask", np.zeros(len(column), dtype=bool)), dtype=bool)
    data = np.ma.getdata(column) if np.ma.isMaskedArray(column) else np.asarray(column)
    if data.dtype.kind == "b":
        raise ValueError(f"column {name!r} of {path} holds booleans; needs numbers")
    if data.dtype.kind in "iuf":
        values = data.astype(float)
    else:
        values = np.full(len(column), np.nan)
        bad = np.zeros(len(column), dtype=bool)
        for i, v in enumerate(data):
            if mask[i]:
                continue
            try:
                values[i] = float(v)
            except (TypeError, ValueError):
                bad[i] = True
        if bad.any():
            first = data[np.flatnonzero(bad)[0]]
            raise ValueError(f"column {name!r} of {path}: {_rows(bad)} not a number (e.g."
                             f" {str(first)!r})")
    values[mask] = np.nan
    return values


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (b.exists() and a.samefile(b))
    except OSError:
        return False


def run(args: argparse.Namespace) -> int:
    filter = normalize_filter(args.filter)
    table = _read(args.table)
    out = args.output or args.table.with_name(args.table.stem + "_meta" + args.table.suffix)
    if _same_file(args.table, out):
        raise ValueError(f"the output {out} is the input table; give another -o/--output"
                         " (--overwrite never replaces the input)")
    for col, flag in ((args.x_column, "--x-column"), (args.y_column, "--y-column")):
        if col not in table.colnames:
            raise ValueError(f"column {col!r} not in {args.table} (columns: {table.colnames});"
                             f" name it with {flag}")
    if (args.chip is None) == (args.chip_column is None):
        raise ValueError("give exactly one of --chip or --chip-column")
    n = len(table)
    if args.chip_column is not None:
        if args.chip_column not in table.colnames:
            raise ValueError(f"column {args.chip_column!r} not in {args.table}"
                             f" (columns: {table.colnames})")
        chips = _values(table, args.chip_column, args.table)
        bad = np.isfinite(chips) & ~np.isin(chips, (1.0, 2.0))
        if bad.any():
            first = chips[bad][0]
            raise ValueError(f"column {args.chip_column!r} of {args.table}: chip must be 1 or"
                             f" 2; {_rows(bad)} hold other values (e.g. {first:g})")
    else:
        chips = np.full(n, float(args.chip))
    # Model input is astropy 0-based: shift from the user's convention.
    shift = to_paper_offset(args.origin) - to_paper_offset("0")
    x = _values(table, args.x_column, args.table) + shift
    y = _values(table, args.y_column, args.table) + shift
    missing = ~(np.isfinite(x) & np.isfinite(y) & np.isfinite(chips))
    X, Y = np.full(n, np.nan), np.full(n, np.nan)
    solution = load_solution(args)
    for chip in (1, 2):
        sel = (chips == chip) & ~missing
        if sel.any():
            sol = solution_for(solution, filter, chip, what=f"--filter {filter} chip {chip}")
            model = distortion_model(filter, chip, solution=sol, bounds_error=False)
            X[sel], Y[sel] = model(x[sel], y[sel])
    off = ~missing & ~(np.isfinite(X) & np.isfinite(Y))
    if args.off_chip == "error" and (missing.any() or off.any()):
        problems = []
        if missing.any():
            problems.append(f"{_rows(missing)} blank or NaN (x, y or chip)")
        if off.any():
            problems.append(f"{_rows(off)} outside the chip")
        raise ValueError(f"{args.table}: {'; '.join(problems)} (data rows counted from 0);"
                         " fix them, or pass --off-chip nan to write NaN for X, Y there")
    table["X"], table["Y"] = X, Y
    table["X"].description = "meta-frame x, Bellini et al. (2011), paper convention"
    table["Y"].description = "meta-frame y, Bellini et al. (2011), paper convention"
    table.meta["WFC3GWCS"] = f"meta frame of Bellini et al. (2011), filter {filter}"
    fmt = {".csv": "ascii.csv", ".ecsv": "ascii.ecsv"}.get(out.suffix.lower())
    table.write(out, format=fmt, overwrite=args.overwrite) if fmt else table.write(
        out, overwrite=args.overwrite)
    nan_rows = int((missing | off).sum())
    note = f" ({nan_rows} blank/NaN/off-chip rows written as NaN)" if nan_rows else ""
    print(f"wrote {len(table)} rows with X, Y (meta frame, paper convention) to {out}{note}")
    return 0
