"""Build the WCS of WFC3/UVIS ``_flt``/``_flc`` images (full chips or subarrays) from FITS.

The header is read, checked and refused with a clear message where the solution does not
apply; the pointing is solved from the header's own WCS (astropy.wcs with SIP and any
look-up-table distortion, ``all_pix2world``) over a grid on every SCI extension of the
exposure jointly, so both chips share one meta frame and one tangent point.

Pixel conventions: grids and image pixels are in the astropy convention (0-based);
``LTV1, LTV2`` relate image and full-chip pixels as ``image = full_chip + LTV`` (same in
every origin convention); meta positions are in the paper's convention.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np
from astropy.io import fits
from astropy.wcs import WCS as FitsWCS
from gwcs import WCS

from ..distortion import distortion_model
from ..solution import FILTERS, Solution
from ..solutions import SolutionLike, solution_for
from .checks import (
    VAFACTOR_RANGE,
    HeaderError,
    check_sci_extensions,
    check_wcs_keywords,
    extver,
    keyword_number,
    open_complete,
)
from .fit import PointingFit, check_pointing_fit, fit_pointing
from .pipeline import build_wcs
from .pointing import REFERENCE_META, Pointing
from .transforms import check_image_geometry

__all__ = [
    "ChipHeader",
    "ExposureWCS",
    "HeaderError",
    "bundled_exposure_path",
    "fit_exposure_pointing",
    "header_agreement",
    "nearest_filter",
    "read_chip_header",
    "sci_extensions",
    "wcs_from_exposure",
    "wcs_from_fits",
]

log = logging.getLogger(__name__)

#: Default step, in pixels, of the grid over each chip used to fit the pointing.
FIT_STEP: int = 64


#: A path to a FITS file or an open HDUList.
PathOrHDUList = str | os.PathLike | fits.HDUList

#: An extension: index, ``(EXTNAME, EXTVER)`` or ``"SCI,1"``.
ExtSpec = int | tuple[str, int] | str


def bundled_exposure_path() -> str:
    """Return the path of the bundled real header ``2chipC.fits.gz``.

    It is exposure ibc301qrq (WFC3/UVIS F606W, omega Cen, 2010-01-14, PA_V3 105 deg), both
    SCI extensions with their headers intact (4th-order SIP from IDCTAB v5r1512gi) and the
    data cut to 10 x 10; the full-chip geometry 4096 x 2051 is given by SIZAXIS1/2. Taken
    from the tests of the ``spherical-geometry`` package.
    """
    return str(resources.files("wfc3gwcs.wcs").joinpath("data/2chipC.fits.gz"))


def nearest_filter(name: str) -> str:
    """Return the filter of :data:`wfc3gwcs.FILTERS` closest in wavelength to ``name``.

    The wavelength is read from the name (WFC3 names carry it in nm: F502N -> 502).
    """
    match = re.fullmatch(r"F(\d{3,4})[A-Z]*", name.strip().upper())
    if not match:
        raise HeaderError(f"cannot read a wavelength from filter name {name!r}")
    wave = int(match.group(1))
    return min(FILTERS, key=lambda f: abs(int(re.match(r"F(\d+)", f).group(1)) - wave))


@dataclass(frozen=True)
class ChipHeader:
    """What :func:`read_chip_header` found in one SCI extension (already checked).

    Attributes
    ----------
    ext : (str, int)
        ``(EXTNAME, EXTVER)``.
    filter : str
        The solution's filter (FILTER, or the one chosen by the caller).
    header_filter : str
        FILTER as found in the header.
    chip : int
        The paper's chip: 1 for CCDCHIP=2 (UVIS2), 2 for CCDCHIP=1 (UVIS1).
    ccdchip : int
        CCDCHIP as found.
    vafactor : float
        VAFACTOR (1 if absent).
    ltv : (float, float)
        ``(LTV1, LTV2)``: image pixel = full-chip pixel + LTV.
    shape : (int, int)
        Image geometry ``(ny, nx)`` in unbinned pixels: ``(SIZAXIS2, SIZAXIS1)`` when present,
        else ``(NAXIS2, NAXIS1)``.
    data_shape : (int, int)
        ``(NAXIS2, NAXIS1)`` (smaller than ``shape`` when the data were cut, as in the bundled
        header).
    wcsname : str
        WCSNAME of the header's primary WCS.
    orientat : float or None
        ORIENTAT, degrees (position angle of the image y axis as recorded in the header).
    """

    ext: tuple[str, int]
    filter: str
    header_filter: str
    chip: int
    ccdchip: int
    vafactor: float
    ltv: tuple[float, float]
    shape: tuple[int, int]
    data_shape: tuple[int, int]
    wcsname: str = ""
    orientat: float | None = None

    def as_dict(self) -> dict:
        """Return the fields as plain Python values (for ASDF, YAML or JSON)."""
        return {"ext": list(self.ext), "filter": self.filter,
                "header_filter": self.header_filter, "chip": self.chip,
                "ccdchip": self.ccdchip, "vafactor": self.vafactor, "ltv": list(self.ltv),
                "shape": list(self.shape), "data_shape": list(self.data_shape),
                "wcsname": self.wcsname, "orientat": self.orientat}

    @property
    def label(self) -> str:
        """``"SCI,1"`` style label of the extension."""
        return f"{self.ext[0]},{self.ext[1]}"


def _open(path_or_hdulist: PathOrHDUList) -> tuple[fits.HDUList, bool]:
    return open_complete(path_or_hdulist)


def _ext_key(ext) -> tuple[str, int] | int:
    if isinstance(ext, (int, np.integer)):
        return int(ext)
    if isinstance(ext, tuple) and len(ext) == 2:
        return (str(ext[0]).upper(), int(ext[1]))
    if isinstance(ext, str):
        name, _, ver = ext.partition(",")
        return (name.strip().upper(), int(ver) if ver.strip() else 1)
    raise ValueError(f"ext must be an index, (EXTNAME, EXTVER) or 'SCI,1'; got {ext!r}")


def sci_extensions(hdulist: fits.HDUList) -> list[tuple[str, int]]:
    """Return ``[("SCI", 1), ("SCI", 2), ...]``: the SCI image extensions present."""
    exts = [("SCI", extver(h.header)) for h in hdulist[1:]
            if str(h.header.get("EXTNAME", "")).strip().upper() == "SCI"]
    if not exts:
        raise HeaderError("no SCI extension found; needs a WFC3/UVIS _flt/_flc file with SCI"
                          " image extensions")
    check_sci_extensions(exts, where=hdulist.filename() or "HDUList")
    return exts


def _value(primary, header, key, default=None):
    if key in header:
        return header[key]
    if key in primary:
        return primary[key]
    return default


def read_chip_header(hdulist: fits.HDUList, ext: ExtSpec, *, filter: str | None = None,
                     use_nearest_filter: bool = False,
                     header_wcs: dict | None = None) -> ChipHeader:
    """Read and check one SCI extension of a WFC3/UVIS exposure.

    Parameters
    ----------
    hdulist : astropy.io.fits.HDUList
        The open exposure.
    ext : int, (str, int) or str
        The extension: index, ``("SCI", 1)`` or ``"SCI,1"``.
    filter : str, optional
        Use this filter's solution instead of the header's FILTER.
    use_nearest_filter : bool
        If FILTER has no solution, use the solution of the filter nearest in wavelength
        instead of refusing.
    header_wcs : dict, optional
        Where to keep the header's own WCS (``astropy.wcs.WCS``, parsed to check it) under
        the extension's ``(EXTNAME, EXTVER)``, for a caller that evaluates it next.

    Returns
    -------
    ChipHeader

    Raises
    ------
    HeaderError
        For another instrument or detector, binned data, a filter without a solution, a
        missing or invalid CCDCHIP, an image not within the chip, or a header with no
        celestial WCS; the message says what was found and what is needed.
    """
    key = _ext_key(ext)
    try:
        hdu = hdulist[key]
    except (KeyError, IndexError) as exc:
        raise HeaderError(f"extension {ext!r} not found; extensions present:"
                          f" {[h.name for h in hdulist]}") from exc
    primary, header = hdulist[0].header, hdu.header
    where = f"extension {ext!r}"
    _check_detector(primary, header, where)
    header_filter = str(_value(primary, header, "FILTER", "")).strip().upper()
    chosen = _solution_filter(header_filter, filter, use_nearest_filter, where)
    ccdchip = header.get("CCDCHIP", primary.get("CCDCHIP"))
    if ccdchip not in (1, 2):
        raise HeaderError(f"{where}: CCDCHIP = {ccdchip!r}; needs 1 (UVIS1) or 2 (UVIS2)")
    data_shape, shape, ltv = _image_geometry(primary, header, where)
    parsed = _header_wcs(hdulist, key, where)  # refuse now if there is no celestial WCS
    check_wcs_keywords(header, where)  # after astropy's own warnings were shown
    vafactor = keyword_number(header.get("VAFACTOR", primary.get("VAFACTOR", 1.0)),
                              "VAFACTOR", where, within=VAFACTOR_RANGE,
                              why="a velocity-aberration factor; |v| / c < 1.4e-4 for HST")
    orientat = header.get("ORIENTAT")
    if header_wcs is not None:
        header_wcs[(str(header.get("EXTNAME", "SCI")).strip().upper(), extver(header))] = parsed
    return ChipHeader(
        ext=(str(header.get("EXTNAME", "SCI")).strip().upper(), extver(header)),
        filter=chosen, header_filter=header_filter, chip=2 if ccdchip == 1 else 1,
        ccdchip=int(ccdchip), vafactor=vafactor, ltv=ltv, shape=shape, data_shape=data_shape,
        wcsname=str(header.get("WCSNAME", "")).strip(),
        orientat=None if orientat is None else keyword_number(orientat, "ORIENTAT", where),
    )


def _check_detector(primary: fits.Header, header: fits.Header, where: str) -> None:
    """Refuse another instrument or detector, and binned data."""
    instrume = str(_value(primary, header, "INSTRUME", "")).strip()
    if instrume.upper() != "WFC3":
        raise HeaderError(f"{where}: INSTRUME = {instrume!r}; the Bellini et al. (2011)"
                          " solution needs INSTRUME = 'WFC3'")
    detector = str(_value(primary, header, "DETECTOR", "")).strip()
    if detector.upper() != "UVIS":
        raise HeaderError(f"{where}: DETECTOR = {detector!r}; the solution is for the"
                          " WFC3 UVIS detector only (DETECTOR = 'UVIS')")
    binning = {k: _value(primary, header, k, 1) for k in ("BINAXIS1", "BINAXIS2")}
    binning.update({k: _value(primary, header, k, 1.0) for k in ("LTM1_1", "LTM2_2")})
    expected = {"BINAXIS1": 1, "BINAXIS2": 1, "LTM1_1": 1.0, "LTM2_2": 1.0}
    binning = {k: keyword_number(v, k, where) for k, v in binning.items()}
    if any(binning[k] != v for k, v in expected.items()):
        found = ", ".join(f"{k} = {binning[k]}" for k in expected)
        raise HeaderError(f"{where}: binned data ({found});"
                          " the solution needs unbinned pixels (BINAXIS1 = BINAXIS2 = 1,"
                          " LTM1_1 = LTM2_2 = 1)")


def _solution_filter(header_filter: str, filter: str | None, use_nearest_filter: bool,
                     where: str) -> str:
    """The filter whose solution applies: the caller's, else FILTER if it has one, else
    (if allowed) the nearest in wavelength."""
    if filter is not None:
        from ..solution import normalize_filter

        chosen = normalize_filter(filter)
    elif header_filter in FILTERS:
        chosen = header_filter
    elif use_nearest_filter:
        chosen = nearest_filter(header_filter)
        log.warning("%s: FILTER %s has no solution; using the nearest filter %s",
                    where, header_filter, chosen)
    else:
        raise HeaderError(f"{where}: FILTER = {header_filter!r} has no Bellini et al. (2011)"
                          f" solution; solutions exist for {', '.join(FILTERS)}. Pass"
                          " filter=... to choose one, or use_nearest_filter=True to take the"
                          " nearest in wavelength.")
    return chosen


def _image_geometry(primary: fits.Header, header: fits.Header, where: str
                    ) -> tuple[tuple[int, int], tuple[int, int], tuple[float, float]]:
    """``(data_shape, shape, ltv)`` of a 2-D SCI extension, checked to lie within the chip
    (see :class:`ChipHeader`)."""
    naxis = keyword_number(header.get("NAXIS", 0), "NAXIS", where, integer=True)
    if naxis != 2:
        raise HeaderError(f"{where}: NAXIS = {naxis}; needs a 2-D image")
    data_shape = tuple(keyword_number(header.get(k), k, where, integer=True, positive=True)
                       for k in ("NAXIS2", "NAXIS1"))
    shape = tuple(keyword_number(_value(primary, header, f"SIZAXIS{i}", n), f"SIZAXIS{i}",
                                 where, integer=True, positive=True)
                  for i, n in ((2, data_shape[0]), (1, data_shape[1])))
    if data_shape[0] > shape[0] or data_shape[1] > shape[1]:
        raise HeaderError(f"{where}: NAXIS2 x NAXIS1 = {data_shape} exceeds SIZAXIS2 x"
                          f" SIZAXIS1 = {shape} (overscan present, e.g. a _raw file);"
                          " needs a calibrated _flt/_flc image")
    ltv = tuple(keyword_number(header.get(k, 0.0), k, where) for k in ("LTV1", "LTV2"))
    try:
        shape, ltv = check_image_geometry(shape, ltv)
    except ValueError as exc:
        raise HeaderError(f"{where}: {exc}") from exc
    return data_shape, shape, ltv


def _header_wcs(hdulist: fits.HDUList, ext, where: str = "") -> FitsWCS:
    header = hdulist[ext].header
    try:  # astropy's FITSFixedWarnings (a keyword it could not read, ...) are shown
        w = FitsWCS(header, hdulist)
    except Exception as exc:  # astropy raises several types for broken WCSs
        raise HeaderError(f"{where}: the header's WCS cannot be read ({exc}); needs a"
                          " celestial WCS (CTYPE RA---TAN/DEC--TAN, CRVAL, CRPIX, CD)"
                          ) from exc
    if not w.has_celestial or w.naxis != 2:
        found = [header.get(f"CTYPE{i}", "(none)") for i in (1, 2)]
        raise HeaderError(f"{where}: no celestial WCS in the header (CTYPE1, CTYPE2 ="
                          f" {found}); needs RA---TAN(-SIP)/DEC--TAN(-SIP) with CRVAL, CRPIX"
                          " and CD")
    return w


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
        A fit worse than :data:`~wfc3gwcs.wcs.fit.MAX_FIT_RMS_PX` (0.5 px rms, overall or
        on one chip) or a fitted scale more than
        :data:`~wfc3gwcs.wcs.fit.MAX_SCALE_OFFSET` (1e-3) off nominal raises
        :class:`~wfc3gwcs.wcs.fit.PointingFitError` (default) or only warns.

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
        exts = sci_extensions(hdulist) if exts is None else list(exts)
        parsed: dict = {}
        chips = [read_chip_header(hdulist, e, filter=filter, header_wcs=parsed,
                                  use_nearest_filter=use_nearest_filter) for e in exts]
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


def wcs_from_exposure(path_or_hdulist: PathOrHDUList, *, fix_scale: bool = False,
                      step: int = FIT_STEP,
                      reference: tuple[float, float] = REFERENCE_META,
                      filter: str | None = None, use_nearest_filter: bool = False,
                      pointing: Pointing | None = None, solution: SolutionLike = None,
                      bad_fit: str = "raise",
                      progress: bool | None = None, scheduler: Any = "sync",
                      jobs: int | None = None):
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
    fit is logged on the ``wfc3gwcs.wcs`` logger. ``solution`` (a Solution, a mapping
    ``{1: Solution, 2: Solution}``, or an ASDF file saved by :func:`wfc3gwcs.save`) replaces
    the bundled solution for both the fit and the WCSs; a solution for another filter or
    chip than the header's is refused with a message naming both.

    Every SCI extension the file holds is used; a truncated or damaged file, duplicated
    extensions or chips, a missing or unreadable WCS keyword, and a fit worse than 0.5 px
    rms (or a scale more than 1e-3 off nominal; ``bad_fit="warn"`` downgrades these two
    to a :class:`~wfc3gwcs.wcs.fit.PointingFitWarning`) raise :class:`HeaderError` or
    :class:`~wfc3gwcs.wcs.fit.PointingFitError` (see :func:`fit_exposure_pointing`).
    """
    from ..solutions import solutions_by_chip
    from .batch import is_many, run_batch

    solution = solutions_by_chip(solution)  # read an ASDF file once, check consistency
    if is_many(path_or_hdulist):
        options = {"fix_scale": fix_scale, "step": step, "reference": reference,
                   "filter": filter, "use_nearest_filter": use_nearest_filter,
                   "pointing": pointing, "solution": solution, "bad_fit": bad_fit}
        return run_batch(_exposure_task, path_or_hdulist, progress=progress,
                         what="wcs_from_exposure", scheduler=scheduler, jobs=jobs,
                         shared=options)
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
    return wcs_from_exposure(item, **options)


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
    exposure = wcs_from_exposure(path_or_hdulist, **kwargs)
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


