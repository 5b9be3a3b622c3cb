"""``wfc3gwcs export``: write bundled solutions as ASDF solution documents."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..asdf.files import save
from ..solution import CHIPS, FILTERS, bundled_solution, normalize_filter
from . import _options


def default_name(filter: str, chip: int) -> str:
    """Return the file name ``export`` uses for a solution: ``f606w_chip1.asdf``."""
    return f"{normalize_filter(filter).lower()}_chip{chip}.asdf"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="write bundled solutions to ASDF files",
        description=(
            "Write the bundled Bellini et al. (2011) solution of one filter and chip, or all"
            f" {len(FILTERS) * len(CHIPS)} of them (--all), as ASDF solution documents"
            " (numbers, model chain with its inverse, provenance). The model chain takes"
            " astropy pixels (centre of first pixel at 0) and returns the meta frame in the"
            " paper's convention (centre of pixel (1,1) at (0.5,0.5))."
        ),
    )
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("--filter", help=f"one of {', '.join(FILTERS)} (any case)")
    which.add_argument("--all", action="store_true",
                       help="every filter and both chips; -o is then a directory")
    p.add_argument("--chip", type=int, choices=CHIPS,
                   help="1 = chip[1] = UVIS2 (CCDCHIP=2), 2 = chip[2] = UVIS1; required with"
                        " --filter")
    p.add_argument("-o", "--output", type=Path,
                   help="output file (default: FILTER_chipN.asdf), or with --all the output"
                        " directory (default: current directory; created if missing)")
    _options.add_overwrite(p)
    _options.add_portable(p, "the model chain (the solution's numbers and provenance as"
                             " plain metadata)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.all:
        if args.chip is not None:
            raise ValueError("--chip cannot be combined with --all (it exports both chips)")
        directory = args.output if args.output is not None else Path(".")
        if directory.exists() and not directory.is_dir():
            raise ValueError(f"with --all, -o must be a directory; {directory} is a file")
        directory.mkdir(parents=True, exist_ok=True)
        jobs = [(f, c, directory / default_name(f, c)) for f in FILTERS for c in CHIPS]
        if not args.overwrite:
            existing = [str(path) for _, _, path in jobs if path.exists()]
            if existing:
                raise FileExistsError(f"{len(existing)} file(s) exist, first {existing[0]};"
                                      " pass --overwrite to replace them")
    else:
        if args.chip is None:
            raise ValueError("--chip is required with --filter (1 or 2)")
        name = normalize_filter(args.filter)
        path = args.output if args.output is not None else Path(default_name(name, args.chip))
        if path.is_dir():
            raise ValueError(f"-o {path} is a directory; give a file name (or use --all)")
        jobs = [(name, args.chip, path)]
    for filter, chip, path in jobs:
        save(bundled_solution(filter, chip), path, overwrite=args.overwrite,
             portable=args.portable)
        print(f"wrote {path} ({filter} chip {chip})")
    return 0
