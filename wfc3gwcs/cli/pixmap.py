"""``wfc3gwcs pixmap``: drizzle pixel maps of exposures onto one sky grid."""

from __future__ import annotations

import argparse
import functools
from pathlib import Path

import numpy as np

from . import _options


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "pixmap",
        help="pixel maps of exposures onto one sky grid, for drizzle",
        description=(
            "For each SCI extension of each exposure, write its pixel map onto one TAN sky"
            " grid as a .npy file: an array (ny, nx, 2) whose [j, i] is the grid pixel"
            " (x, y) of image pixel (i, j), both in the astropy convention (centre of the"
            " first pixel at 0), drizzle's calc_pixmap layout (numpy.load it and pass it to"
            " Drizzle.add_image(..., pixmap=)). The grid covers all the exposures (or is"
            " --like's) and is written beside them as grid.asdf (wfc3gwcs.load, or plain"
            " gwcs) and grid.hdr (its FITS keywords: RA---TAN, CD, CRPIX 1-based, NAXISn)."
        ),
    )
    p.add_argument("images", nargs="+", type=Path, help="_flt/_flc FITS files")
    p.add_argument("-o", "--output-dir", type=Path, required=True,
                   help="directory for the maps and the grid (created if missing)")
    p.add_argument("--like", type=Path,
                   help="a FITS file (or header text file, as grid.hdr) whose first header"
                        " holds a celestial TAN WCS and NAXIS1/NAXIS2: the grid")
    p.add_argument("--pixel-scale", type=float, help='arcsec per grid pixel (default: the'
                   ' exposures\', ~0.0395")')
    p.add_argument("--rotation", type=float, default=0.0,
                   help="position angle (deg, east of north) of the grid's +y (default 0:"
                        " north up)")
    p.add_argument("--padding", type=float, default=2.0,
                   help="free grid pixels around the exposures (default 2)")
    _options.add_overwrite(p)
    p.set_defaults(func=run)


def _like(path: Path):
    from astropy.io import fits
    from astropy.wcs import WCS

    if not path.is_file():
        raise ValueError(f"--like {path}: no such file")
    if path.suffix.lower() in (".hdr", ".txt"):
        header = fits.Header.fromtextfile(path)
    else:
        header = fits.getheader(path)
    shape = tuple(int(header.get(k, 0)) for k in ("NAXIS2", "NAXIS1"))
    if min(shape) < 1:
        raise ValueError(f"--like {path}: its header has no NAXIS1/NAXIS2 (the grid's shape)")
    return WCS(header), shape


def run(args: argparse.Namespace) -> int:
    from .._atomic import atomic_write
    from ..asdf.files import save
    from ..resample import output_grid, pixel_map
    from ..wcs.fits import one_exposure_wcs

    missing = [str(p) for p in args.images if not p.is_file()]
    if missing:
        raise ValueError(f"no such file: {', '.join(missing)}")
    exposures = [one_exposure_wcs(p) for p in args.images]
    if args.like is not None:
        if args.pixel_scale is not None:
            raise ValueError("--like and --pixel-scale: give one (the grid has its scale)")
        like, shape = _like(args.like)
        grid = output_grid(like=like, shape=shape)
    else:
        grid = output_grid(*exposures, pixel_scale=args.pixel_scale, rotation=args.rotation,
                           padding=args.padding)
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    hint = "pass --overwrite"
    jobs = [(path, ext, wcs, out / f"{_stem(path)}_{ext.replace(',', '').lower()}_pixmap.npy")
            for path, exp in zip(args.images, exposures, strict=True)
            for ext, wcs in exp.wcs.items()]
    if not args.overwrite:
        existing = [p for p in [out / "grid.asdf", out / "grid.hdr"] + [j[3] for j in jobs]
                    if p.exists()]
        if existing:
            raise FileExistsError(f"{existing[0]} exists; {hint} to replace it")
    save(grid, out / "grid.asdf", overwrite=args.overwrite)
    text = grid.to_fits_header().tostring(sep="\n", endcard=True, padding=False) + "\n"
    atomic_write(out / "grid.hdr", lambda f: f.write(text.encode("ascii")),
                 overwrite=args.overwrite, hint=hint)
    ny, nx = grid.array_shape
    print(f"grid: {nx} x {ny} pixels -> {out / 'grid.asdf'}, {out / 'grid.hdr'}")
    for path, ext, wcs, target in jobs:
        pm = pixel_map(wcs, grid)
        atomic_write(target, functools.partial(np.lib.format.write_array, array=pm),
                     overwrite=args.overwrite, hint=hint)
        inside = np.isfinite(pm[..., 0]) & (pm[..., 0] >= -0.5) & (pm[..., 0] <= nx - 0.5) \
            & (pm[..., 1] >= -0.5) & (pm[..., 1] <= ny - 0.5)
        print(f"{path.name}[{ext}]: {target} ({inside.mean() * 100:.1f} % of its pixels on "
              "the grid)")
    return 0


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".fits.gz", ".fits", ".fit"):
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return path.stem
