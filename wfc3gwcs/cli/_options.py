"""The command-line options more than one sub-command takes, each declared once.

A sub-command calls the ``add_*`` functions it needs in its ``add_parser``; the options
that build an exposure's WCS come back as keyword arguments with :func:`exposure_kwargs`,
so ``attach`` and ``update`` pass them on the same way.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..wcs.fits import FIT_STEP


def add_images(p: argparse.ArgumentParser, what: str) -> None:
    """Register the positional ``image`` (one or more files or glob patterns)."""
    p.add_argument("image", nargs="+", help=f"{what} file(s) or glob pattern(s)")


def add_outputs(p: argparse.ArgumentParser, default: str) -> None:
    """Register ``-o/--output`` (one image only) and ``--output-dir``."""
    p.add_argument("-o", "--output", type=Path,
                   help=f"output file (one image only; default: IMAGE stem + '{default}')")
    p.add_argument("--output-dir", type=Path,
                   help="directory for the outputs (default: next to each input)")


def add_solution(p: argparse.ArgumentParser) -> None:
    """Register ``--solution FILE.asdf``."""
    p.add_argument("--solution", type=Path, metavar="FILE.asdf",
                   help="use this solution (an ASDF file written by wfc3gwcs.save, e.g. from"
                        " self_calibrate or import_gc_images) instead of the bundled one")


def add_exposure(p: argparse.ArgumentParser) -> None:
    """Register what builds an exposure's WCS: ``--solution``, ``--fix-scale``, ``--step``,
    ``--filter`` and ``--nearest-filter`` (read back with :func:`exposure_kwargs`)."""
    add_solution(p)
    p.add_argument("--fix-scale", action="store_true",
                   help="hold the scale at 39.773 mas/pixel x VAFACTOR (default: fit it)")
    p.add_argument("--step", type=int, default=FIT_STEP,
                   help=f"grid step of the pointing fit over each chip, pixels (default"
                        f" {FIT_STEP})")
    p.add_argument("--filter", help="use this filter's solution instead of the header's FILTER")
    p.add_argument("--nearest-filter", action="store_true",
                   help="if FILTER has no solution, use the nearest filter in wavelength")


def exposure_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The keyword arguments of ``wcs_from_exposure`` / ``update_fits`` that
    :func:`add_exposure` declared (``solution`` apart: it is read once for all images)."""
    return {"fix_scale": args.fix_scale, "step": args.step, "filter": args.filter,
            "use_nearest_filter": args.nearest_filter}


def add_overwrite(p: argparse.ArgumentParser) -> None:
    """Register ``--overwrite``."""
    p.add_argument("--overwrite", action="store_true", help="replace existing outputs")


def add_portable(p: argparse.ArgumentParser, what: str) -> None:
    """Register ``--portable`` (standard transform tags only); ``what`` is what is written."""
    p.add_argument("--portable", action="store_true",
                   help=f"standard transform tags only, so asdf + gwcs without wfc3gwcs"
                        f" evaluate {what} (world_to_pixel to 1e-3 px beyond 1 px of a"
                        f" lithographic line; see docs/asdf.md); wfc3gwcs loads the exact"
                        f" objects back")


def add_progress(p: argparse.ArgumentParser) -> None:
    """Register ``--progress/--no-progress``."""
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="progress line on stderr (default: on a terminal with 5+ images)")


def add_batch(p: argparse.ArgumentParser) -> None:
    """Register ``--jobs``, ``--scheduler``, ``--skip-existing`` and ``--progress`` (for
    many images)."""
    p.add_argument("-j", "--jobs", type=int, default=1, metavar="N",
                   help="process the images in N worker processes (default 1: here)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a dask.distributed cluster: its scheduler's address"
                        " (e.g. tcp://10.0.0.5:8786)")
    p.add_argument("--skip-existing", action="store_true",
                   help="leave outputs that are already complete (resume a run)")
    add_progress(p)
