"""Build the WCS of WFC3/UVIS ``_flt``/``_flc`` images (full chips or subarrays) from FITS.

The header is read, checked and refused with a clear message where the solution does not
apply (:mod:`wfc3gwcs.headers`, whose names are importable from here too); the pointing is
solved (:mod:`wfc3gwcs.pointing`) from the header's own WCS (astropy.wcs with SIP and any
look-up-table distortion, ``all_pix2world``) over a grid on every SCI extension of the
exposure jointly, so both chips share one meta frame and one tangent point.

Pixel conventions: grids and image pixels are in the astropy convention (0-based);
``LTV1, LTV2`` relate image and full-chip pixels as ``image = full_chip + LTV`` (same in
every origin convention); meta positions are in the paper's convention.
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass, field
from importlib import resources
from typing import TYPE_CHECKING, Any

import numpy as np
from astropy.io import fits
from gwcs import WCS

from ..distortion import distortion_model
from ..headers.checks import HeaderError, check_sci_extensions
from ..headers.chip import (
    ChipHeader,
    ExtSpec,
    PathOrHDUList,
    _ext_key,
    _header_wcs,
    _open,
    nearest_filter,
    read_chip_header,
    sci_extensions,
)
from ..pointing.fit import PointingFit, check_pointing_fit, fit_pointing
from ..pointing.pointing import REFERENCE_META, Pointing
from ..solution import Solution
from ..solutions import SolutionLike, solution_for
from .pipeline import build_wcs

if TYPE_CHECKING:  # run_batch is imported where it is used
    from .batch import BatchResult

__all__ = [
    "ChipHeader",
    "ExposureWCS",
    "ExtSpec",
    "HeaderError",
    "PathOrHDUList",
    "bundled_exposure_path",
    "fit_exposure_pointing",
    "header_agreement",
    "nearest_filter",
    "one_exposure_wcs",
    "read_chip_header",
    "sci_extensions",
    "wcs_from_exposure",
    "wcs_from_fits",
]

log = logging.getLogger(__name__)

#: Default step, in pixels, of the grid over each chip used to fit the pointing.
FIT_STEP: int = 64


def bundled_exposure_path() -> str:
    """Return the path of the bundled real header ``2chipC.fits.gz``.

    It is exposure ibc301qrq (WFC3/UVIS F606W, omega Cen, 2010-01-14, PA_V3 105 deg), both
    SCI extensions with their headers intact (4th-order SIP from IDCTAB v5r1512gi) and the
    data cut to 10 x 10; the full-chip geometry 4096 x 2051 is given by SIZAXIS1/2. Taken
    from the tests of the ``spherical-geometry`` package.
    """
    return str(resources.files("wfc3gwcs.wcs").joinpath("data/2chipC.fits.gz"))


def chip_grid(chip: ChipHeader, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(x, y)`` image pixels (astropy convention) every ``step`` px over the image.

    The last row and column of the image are always included.
    """
    if step < 1:
        raise ValueError(f"step must be >= 1, got {step}")
    ny, nx = chip.shape
    xs = np.unique(np.append(np.arange(0, nx, step), nx - 1)).astype(float)
    ys = np.unique(np.append(np.arange(0, ny, step), ny - 1)).astype(float)
    x, y = np.meshgrid(xs, ys)
    return x, y


def chip_solution(chip: ChipHeader, solution: SolutionLike = None) -> Solution | None:
    """Return the solution of ``solution=`` for ``chip`` (None: the bundled one).

    Raises :class:`~wfc3gwcs.solutions.SolutionMismatchError` naming the extension, its
    filter and chip when the solution is for another filter or lacks that chip.
    """
    return solution_for(solution, chip.filter, chip.chip,
                        what=f"extension {chip.label!r} (FILTER {chip.header_filter},"
                             f" CCDCHIP {chip.ccdchip})")


def _chip_meta(chip: ChipHeader, x, y, solution=None):
    model = distortion_model(chip.filter, chip.chip, solution=solution, bounds_error=False)
    return model(x - chip.ltv[0], y - chip.ltv[1])


