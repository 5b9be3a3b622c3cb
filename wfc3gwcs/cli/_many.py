"""Shared pieces of the sub-commands that take many images: outputs, --solution, reports."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..wcs.batch import BatchResult, expand_inputs, run_batch
from . import cli_wording

FITS_SUFFIXES: tuple[str, ...] = (".fits.gz", ".fits", ".fit", ".fz")


def add_solution_argument(p: argparse.ArgumentParser) -> None:
    """Register ``--solution FILE.asdf``."""
    p.add_argument("--solution", type=Path, metavar="FILE.asdf",
                   help="use this solution (an ASDF file written by wfc3gwcs.save, e.g. from"
                        " self_calibrate or import_gc_images) instead of the bundled one")


def load_solution(args: argparse.Namespace):
    """Return ``{chip: Solution}`` of ``--solution`` (None without it), read once."""
    if getattr(args, "solution", None) is None:
        return None
    from ..solutions import solutions_by_chip

    if not args.solution.is_file():
        raise FileNotFoundError(f"--solution {args.solution}: no such file")
    try:
        return solutions_by_chip(args.solution)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"--solution {args.solution}: {exc}") from exc


def stem(image: Path) -> str:
    """``image``'s name without its FITS suffix (``.fits``, ``.fits.gz``...)."""
    name = image.name
    for suffix in FITS_SUFFIXES:
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


def images(args: argparse.Namespace) -> list[Path]:
    """The input images (glob patterns expanded), refusing ``-o`` with more than one."""
    paths = [Path(p) for p in expand_inputs([str(i) for i in args.image])]
    if getattr(args, "output", None) is not None and len(paths) > 1:
        raise ValueError(f"-o/--output names one file but {len(paths)} images were given;"
                         " use --output-dir for many")
    return paths


def run_many(command: str, func, paths: list[Path], progress: bool | None) -> BatchResult:
    """Run ``func`` on each image; print each failure; return the results."""
    results = run_batch(func, paths, progress=progress, what=f"wfc3gwcs {command}")
    for r in results.failed:
        message = cli_wording(str(r.error), command)
        print(f"wfc3gwcs {command}: {r.source}: error: {message}", file=sys.stderr)
    if len(results) > 1:
        print(f"wfc3gwcs {command}: {results.summary().splitlines()[0]}")
    return results


def exit_code(results: BatchResult) -> int:
    """0 if every image succeeded, 1 if some failed, 2 if all failed."""
    if not results.failed:
        return 0
    return 2 if not results.succeeded else 1
