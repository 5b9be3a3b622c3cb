"""Write this package's WCS back into a copy of a WFC3/UVIS ``_flt``/``_flc`` file.

Each SCI extension's primary WCS becomes the pipeline WCS as a FITS WCS that
``astropy.wcs.WCS(header, hdulist)``, drizzlepac and DS9 read (TAN-SIP plus
``CPDIS``/``WCSDVARR`` and ``D2IMARR`` look-up tables, see :mod:`wfc3gwcs.wcs.lookup`),
with a new ``WCSNAME``, ``S_REGION`` from the footprint and the approximation's measured
error (``WCSDRMS``, ``WCSDMAX``, ``WCSDMAXA``, pixels). The previous primary WCS is kept as
an alternate WCS under the next free key letter, its ``WCSNAME`` and SIP coefficients
suffixed with that letter (the stwcs convention this package's bundled header shows).

:func:`fits_wcs_extensions` does it in memory; :func:`update_fits` writes a new file
atomically (temporary file in the destination directory, fsync, rename). The source is
opened read-only and never modified.
"""

from __future__ import annotations

import contextlib
import gzip
import os
import re
import string
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from astropy.io import fits
from astropy.wcs import FITSFixedWarning, find_all_wcs

from .fits import ExposureWCS, PathOrHDUList, _open, chip_solution, wcs_from_exposure
from .lookup import ChipFitsWCS, wcs_to_fits

__all__ = ["DEFAULT_WCSNAME", "FitsWriteback", "fits_wcs_extensions", "update_fits"]

#: WCSNAME given to the new primary WCS unless ``wcsname=`` says otherwise.
DEFAULT_WCSNAME: str = "WFC3GWCS-BELLINI2011"

# Keywords of a primary WCS (no alternate letter): archived, then replaced.
_WCS_KEY = re.compile(
    r"^(WCSAXES|WCSNAME|CRPIX\d|CRVAL\d|CDELT\d|CTYPE\d|CUNIT\d|CROTA\d|CD\d_\d|PC\d_\d"
    r"|PV\d_\d+|PS\d_\d+|LONPOLE|LATPOLE|RADESYS|RESTFRQ|RESTWAV"
    r"|A_ORDER|B_ORDER|AP_ORDER|BP_ORDER|A_DMAX|B_DMAX|(A|B|AP|BP)_\d+_\d+)$")
# Keywords of the primary WCS's look-up tables and of our own error report: replaced.
_TABLE_KEY = re.compile(r"^(CPDIS\d|CPERR\d|D2IMDIS\d|D2IMERR\d|D2IMEXT|NPOLEXT|AXISCORR"
                        r"|WCSDRMS|WCSDMAX|WCSDMAXA|WCSDSTEP|S_REGION)$")
_RECORD_KEY = re.compile(r"^(DP\d|D2IM\d)\.")


@dataclass
class FitsWriteback:
    """The new SCI headers and table extensions of an exposure (nothing written yet).

    Attributes
    ----------
    headers : dict
        ``{"SCI,1": astropy.io.fits.Header, ...}``: each SCI extension's complete new header.
    extensions : list of astropy.io.fits.ImageHDU
        The ``WCSDVARR`` and ``D2IMARR`` extensions of every chip (unique EXTVERs).
    reports : dict
        ``{"SCI,1": ChipFitsWCS, ...}``: the FITS WCS and its measured error per chip.
    alternates : dict
        ``{"SCI,1": "D", ...}``: the key letter under which the previous primary WCS was kept.
    exposure : ExposureWCS
        The pipeline WCSs that were written.
    notes : list of str
        What was done (table sizes, keywords that could not be archived, ...).
    """

    headers: dict[str, fits.Header]
    extensions: list[fits.ImageHDU]
    reports: dict[str, ChipFitsWCS]
    alternates: dict[str, str]
    exposure: ExposureWCS
    notes: list[str] = field(default_factory=list)

    def apply(self, hdulist: fits.HDUList) -> fits.HDUList:
        """Return a new HDUList: ``hdulist`` with the new SCI headers and table extensions.

        Old ``WCSDVARR``/``D2IMARR`` extensions (the replaced WCS's tables) are dropped;
        ``hdulist`` itself is not modified.
        """
        from .. import __version__

        out = fits.HDUList()
        for hdu in hdulist:
            if hdu.name in ("WCSDVARR", "D2IMARR"):
                continue
            label = f"{hdu.name},{hdu.ver}"
            new = hdu.copy()
            if label in self.headers:
                new.header = self.headers[label].copy()
            out.append(new)
        out[0].header["WFC3GWCS"] = (__version__, "wfc3gwcs version that wrote the WCS")
        out[0].header.add_history(f"wfc3gwcs {__version__}: primary WCS of"
                                  f" {', '.join(self.headers)} replaced by the Bellini et al."
                                  " (2011) solution (TAN-SIP + look-up tables)")
        out.extend(self.extensions)
        return out

    def summary(self) -> str:
        """One line per chip: error figures and the alternate key of the previous WCS."""
        lines = []
        for label, r in self.reports.items():
            lines.append(f"{label}: rms {r.rms_px:.2e} px, max {r.max_px:.2e} px"
                         f" (> 1 px from a lithographic line; {r.max_all_px:.2e} px overall)"
                         f" on {r.n} points; previous WCS kept as key"
                         f" {self.alternates[label]!r}")
        return "\n".join(lines)


