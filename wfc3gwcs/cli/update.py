"""``wfc3gwcs update``: write copies of _flt/_flc images whose WCS is this package's.

Each SCI extension's primary WCS becomes the Bellini et al. (2011) solution as TAN-SIP plus
look-up tables (CPDIS/WCSDVARR and D2IMARR) that astropy.wcs and drizzlepac read; the
previous WCS is kept as an alternate. The inputs are never modified.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..wcs.fits import FIT_STEP
from ..wcs.update import DEFAULT_WCSNAME, update_fits
from ._many import (
    add_batch_arguments,
    add_solution_argument,
    exit_code,
    images,
    load_solution,
    run_many,
    stem,
)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "update", help="write a copy of _flt/_flc images with this package's WCS in FITS",
        description=("Write a copy of each WFC3/UVIS _flt/_flc image whose SCI extensions"
                     " carry the Bellini et al. (2011) solution as a FITS WCS (TAN-SIP +"
                     " CPDIS/D2IM look-up tables, read by astropy.wcs and drizzlepac), the"
                     " previous WCS kept as an alternate. The input is never modified."),
    )
    p.add_argument("image", nargs="+", help="_flt/_flc file(s) or glob pattern(s)")
    p.add_argument("-o", "--output", type=Path,
                   help="output file (one image only; default IMAGE stem + '_gwcs.fits')")
    p.add_argument("--output-dir", type=Path,
                   help="directory for the outputs (default: next to each input)")
    p.add_argument("--wcsname", default=DEFAULT_WCSNAME,
                   help=f"WCSNAME of the new WCS (default {DEFAULT_WCSNAME})")
    add_solution_argument(p)
    p.add_argument("--fix-scale", action="store_true",
                   help="hold the scale at 39.773 mas/pixel x VAFACTOR (default: fit it)")
    p.add_argument("--step", type=int, default=FIT_STEP,
                   help=f"grid step of the pointing fit over each chip (default {FIT_STEP})")
    p.add_argument("--filter", help="use this filter's solution instead of the header's FILTER")
    p.add_argument("--nearest-filter", action="store_true",
                   help="if FILTER has no solution, use the nearest filter in wavelength")
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    add_batch_arguments(p)
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress line on stderr (default: on a terminal with 5+ images)")
    p.set_defaults(func=run)


def output_for(image: Path, args: argparse.Namespace) -> Path:
    """The output of ``image``: ``-o``, or ``[--output-dir/]IMAGE-stem_gwcs.fits``."""
    if args.output is not None:
        return args.output
    directory = args.output_dir if args.output_dir is not None else image.parent
    return directory / f"{stem(image)}_gwcs.fits"


def run(args: argparse.Namespace) -> int:
    paths = images(args)
    solution = load_solution(args)
    if args.output_dir is not None and not args.output_dir.is_dir():
        raise FileNotFoundError(f"--output-dir {args.output_dir}: no such directory")
    return exit_code(run_many("update", update_one, paths, args, solution))


def update_one(image: Path, args: argparse.Namespace, solution=None) -> Path:
    """Write one image's copy and print its figures; return the output path."""
    from ..wcs.update import is_written_back

    if not image.is_file():
        raise FileNotFoundError(f"no such file: {image}")
    out = output_for(image, args)
    overwrite = args.overwrite
    if args.skip_existing and out.exists():
        if is_written_back(out):
            print(f"wfc3gwcs update: {image.name}: {out} is complete; skipped")
            return out
        overwrite = True  # an incomplete output of an interrupted run
    if out.exists() and not overwrite:
        raise FileExistsError(f"{out} exists; pass --overwrite to replace it")
    result = update_fits(image, out, solution=solution, wcsname=args.wcsname,
                         overwrite=overwrite, fix_scale=args.fix_scale, step=args.step,
                         filter=args.filter, use_nearest_filter=args.nearest_filter)
    print(f"wfc3gwcs update: {image.name} -> {out}")
    for line in result.summary().splitlines():
        print(f"  {line}")
    return out
