"""``wfc3gwcs correct``: add meta-frame columns X, Y to a table of raw positions."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from astropy.table import Table

from ..conventions import ORIGINS, to_paper_offset
from ..distortion import distortion_model
from ..solution import FILTERS
from ..solutions import solution_for
from ._many import add_solution_argument, load_solution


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
    p.add_argument("--overwrite", action="store_true", help="replace an existing output")
    add_solution_argument(p)
    p.set_defaults(func=run)


def _read(path: Path) -> Table:
    if not path.exists():
        raise OSError(f"no such table: {path}")
    fmt = {".csv": "ascii.csv", ".ecsv": "ascii.ecsv"}.get(path.suffix.lower())
    return Table.read(path, format=fmt) if fmt else Table.read(path)


def run(args: argparse.Namespace) -> int:
    table = _read(args.table)
    for col in (args.x_column, args.y_column):
        if col not in table.colnames:
            raise ValueError(f"column {col!r} not in {args.table} (columns: {table.colnames})")
    if (args.chip is None) == (args.chip_column is None):
        raise ValueError("give exactly one of --chip or --chip-column")
    if args.chip_column is not None:
        if args.chip_column not in table.colnames:
            raise ValueError(f"column {args.chip_column!r} not in {args.table}"
                             f" (columns: {table.colnames})")
        chips = np.asarray(table[args.chip_column])
    else:
        chips = np.full(len(table), args.chip)
    bad = ~np.isin(chips, (1, 2))
    if bad.any():
        raise ValueError(f"chip must be 1 or 2; row {int(np.argmax(bad))} has {chips[bad][0]!r}")
    # Model input is astropy 0-based: shift from the user's convention.
    shift = to_paper_offset(args.origin) - to_paper_offset("0")
    x = np.asarray(table[args.x_column], dtype=float) + shift
    y = np.asarray(table[args.y_column], dtype=float) + shift
    X, Y = np.full(len(table), np.nan), np.full(len(table), np.nan)
    solution = load_solution(args)
    for chip in (1, 2):
        sel = chips == chip
        if sel.any():
            sol = solution_for(solution, args.filter, chip,
                               what=f"--filter {args.filter.upper()} chip {chip}")
            X[sel], Y[sel] = distortion_model(args.filter, chip, solution=sol)(x[sel], y[sel])
    table["X"], table["Y"] = X, Y
    table["X"].description = "meta-frame x, Bellini et al. (2011), paper convention"
    table["Y"].description = "meta-frame y, Bellini et al. (2011), paper convention"
    table.meta["WFC3GWCS"] = f"meta frame of Bellini et al. (2011), filter {args.filter.upper()}"
    out = args.output or args.table.with_name(args.table.stem + "_meta" + args.table.suffix)
    fmt = {".csv": "ascii.csv", ".ecsv": "ascii.ecsv"}.get(out.suffix.lower())
    table.write(out, format=fmt, overwrite=args.overwrite) if fmt else table.write(
        out, overwrite=args.overwrite)
    print(f"wrote {len(table)} rows with X, Y (meta frame, paper convention) to {out}")
    return 0