def fit_exposure_pointing(path_or_hdulist: PathOrHDUList,
                          exts: list[ExtSpec] | None = None, *, fix_scale: bool = False,
                          step: int = FIT_STEP, reference: tuple[float, float] = REFERENCE_META,
                          filter: str | None = None, use_nearest_filter: bool = False,
                          solution: SolutionLike = None, bad_fit: str = "raise"
                          ) -> tuple[PointingFit, list[ChipHeader]]:
    """Fit one pointing to the header WCSs of the SCI extensions of an exposure, jointly.

    Parameters
    ----------
    path_or_hdulist : str, os.PathLike or HDUList
        The exposure (opened read-only; never modified).
    exts : sequence, optional
        Extensions to use (default every SCI extension).
    fix_scale : bool
        Hold the scale at 39.773 mas/pixel x VAFACTOR.
    step : int
        Grid step over each image, pixels.
    reference : (float, float)
        Meta reference point (paper convention) whose sky position is the tangent point.
    filter, use_nearest_filter
        See :func:`read_chip_header`.
    solution : Solution, mapping {chip: Solution} or ASDF path, optional
        Your own solution instead of the bundled one (see :mod:`wfc3gwcs.solutions`).
    bad_fit : {"raise", "warn"}
        A fit worse than :data:`~wfc3gwcs.pointing.fit.MAX_FIT_RMS_PX` (0.5 px rms, overall or
        on one chip) or a fitted scale more than
        :data:`~wfc3gwcs.pointing.fit.MAX_SCALE_OFFSET` (1e-3) off nominal raises
        :class:`~wfc3gwcs.pointing.fit.PointingFitError` (default) or only warns.

    Returns
    -------
    (PointingFit, list of ChipHeader)

    Raises
    ------
    HeaderError
        For a broken file or header (see :func:`read_chip_header`), two SCI extensions
        with the same EXTVER or the same CCDCHIP.
    PointingFitError
        For a poor fit (unless ``bad_fit="warn"``).
    """
    hdulist, close = _open(path_or_hdulist)
    try:
        chosen: list[ExtSpec] = list(sci_extensions(hdulist) if exts is None else exts)
        parsed: dict = {}
        chips = [read_chip_header(hdulist, e, filter=filter, header_wcs=parsed,
                                  use_nearest_filter=use_nearest_filter) for e in chosen]
        check_sci_extensions([c.ext for c in chips], [c.ccdchip for c in chips],
                             where=hdulist.filename() or "HDUList")
        vafs = {c.vafactor for c in chips}
        if len(vafs) > 1:
            log.warning("VAFACTOR differs between extensions %s; using the first", vafs)
        metas, skies = [], []
        for c in chips:
            x, y = chip_grid(c, step)
            metas.append(_chip_meta(c, x, y, chip_solution(c, solution)))
            ra, dec = parsed[c.ext].all_pix2world(x, y, 0)
            bad = ~(np.isfinite(ra) & np.isfinite(dec))
            if bad.any():
                raise HeaderError(f"{c.label}: the header's WCS gives no sky position for"
                                  f" {int(bad.sum())} of {bad.size} pixels of the image"
                                  " (check CRVAL, CRPIX, CD and the SIP keywords)")
            skies.append((ra, dec))
    finally:
        if close:
            hdulist.close()
    fit = fit_pointing(metas, skies, vafactor=chips[0].vafactor, fix_scale=fix_scale,
                       reference=reference, labels=[c.label for c in chips])
    name = os.fspath(path_or_hdulist) if isinstance(path_or_hdulist, (str, os.PathLike)) else (
        path_or_hdulist.filename() or "HDUList")
    check_pointing_fit(fit, bad_fit=bad_fit, where=name)
    return fit, chips


@dataclass
class ExposureWCS:
    """The WCSs of every SCI extension of one exposure and the pointing fit they share.

    Attributes
    ----------
    wcs : dict
        ``{"SCI,1": gwcs.WCS, "SCI,2": gwcs.WCS}``.
    chips : dict
        ``{"SCI,1": ChipHeader, ...}``.
    fit : PointingFit
        The joint fit (one tangent point, orientation and scale for all chips).
    source : str
        File name of the exposure, if known.
    """

    wcs: dict[str, WCS]
    chips: dict[str, ChipHeader]
    fit: PointingFit
    source: str = ""
    notes: list[str] = field(default_factory=list)


