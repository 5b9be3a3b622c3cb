"""Shared pieces of the sub-commands that take many images: inputs, --solution, running
them, reports (their options are declared in :mod:`._options`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..wcs.batch import BatchResult, expand_inputs, run_batch
from . import cli_wording

FITS_SUFFIXES: tuple[str, ...] = (".fits.gz", ".fits", ".fit", ".fz")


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


def _captured(image: Path, shared: tuple):
    """Run ``one(image, args, solution)`` and return ``(value, what it printed)``."""
    import contextlib
    import io

    one, args, solution = shared
    text = io.StringIO()
    with contextlib.redirect_stdout(text):
        value = one(image, args, solution)
    return value, text.getvalue()


def run_many(command: str, one, paths: list[Path], args: argparse.Namespace,
             solution=None) -> BatchResult:
    """Run ``one(image, args, solution)`` on each image (a module-level function), here or
    on ``--jobs`` worker processes or a ``--scheduler`` cluster; print each image's report
    in input order, each failure, and a summary line."""
    jobs = getattr(args, "jobs", 1)
    if jobs < 1:
        raise ValueError(f"--jobs must be >= 1, got {jobs}")
    address = getattr(args, "scheduler", None)
    client = None
    if address:
        try:
            from distributed import Client
        except ImportError as exc:
            raise ValueError("--scheduler needs dask.distributed: pip install"
                             " 'wfc3gwcs[dask]'") from exc
        client = Client(address)
    scheduler = client or ("processes" if jobs > 1 and len(paths) > 1 else "sync")
    try:
        results = run_batch(_captured, paths, progress=args.progress,
                            what=f"wfc3gwcs {command}", scheduler=scheduler, jobs=jobs,
                            shared=(one, args, solution))
    finally:
        if client is not None:
            client.close()
    for r in results:
        if r.ok:
            r.value, text = r.value
            print(text, end="")
        else:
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
