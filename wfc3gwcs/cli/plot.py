"""``wfc3gwcs plot KIND -o file.png``: pictures of the solution and of a WCS.

Kinds:

* ``distortion``: vector map of a component of the correction (``--component``), with the
  lithographic lines, like Fig. 1 of Bellini et al. (2011);
* ``table``: the look-up-table values per cell;
* ``pam``: the pixel area map (``--units relative|arcsec2``);
* ``residuals``: an ``_flt``/``_flc`` header's own WCS minus the wfc3gwcs WCS (``--image``;
  default the bundled ibc301qrq header).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

KINDS: tuple[str, ...] = ("distortion", "table", "pam", "residuals")


def add_parser(subparsers) -> None:
    from ..plotting import COMPONENTS

    p = subparsers.add_parser(
        "plot", help="draw a picture of the solution or of a WCS to a PNG/PDF/SVG file",
        description=("Draw one of: distortion (vector map of a component of the correction),"
                     " table (look-up-table values), pam (pixel area map), residuals (an"
                     " image header's WCS minus ours). Axes are detector pixels in the"
                     " paper's convention (centre of pixel (1,1) at (0.5,0.5))."),
    )
    p.add_argument("kind", choices=KINDS, help="what to draw")
    p.add_argument("-o", "--output", type=Path, required=True,
                   help="output file; the format follows the suffix (.png, .pdf, .svg)")
    p.add_argument("--filter", default="F606W", help="filter of the solution (default F606W)")
    p.add_argument("--chip", choices=("1", "2", "both"), default="both",
                   help="chip[1] (UVIS2), chip[2] (UVIS1) or both (default)")
    p.add_argument("--component", choices=tuple(COMPONENTS), default="correction",
                   help="distortion: which component (default correction)")
    p.add_argument("--step", type=float, default=None,
                   help="grid step in pixels (default 128 for vectors, 8 for pam)")
    p.add_argument("--magnification", type=float, default=None,
                   help="arrow magnification (default automatic, written in the title)")
    p.add_argument("--units", choices=("relative", "arcsec2"), default="relative",
                   help="pam: normalisation (default relative: 1 at FITS (2072, 2046) of UVIS2)")
    p.add_argument("--image", type=Path, default=None,
                   help="residuals: the _flt/_flc file (default the bundled ibc301qrq header)")
    p.add_argument("--solution", type=Path, action="append", default=[],
                   help=("distortion/table/pam: an ASDF file written by wfc3gwcs.save (or"
                         " 'wfc3gwcs export') holding a Solution to draw instead of the"
                         " bundled one for its chip, e.g. with fitted tables; repeat for"
                         " the other chip"))
    p.add_argument("--dpi", type=int, default=120, help="resolution of raster output")
    p.set_defaults(func=run)


def load_solutions(paths: list[Path], filter: str) -> dict:
    """Return ``{chip: Solution}`` read from ASDF ``paths`` (one per chip at most), each a
    file :func:`wfc3gwcs.save` wrote (portable or not) holding one solution or both chips'."""
    from ..solution import normalize_filter
    from ..solutions import solutions_by_chip

    out: dict = {}
    for path in paths:
        try:
            chips = solutions_by_chip(path) or {}
        except TypeError as exc:
            raise ValueError(f"{path}: {exc}") from exc
        for chip, obj in chips.items():
            if obj.filter != normalize_filter(filter):
                raise ValueError(f"{path} is a {obj.filter} solution; pass --filter"
                                 f" {obj.filter}")
            if chip in out:
                raise ValueError(f"two solutions given for chip {chip}")
            out[chip] = obj
    return out


def run(args: argparse.Namespace) -> int:
    try:
        import matplotlib
    except ImportError:
        print("wfc3gwcs plot: error: matplotlib is not installed; pip install"
              " 'wfc3gwcs[plot]' (or matplotlib)", file=sys.stderr)
        return 2

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .. import plotting

    chips = (1, 2) if args.chip == "both" else (int(args.chip),)
    solutions = load_solutions(args.solution, args.filter)
    if args.kind == "distortion":
        fig = plotting.plot_distortion(args.filter, chips, args.component,
                                       step=args.step or 128.0,
                                       magnification=args.magnification, solutions=solutions)
    elif args.kind == "table":
        fig = plotting.plot_table(args.filter, chips, solutions=solutions)
    elif args.kind == "pam":
        fig = plotting.plot_pixel_area(args.filter, chips, units=args.units,
                                       step=int(args.step or 8), solutions=solutions)
    else:
        if args.image is not None and not args.image.exists():
            raise OSError(f"no such image: {args.image}")
        fig = plotting.plot_pointing_residuals(
            None if args.image is None else str(args.image), step=int(args.step or 128),
            magnification=args.magnification)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=args.dpi)
    plt.close(fig)
    print(f"wrote {args.output}")
    return 0