def wcs_from_exposure(path_or_hdulist: PathOrHDUList | list | tuple, *, fix_scale: bool = False,
                      step: int = FIT_STEP,
                      reference: tuple[float, float] = REFERENCE_META,
                      filter: str | None = None, use_nearest_filter: bool = False,
                      pointing: Pointing | None = None, solution: SolutionLike = None,
                      bad_fit: str = "raise",
                      progress: bool | None = None, scheduler: Any = "sync",
                      jobs: int | None = None) -> ExposureWCS | BatchResult:
    """Return the gwcs WCS of every SCI extension of a WFC3/UVIS exposure (or of many).

    Given a list of files or a glob pattern (``"data/*_flc.fits"``) instead of one file,
    returns a :class:`~wfc3gwcs.wcs.batch.BatchResult`: one entry per file, in order, each
    with its :class:`ExposureWCS` or the error that stopped it (the other files go on); a
    progress line goes to stderr on long runs (``progress``: True/False forces it on/off).
    ``scheduler`` (``"sync"``, ``"threads"``, ``"processes"`` or a
    ``dask.distributed.Client``, see :mod:`wfc3gwcs.scheduling`) and ``jobs`` say where
    the files are processed; the solution goes to each worker once.

    One pointing is fitted jointly to all SCI extensions (see :func:`fit_exposure_pointing`)
    unless ``pointing`` is given, in which case the fit is still computed for the report but
    ``pointing`` is used. Each WCS carries ``wcs.wfc3gwcs_meta["pointing_fit"]`` (the report
    as a dict) and ``wcs.wfc3gwcs_meta["header"]`` (what was read from its extension). The
    fit is logged on the ``wfc3gwcs.pointing.fit`` logger. ``solution`` (a Solution, a mapping
    ``{1: Solution, 2: Solution}``, or an ASDF file saved by :func:`wfc3gwcs.save`) replaces
    the bundled solution for both the fit and the WCSs; a solution for another filter or
    chip than the header's is refused with a message naming both.

    Every SCI extension the file holds is used; a truncated or damaged file, duplicated
    extensions or chips, a missing or unreadable WCS keyword, and a fit worse than 0.5 px
    rms (or a scale more than 1e-3 off nominal; ``bad_fit="warn"`` downgrades these two
    to a :class:`~wfc3gwcs.pointing.fit.PointingFitWarning`) raise :class:`HeaderError` or
    :class:`~wfc3gwcs.pointing.fit.PointingFitError` (see :func:`fit_exposure_pointing`).
    """
    from ..solutions import solutions_by_chip
    from .batch import is_many, run_batch

    options = {"fix_scale": fix_scale, "step": step, "reference": reference,
               "filter": filter, "use_nearest_filter": use_nearest_filter,
               "pointing": pointing, "solution": solution, "bad_fit": bad_fit}
    if not is_many(path_or_hdulist):
        return one_exposure_wcs(path_or_hdulist, **options)
    # read an ASDF file once for all the files, and check it before any starts
    options["solution"] = solutions_by_chip(solution)
    return run_batch(_exposure_task, path_or_hdulist, progress=progress,
                     what="wcs_from_exposure", scheduler=scheduler, jobs=jobs,
                     shared=options)


def one_exposure_wcs(path_or_hdulist: PathOrHDUList, *, fix_scale: bool = False,
                     step: int = FIT_STEP, reference: tuple[float, float] = REFERENCE_META,
                     filter: str | None = None, use_nearest_filter: bool = False,
                     pointing: Pointing | None = None, solution: SolutionLike = None,
                     bad_fit: str = "raise") -> ExposureWCS:
    """:func:`wcs_from_exposure` of one file (a path or an open ``HDUList``, never a list
    or a glob pattern): the same keywords, always an :class:`ExposureWCS`."""
    from ..solutions import solutions_by_chip
    from .batch import is_many

    if is_many(path_or_hdulist):
        raise ValueError(f"one_exposure_wcs takes one file, got {path_or_hdulist!r}; give"
                         " many files or a glob pattern to wcs_from_exposure")
    solution = solutions_by_chip(solution)
    source = ""
    if isinstance(path_or_hdulist, (str, os.PathLike)):
        source = os.fspath(path_or_hdulist)
    elif isinstance(path_or_hdulist, fits.HDUList) and path_or_hdulist.filename():
        source = path_or_hdulist.filename()
    fit, chips = fit_exposure_pointing(path_or_hdulist, fix_scale=fix_scale, step=step,
                                       reference=reference, filter=filter,
                                       use_nearest_filter=use_nearest_filter,
                                       solution=solution, bad_fit=bad_fit)
    use = fit.pointing if pointing is None else pointing
    out, notes = {}, []
    for c in chips:
        if c.data_shape != c.shape:
            notes.append(f"{c.label}: data are {c.data_shape[0]} x {c.data_shape[1]} but the"
                         f" image geometry (SIZAXIS2 x SIZAXIS1) is {c.shape[0]} x"
                         f" {c.shape[1]}; the WCS covers the latter")
        w = build_wcs(c.filter, c.chip, use, shape=c.shape, ltv=c.ltv,
                      solution=chip_solution(c, solution))
        w.wfc3gwcs_meta["pointing_fit"] = fit.as_dict()
        w.wfc3gwcs_meta["header"] = c.as_dict()
        w.wfc3gwcs_meta["source"] = source
        out[c.label] = w
    for n in notes:
        log.info(n)
    return ExposureWCS(wcs=out, chips={c.label: c for c in chips}, fit=fit, source=source,
                       notes=notes)