def _used_keys(header: fits.Header, hdulist: fits.HDUList) -> set[str]:
    used = {k[-1] for k in header if re.match(r"^(WCSNAME|CTYPE1|CRPIX1)[A-Z]$", k)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with contextlib.suppress(Exception):
            used |= {w.wcs.alt for w in find_all_wcs(header, keysel=None)}
    return {u for u in used if u.strip()}


def next_free_key(header: fits.Header, hdulist: fits.HDUList | None = None) -> str:
    """Return the first letter A..Z not used by an alternate WCS of ``header``."""
    used = _used_keys(header, hdulist)
    for letter in string.ascii_uppercase:
        if letter not in used:
            return letter
    raise ValueError(f"all 26 alternate WCS keys are in use ({''.join(sorted(used))});"
                     " cannot archive the primary WCS")


def archive_primary(header: fits.Header, key: str) -> tuple[fits.Header, list[str]]:
    """Return ``header`` with its primary WCS copied under alternate ``key`` and removed.

    Every primary WCS keyword (:data:`_WCS_KEY`: CRPIX, CRVAL, CD/PC, CTYPE, ..., WCSNAME,
    SIP) is copied as ``KEYWORD + key`` when that name fits in 8 characters; the names that
    do not (e.g. ``AP_ORDER``) are listed in the returned notes. Then the primary WCS, its
    look-up-table keywords and any previous wfc3gwcs report are removed.
    """
    out = header.copy()
    notes = []
    if "WCSNAME" not in out:
        out["WCSNAME"] = "UNNAMED"
    for card in header.cards:
        name = card.keyword
        if _WCS_KEY.match(name):
            alt = name + key
            if len(alt) > 8:
                notes.append(f"{name} not archived (no 8-character alternate name)")
                continue
            out.set(alt, card.value, card.comment)
    archived_name = out["WCSNAME"]
    out[f"WCSNAME{key}"] = archived_name
    for name in list(out.keys()):
        if _WCS_KEY.match(name) or _TABLE_KEY.match(name) or _RECORD_KEY.match(name):
            out.remove(name, ignore_missing=True, remove_all=True)
    return out, notes


def s_region(wcs) -> str:
    """Return ``POLYGON ICRS ra dec ...``: the footprint of a pipeline WCS (degrees)."""
    corners = np.asarray(wcs.footprint())
    return "POLYGON ICRS " + " ".join(f"{ra:.8f} {dec:.8f}" for ra, dec in corners)


def fits_wcs_extensions(src: PathOrHDUList, *, solution=None, wcsname: str = DEFAULT_WCSNAME,
                        exposure: ExposureWCS | None = None, table_step: int | None = None,
                        tables: bool | str = "auto", **kwargs) -> FitsWriteback:
    """Return the new SCI headers and look-up-table extensions of ``src``, in memory.

    Parameters
    ----------
    src : str, os.PathLike or HDUList
        The ``_flt``/``_flc`` exposure (opened read-only; never modified).
    solution : Solution, mapping {chip: Solution} or ASDF path, optional
        Your own solution (see :mod:`wfc3gwcs.solutions`); default the bundled one.
    wcsname : str
        WCSNAME of the new primary WCS.
    exposure : ExposureWCS, optional
        The pipeline WCSs to write (e.g. after alignment); default
        ``wcs_from_exposure(src, solution=solution, **kwargs)``.
    table_step, tables
        See :func:`wfc3gwcs.wcs.lookup.fits_approximation`.
    **kwargs
        Passed to :func:`wcs_from_exposure` (``fix_scale``, ``filter``, ...).

    Returns
    -------
    FitsWriteback
    """
    if not isinstance(wcsname, str) or not wcsname.strip():
        raise ValueError(f"wcsname must be a non-empty string, got {wcsname!r}")
    from ..solutions import solutions_by_chip

    solution = solutions_by_chip(solution)
    hdulist, close = _open(src)
    try:
        if exposure is None:
            exposure = wcs_from_exposure(hdulist, solution=solution, **kwargs)
        approx_kw = {"tables": tables}
        if table_step is not None:
            approx_kw["table_step"] = table_step
        headers, exts, reports, alternates, notes = {}, [], {}, {}, []
        for k, (label, w) in enumerate(exposure.wcs.items()):
            chip = exposure.chips[label]
            report = wcs_to_fits(w, solution=chip_solution(chip, solution), **approx_kw)
            wcs_header, chip_exts = report.header_and_extensions(first_extver=2 * k + 1)
            old = hdulist[chip.ext].header
            key = next_free_key(old, hdulist)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FITSFixedWarning)
                new, archive_notes = archive_primary(old, key)
            new.set("WCSNAME", wcsname.strip(), "wfc3gwcs: Bellini et al. (2011) solution")
            for card in wcs_header.cards:
                new.set(card.keyword, card.value, card.comment)
            new["S_REGION"] = (s_region(w), "footprint of the chip (ICRS, deg)")
            _provenance_cards(new, getattr(w, "wfc3gwcs_meta", None) or {})
            cd = report.wcs.wcs.cd
            new["ORIENTAT"] = (float(np.degrees(np.arctan2(cd[0, 1], cd[1, 1]))),
                               "position angle of image y axis (deg. e of n)")
            headers[label], reports[label], alternates[label] = new, report, key
            exts.extend(chip_exts)
            notes += [f"{label}: {n}" for n in report.notes + archive_notes]
    finally:
        if close:
            hdulist.close()
    return FitsWriteback(headers, exts, reports, alternates, exposure, notes)


