"""``wfc3gwcs attach``: write the gwcs WCS of every chip of a WFC3/UVIS image to ASDF.

The input ``_flt``/``_flc`` file is opened read-only and never modified. The ASDF tree is::

    wcs:          {"SCI,1": gwcs.WCS, "SCI,2": gwcs.WCS}   # detector -> meta -> tangent -> world
    pointing_fit: the joint pointing fit (tangent point, orientation, scale, rms/max px)
    chips:        {"SCI,1": what was read from the header (filter, CCDCHIP, LTV, ...)}
    source:       the input file name

Read it back with ``asdf.open(path)["wcs"]["SCI,1"]`` (the wfc3gwcs ASDF extension is
registered on install). With ``--portable`` the WCSs use standard transform tags only
(:mod:`wfc3gwcs.asdf.portable`; plain metadata under ``wfc3gwcs_portable``), so asdf and
gwcs evaluate them without wfc3gwcs; ``wfc3gwcs.load`` restores the exact ones.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import asdf

from .._atomic import atomic_write
from .._version import __version__
from ..asdf.files import META_KEY, wcs_metadata
from ..wcs.fits import one_exposure_wcs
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
        "attach", help="write the gwcs WCS of each chip of an _flt/_flc image to ASDF",
        description=("Fit one pointing of the Bellini et al. (2011) meta frame to the header's"
                     " own WCS over both chips, and write every SCI extension's gwcs WCS"
                     " (detector -> meta -> tangent -> world) and the fit report to an ASDF"
                     " file. The input is never modified."),
    )
    _options.add_images(p, "WFC3/UVIS _flt.fits or _flc.fits")
    _options.add_outputs(p, "_gwcs.asdf")
    _options.add_exposure(p)
    p.add_argument("--accept-bad-fit", action="store_true",
                   help="write the WCS even if the pointing fit to the header is worse than"
                        " 0.5 px rms or its scale more than 1e-3 off nominal (default: refuse;"
                        " real headers fit at 0.02-0.03 px)")
    _options.add_overwrite(p)
    _options.add_portable(p, "the WCSs")
    _options.add_batch(p)
    p.set_defaults(func=run)


def default_output(image: Path) -> Path:
    """Return ``IMAGE_gwcs.asdf`` next to ``image`` (``.fits``/``.fits.gz`` stripped)."""
    return image.with_name(f"{stem(image)}_gwcs.asdf")


def write_tree(tree: dict, path: Path, *, overwrite: bool = False) -> Path:
    """Write ``tree`` to the ASDF file ``path`` atomically (see :mod:`wfc3gwcs._atomic`)."""
    return atomic_write(path, lambda stream: asdf.AsdfFile(tree).write_to(stream),
                        overwrite=overwrite, hint="pass --overwrite")


def run(args: argparse.Namespace) -> int:
    paths = images(args)
    solution = load_solution(args)
    if args.output_dir is not None and not args.output_dir.is_dir():
        raise FileNotFoundError(f"--output-dir {args.output_dir}: no such directory")
    return exit_code(run_many("attach", attach_one, paths, args, solution))


def _complete(output: Path) -> bool:
    """True if ``output`` is an ASDF file this command wrote, complete."""
    if not output.is_file():
        return False
    try:
        import asdf

        with asdf.open(output, lazy_load=False) as af:
            return "wcs" in af.tree and "pointing_fit" in af.tree
    except Exception:
        return False


def attach_one(image: Path, args: argparse.Namespace, solution=None) -> Path:
    """Attach one image: write its ASDF file and print the fit; return the output path."""
    if not image.is_file():
        raise FileNotFoundError(f"no such file: {image}")
    output = args.output or default_output(image)
    if args.output_dir is not None and args.output is None:
        output = args.output_dir / output.name
    if output.resolve() == image.resolve():
        raise ValueError("the output must not be the input image")
    if getattr(args, "skip_existing", False) and _complete(output):
        print(f"wfc3gwcs attach: {image.name}: {output} is complete; skipped")
        return output
    exposure = one_exposure_wcs(image, **_options.exposure_kwargs(args), solution=solution,
                                bad_fit="warn" if args.accept_bad_fit else "raise")
    tree: dict[str, Any] = {
        "wcs": exposure.wcs,
        "pointing_fit": exposure.fit.as_dict(),
        "chips": {label: c.as_dict() for label, c in exposure.chips.items()},
        "source": image.name,
        "notes": exposure.notes,
        "wfc3gwcs_version": __version__,
    }
    if solution is not None:
        tree["solution_used"] = {str(c): s for c, s in solution.items()}
    tree[META_KEY] = wcs_metadata(exposure.wcs)
    if getattr(args, "portable", False):
        from ..asdf import portable

        tree["wcs"], chains = portable.make_portable(exposure.wcs)
        tree[portable.PORTABLE_KEY] = portable.portable_metadata(exposure.wcs, chains)
        if solution is not None:
            tree["solution_used"] = {str(c): portable.solution_metadata(s)
                                     for c, s in solution.items()}
    # with --skip-existing an incomplete output (an interrupted run) is written again
    write_tree(tree, output, overwrite=args.overwrite or getattr(args, "skip_existing", False))
    print(f"wfc3gwcs attach: {image.name}: {len(exposure.wcs)} chip(s)"
          f" ({', '.join(exposure.wcs)}), one pointing for all")
    print(f"pointing fit: {exposure.fit.summary()}")
    for label, (rms, mx, n) in exposure.fit.per_group.items():
        print(f"  {label}: rms {rms:.4f} px, max {mx:.4f} px over {n} points")
    for note in exposure.notes:
        print(f"note: {note}")
    print(f"wrote {output}")
    return output
