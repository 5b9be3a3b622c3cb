"""``wfc3gwcs restore``: write copies of written-back images with their previous WCS again.

The WCS that ``wfc3gwcs update`` replaced is kept in the file as a headerlet; this puts it
back as the primary WCS (its SIP and look-up tables too). The inputs are never modified.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ..wcs.restore import restore_fits
from . import _options
from ._many import exit_code, images, run_many, stem


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "restore", help="write a copy of an updated image with its previous WCS restored",
        description=("Write a copy of each image written by 'wfc3gwcs update' whose primary"
                     " WCS is the one that update replaced (kept in the file as a stwcs"
                     " headerlet), or the headerlet --hdrname. The input is never modified."),
    )
    p.add_argument("image", nargs="+", help="file(s) written by 'wfc3gwcs update', or globs")
    p.add_argument("-o", "--output", type=Path,
                   help="output file (one image only; default IMAGE stem + '_restored.fits')")
    p.add_argument("--hdrname", help="HDRNAME of the headerlet to restore (default: the WCS"
                                     " the last 'wfc3gwcs update' replaced)")
    _options.add_overwrite(p)
    _options.add_progress(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    return exit_code(run_many("restore", restore_one, images(args), args))


def restore_one(image: Path, args: argparse.Namespace, solution=None) -> Path:
    """Write one image's restored copy; return its path."""
    if not image.is_file():
        raise FileNotFoundError(f"no such file: {image}")
    out = args.output or image.parent / f"{stem(image)}_restored.fits"
    name = restore_fits(image, out, hdrname=args.hdrname, overwrite=args.overwrite)
    print(f"wfc3gwcs restore: {image.name} -> {out} (WCS {name!r})")
    return out