def _provenance_cards(header: fits.Header, meta: dict) -> None:
    """Record where the WCS's numbers come from (issue 12: provenance travels with the
    file): the solution's origin, bibcode and table origin, the pointing fit, and the
    alignment if any (short FITS keywords; the full record is ``wcs.wfc3gwcs_meta``)."""
    sol = meta.get("solution") or {}
    if sol:
        header["WGSOLN"] = (str(sol.get("origin", ""))[:68], "wfc3gwcs solution origin")
        header["WGBIBCOD"] = (str(sol.get("bibcode", ""))[:68], "solution reference")
        header["WGTABLE"] = (str(sol.get("table_origin", ""))[:68],
                             "look-up table origin")
    fit = meta.get("pointing_fit") or {}
    if "rms_px" in fit:
        header["WGFITRMS"] = (float(fit["rms_px"]), "[pix] pointing fit to header WCS, rms")
    align = meta.get("alignment") or {}
    if align:
        if "rms_mas" in align:
            header["WGALRMS"] = (float(align["rms_mas"]), "[mas] alignment rms")
        if "n_used" in align:
            header["WGALN"] = (int(align["n_used"]), "stars used by the alignment")
        if align.get("reference"):
            header["WGALREF"] = (str(align["reference"])[:68], "alignment reference")


def _write_atomic(hdulist: fits.HDUList, dst: Path, overwrite: bool) -> None:
    """Write ``hdulist`` to ``dst`` with the package's one atomic writer (gzip if the name
    ends in ``.gz``)."""
    from .._atomic import atomic_write

    def write(stream) -> None:
        if dst.name.lower().endswith(".gz"):
            with gzip.GzipFile(fileobj=stream, mode="wb") as gz:
                hdulist.writeto(gz)
        else:
            hdulist.writeto(stream)

    atomic_write(dst, write, overwrite=overwrite,
                 hint="pass overwrite=True (command line: --overwrite)")


def update_fits(src: str | os.PathLike, dst: str | os.PathLike, *, solution=None,
                wcsname: str = DEFAULT_WCSNAME, overwrite: bool = False,
                exposure: ExposureWCS | None = None, **kwargs) -> FitsWriteback:
    """Write a copy of ``src`` whose SCI extensions carry this package's WCS.

    Parameters
    ----------
    src : str or os.PathLike
        The ``_flt``/``_flc`` exposure, opened read-only: its bytes are never changed.
    dst : str or os.PathLike
        The file to write (``.gz`` is compressed). Written to a temporary file in its
        directory, fsynced, then renamed into place: a failure leaves no partial file.
    solution, wcsname, exposure, **kwargs
        See :func:`fits_wcs_extensions`.
    overwrite : bool
        Replace an existing ``dst`` (default False: ``FileExistsError``).

    Returns
    -------
    FitsWriteback
        What was written, with each chip's measured error.

    Notes
    -----
    Read the result with ``astropy.wcs.WCS(hdulist["SCI", 1].header, hdulist)``: the
    ``hdulist`` argument is needed for the look-up tables. The previous primary WCS is
    ``WCS(header, key=result.alternates["SCI,1"])``.
    """
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise FileNotFoundError(f"no such file: {src}")
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst} exists; pass overwrite=True (command line:"
                              " --overwrite) to replace it")
    if dst.exists() and dst.resolve() == src.resolve():
        raise ValueError(f"the output {dst} is the input: the source is never modified;"
                         " give another output file")
    with fits.open(src, mode="readonly") as hdulist:
        result = fits_wcs_extensions(hdulist, solution=solution, wcsname=wcsname,
                                     exposure=exposure, **kwargs)
        out = result.apply(hdulist)
        _write_atomic(out, dst, overwrite)
    return result