def _exposure_task(item: PathOrHDUList, options: dict) -> ExposureWCS:
    """One file of a batch (a module-level function: it runs in worker processes too)."""
    return one_exposure_wcs(item, **options)


def wcs_from_fits(path_or_hdulist: PathOrHDUList, ext: ExtSpec = ("SCI", 1),
                  **kwargs) -> WCS:
    """Return the gwcs WCS of one SCI extension of a WFC3/UVIS ``_flt``/``_flc`` image.

    Parameters
    ----------
    path_or_hdulist : str, os.PathLike or HDUList
        The exposure (opened read-only; never modified).
    ext : int, (str, int) or str
        The SCI extension, e.g. ``("SCI", 1)`` (chip[1], CCDCHIP=2) or ``"SCI,2"``.
    **kwargs
        Passed to :func:`wcs_from_exposure` (``fix_scale``, ``step``, ``reference``,
        ``filter``, ``use_nearest_filter``, ``pointing``, ``solution``).

    Returns
    -------
    gwcs.WCS
        Input: image pixels of that extension (astropy convention, 0-based; a subarray's
        own pixels, LTV handled inside). The pointing is fitted jointly to every SCI
        extension of the file, so the WCSs of both chips share one tangent point.
    """
    hdulist, close = _open(path_or_hdulist)
    try:
        label = _sci_label(hdulist, ext)
    finally:
        if close:
            hdulist.close()
    exposure = one_exposure_wcs(path_or_hdulist, **kwargs)
    return exposure.wcs[label]


def _present(hdulist: fits.HDUList) -> str:
    return ", ".join(f"{i}: {h.name},{h.ver}" if h.name not in ("", "PRIMARY") else
                     f"{i}: {h.name or '(no name)'}" for i, h in enumerate(hdulist))


def _sci_label(hdulist: fits.HDUList, ext: ExtSpec) -> str:
    """Return ``"SCI,n"`` of extension ``ext``, or raise naming the extensions present."""
    sci = ", ".join(f"'{n},{v}'" for n, v in sci_extensions(hdulist))
    try:
        header = hdulist[_ext_key(ext)].header
    except (KeyError, IndexError, ValueError) as exc:
        raise HeaderError(f"extension {ext!r} not found; SCI extensions present: {sci}"
                          f" (all extensions: {_present(hdulist)}); give e.g. ext='SCI,2'"
                          " or ext=('SCI', 2)") from exc
    label = f"{str(header.get('EXTNAME', '')).strip().upper()},{header.get('EXTVER', 1)}"
    if not label.startswith("SCI,"):
        raise HeaderError(f"extension {ext!r} ({label}) is not a SCI extension; SCI"
                          f" extensions present: {sci}")
    return label


def header_agreement(wcs: WCS, path_or_hdulist: PathOrHDUList, ext: ExtSpec, *, step: int = 16
                     ) -> tuple[float, float, int]:
    """Compare ``wcs`` with the header's own WCS over a grid on the image of ``ext``.

    Returns ``(rms_px, max_px, n)``: the angular separation between the two sky positions
    of each grid pixel (image pixels, astropy convention, every ``step`` px), divided by
    39.773 mas x VAFACTOR, in pixels.
    """
    from astropy.coordinates import SkyCoord

    hdulist, close = _open(path_or_hdulist)
    try:
        info = getattr(wcs, "wfc3gwcs_meta", {})
        chip = read_chip_header(hdulist, ext, filter=info.get("filter"))
        x, y = chip_grid(chip, step)
        ra, dec = _header_wcs(hdulist, chip.ext).all_pix2world(x, y, 0)
    finally:
        if close:
            hdulist.close()
    ours = wcs.pixel_to_world(x, y)
    sep = ours.separation(SkyCoord(ra, dec, unit="deg")).to_value("arcsec")
    px = sep / (Pointing(0.0, 0.0, vafactor=chip.vafactor).nominal_scale)
    return float(np.sqrt(np.mean(px**2))), float(np.max(px)), int(px.size)


