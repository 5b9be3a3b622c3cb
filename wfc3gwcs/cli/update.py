"""``wfc3gwcs update``: write copies of _flt/_flc images whose WCS is this package's.

Each SCI extension's primary WCS becomes the Bellini et al. (2011) solution as TAN-SIP plus
look-up tables (CPDIS/WCSDVARR and D2IMARR) that astropy.wcs and drizzlepac read; the
previous WCS is kept as an alternate. The inputs are never modified.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..wcs.update import DEFAULT_WCSNAME, update_fits
from . import _options
from ._many import (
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
    _options.add_images(p, "_flt/_flc")
    _options.add_outputs(p, "_gwcs.fits")
    p.add_argument("--wcsname", default=DEFAULT_WCSNAME,
                   help=f"WCSNAME of the new WCS (default {DEFAULT_WCSNAME})")
    _options.add_exposure(p)
    _options.add_overwrite(p)
    _options.add_batch(p)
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
                         overwrite=overwrite, **_options.exposure_kwargs(args))
    print(f"wfc3gwcs update: {image.name} -> {out}")
    for line in result.summary().splitlines():
        print(f"  {line}")
    return out
