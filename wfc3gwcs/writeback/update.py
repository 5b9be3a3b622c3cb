"""Write this package's WCS back into a copy of a WFC3/UVIS ``_flt``/``_flc`` file.

Each SCI extension's primary WCS becomes the pipeline WCS as a FITS WCS in the form stwcs
and drizzlepac write themselves (``CDi_j``, forward TAN-SIP, ``CPDIS``/``WCSDVARR`` and
``D2IMARR`` look-up tables, see :mod:`wfc3gwcs.writeback.lookup`), read by
``astropy.wcs.WCS(header, hdulist)``, stwcs ``HSTWCS``, drizzlepac and DS9, with a new
``WCSNAME``, the approximation's measured error (``DPERR*``, pixels), ``ORIENTAT`` and the
IDCTAB terms (``IDCSCALE``, ``OCX/OCY``) of the new WCS, and ``S_REGION`` updated where the
source had one. The primary header names the new distortion model
(:mod:`wfc3gwcs.writeback.identity`).

The previous WCS is kept whole, the way stwcs keeps it when a WCS with another
distortion model is applied: the primary WCS (linear part, SIP, look-up tables) as a
headerlet extension named after its WCSNAME, and so is each alternate WCS (they share the
primary's distortion keywords, so they could not stay as alternates of the new one; the
OPUS key ``O``, a plain TAN that stwcs never archives, stays). :func:`wfc3gwcs.restore_fits`
or stwcs's ``headerlet.restore_from_headerlet`` put it back.

:func:`fits_wcs_extensions` does it in memory; :func:`update_fits` writes a new file
atomically (temporary file in the destination directory, fsync, rename). The source is
opened read-only and never modified.
"""

from __future__ import annotations

import gzip
import logging
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from astropy.io import fits

from ..headers.chip import PathOrHDUList, _open
from ..wcs.fits import ExposureWCS, chip_solution, one_exposure_wcs
from .fits_reuse import reused_fits_wcs
from .headerlet import (
    HDRLET,
    REFERENCE_KEYWORDS,
    find_headerlets,
    headerlet_hdu,
    make_headerlet,
    remove_wcs,
)
from .identity import hst_terms, identity_keywords, solution_tag
from .lookup import ChipFitsWCS, cd_matrix, wcs_to_fits

log = logging.getLogger(__name__)

__all__ = ["DEFAULT_WCSNAME", "FitsWriteback", "UpdatedFile", "fits_wcs_extensions",
           "is_written_back", "update_fits"]

#: WCSNAME given to the new primary WCS unless ``wcsname=`` says otherwise.
DEFAULT_WCSNAME: str = "WFC3GWCS-BELLINI2011"

#: Alternate keys left in place: stwcs's OPUS WCS (a plain TAN, never archived by stwcs).
KEPT_ALTERNATES: str = "O"

# Keywords a previous wfc3gwcs write-back left (provenance, the old error figures).
_OURS = re.compile(r"^(WG[A-Z]+|WCSDRMS|WCSDMAX|WCSDMAXA|WCSDSTEP)$")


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
    archive : str
        ``HDRNAME`` of the headerlet that holds the previous primary WCS (new, or already
        in the file).
    headerlets : list of astropy.io.fits.HDUList
        The new headerlets (written as ``HDRLET`` extensions): the previous primary WCS
        and alternates.
    primary : dict
        Primary-header keywords naming the new distortion model (``IDCTAB``, ``NPOLFILE``,
        ``D2IMFILE``, ``SIPNAME``, ``DISTNAME``).
    exposure : ExposureWCS
        The pipeline WCSs that were written.
    notes : list of str
        What was done (table sizes, alternates archived, ...).
    """

    headers: dict[str, fits.Header]
    extensions: list[fits.ImageHDU]
    reports: dict[str, ChipFitsWCS]
    archive: str
    headerlets: list[fits.HDUList]
    primary: dict[str, tuple[str, str]]
    exposure: ExposureWCS
    notes: list[str] = field(default_factory=list)

    def apply(self, hdulist: fits.HDUList) -> fits.HDUList:
        """Return a new HDUList: ``hdulist`` with the new SCI headers, tables and headerlets.

        Old ``WCSDVARR``/``D2IMARR`` extensions (the replaced WCS's tables, archived in
        its headerlet) are dropped; ``hdulist`` itself is not modified.
        """
        from .._version import __version__

        out, kept = fits.HDUList(), []
        for hdu in hdulist:
            if hdu.name in ("WCSDVARR", "D2IMARR"):
                continue
            if isinstance(hdu, fits.hdu.base.NonstandardExtHDU):
                kept.append(hdu)  # headerlets: astropy's copy() of these drops their data
                continue
            label = f"{hdu.name},{hdu.ver}"
            new = hdu.copy()
            if label in self.headers:
                new.header = self.headers[label].copy()
            out.append(new)
        primary = out[0].header
        for key, (value, comment) in self.primary.items():
            primary.set(key, value, comment)
        primary["WFC3GWCS"] = (__version__, "wfc3gwcs version that wrote the WCS")
        primary["WGARCHIV"] = (self.archive, "headerlet holding the replaced WCS")
        primary.add_history(f"wfc3gwcs {__version__}: primary WCS of"
                            f" {', '.join(self.headers)} replaced by the Bellini et al."
                            f" (2011) solution (TAN-SIP + look-up tables); previous WCS in"
                            f" headerlet {self.archive!r}")
        out.extend(self.extensions)  # the tables, then the headerlets, as stwcs orders them
        out.extend(kept)
        n = sum(1 for h in out if h.name == HDRLET)
        out.extend(headerlet_hdu(h, n + k) for k, h in enumerate(self.headerlets, start=1))
        if "NEXTEND" in primary:
            primary["NEXTEND"] = len(out) - 1
        return out

    def summary(self) -> str:
        """One line per chip: error figures, and where the previous WCS is kept."""
        lines = []
        for label, r in self.reports.items():
            lines.append(f"{label}: rms {r.rms_px:.2e} px, max {r.max_px:.2e} px"
                         f" (> 1 px from a lithographic line; {r.max_all_px:.2e} px next to"
                         f" a line) on {r.n} points")
        lines.append(f"previous WCS kept as headerlet {self.archive!r}"
                     " (wfc3gwcs restore, or stwcs headerlet.restore_from_headerlet)")
        return "\n".join(lines)


_LINEAR_NAMES = ("CTYPE1", "CTYPE2", "CRPIX1", "CRPIX2", "CRVAL1", "CRVAL2", "CD1_1", "CD1_2",
                 "CD2_1", "CD2_2", "PC1_1", "PC1_2", "PC2_1", "PC2_2", "CDELT1", "CDELT2")


def _linear_values(header: fits.Header, key: str) -> tuple:
    """The linear part of WCS ``key`` (``" "``: the primary), to tell equal WCSs apart."""
    return tuple(header.get(name + key.strip()) for name in _LINEAR_NAMES)


def _archive(hdulist: fits.HDUList, sci_exts: list[tuple[str, int]]
             ) -> tuple[str, list[fits.HDUList], set[str], list[str]]:
    """Headerlets of the primary WCS and of each alternate (but the kept ones).

    Returns the HDRNAME holding the primary WCS, the new headerlet HDUs, the alternate
    keys to remove and notes. A WCS already archived under its name (by stwcs or an
    earlier write-back) is not archived again, as stwcs does.
    """
    first = hdulist[sci_exts[0]].header
    existing = set(find_headerlets(hdulist))
    wcsname = str(first.get("WCSNAME", "")).strip()
    root = str(hdulist[0].header.get("ROOTNAME", "")).strip()
    hdrname = wcsname or f"{root}_orig"
    linear = {}  # HDRNAME -> (linear cards of the first chip, keys)
    new: dict[str, fits.HDUList] = {}
    notes = []
    keys = sorted(k[-1] for k in first if re.fullmatch(r"WCSNAME[A-Z]", k)
                  and k[-1] not in KEPT_ALTERNATES)

    if hdrname not in existing:
        new[hdrname] = make_headerlet(hdulist, sci_exts, hdrname=hdrname,
                                      descrip="previous primary WCS (wfc3gwcs update)")
    linear[hdrname] = [_linear_values(first, " "), ""]
    for key in keys:
        name = str(first[f"WCSNAME{key}"]).strip() or f"{root}_{key}"
        mine = _linear_values(first, key)
        same = next((h for h, (c, _) in linear.items() if c == mine
                     and (h == name or h.startswith(f"{name}_"))), None)
        if same is None:
            same = name if name not in linear else f"{name}_{key}"
            if same not in existing:
                new[same] = make_headerlet(hdulist, sci_exts, hdrname=same, key=key,
                                           descrip=f"alternate WCS {key} (wfc3gwcs update)")
            linear[same] = [mine, ""]
        linear[same][1] += key
        notes.append(f"alternate WCS {key} ({name!r}) archived in headerlet {same!r}")
    for name, headerlet in new.items():
        if linear[name][1]:
            headerlet[0].header["ALTKEYS"] = (linear[name][1],
                                              "alternate keys that held this WCS (wfc3gwcs)")
    return hdrname, list(new.values()), set(keys), notes


def fits_wcs_extensions(src: PathOrHDUList, *, solution=None, wcsname: str = DEFAULT_WCSNAME,
                        exposure: ExposureWCS | None = None, table_step: int | None = None,
                        tables: bool | str = "auto", reuse: bool = True,
                        **kwargs) -> FitsWriteback:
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
        See :func:`wfc3gwcs.writeback.lookup.fits_approximation`.
    reuse : bool
        Take each chip's SIP and look-up tables from the approximation fitted once per
        solution, chip and image geometry in this process and move it to the exposure's
        pointing through ``CRVAL`` and ``CD`` (:mod:`wfc3gwcs.writeback.fits_reuse`; checked,
        else fitted afresh). ``False``: fit every chip (slow: ~1.5 s a chip).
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
            exposure = one_exposure_wcs(hdulist, solution=solution, **kwargs)
        approx_kw: dict[str, Any] = {"tables": tables}
        if table_step is not None:
            approx_kw["table_step"] = table_step
        sci_exts = [exposure.chips[label].ext for label in exposure.wcs]
        archive, headerlets, removed, notes = _archive(hdulist, sci_exts)
        headers, wcs_headers, exts, reports, solutions = {}, {}, [], {}, {}
        for k, (label, w) in enumerate(exposure.wcs.items()):
            chip = exposure.chips[label]
            solutions[chip.chip] = chip_solution(chip, solution)
            to_fits = reused_fits_wcs if reuse else wcs_to_fits
            report = to_fits(w, solution=solutions[chip.chip], **approx_kw)
            wcs_headers[label], chip_exts = report.header_and_extensions(
                first_extver=2 * k + 1)
            reports[label] = report
            exts.extend(chip_exts)
            notes += [f"{label}: {n}" for n in report.notes]
        chip0 = next(iter(exposure.chips.values()))
        primary = identity_keywords(
            solution_tag(chip0.filter, solutions),
            str(hdulist[0].header.get("ROOTNAME", "")).strip(),
            tables=any(e.name == "WCSDVARR" for e in exts),
            d2im=any(e.name == "D2IMARR" for e in exts))
        for label, w in exposure.wcs.items():
            headers[label] = _chip_header(hdulist[exposure.chips[label].ext].header,
                                          wcs_headers[label], reports[label], w,
                                          wcsname.strip(), removed, primary)
    finally:
        if close:
            hdulist.close()
    return FitsWriteback(headers, exts, reports, archive, headerlets, primary, exposure, notes)


def _chip_header(old: fits.Header, wcs_header: fits.Header, report: ChipFitsWCS, w,
                 wcsname: str, removed: set[str], primary: dict) -> fits.Header:
    """The new header of one SCI extension: ``old`` without its WCS (archived), the
    alternates ``removed`` and an earlier write-back's keywords, plus the new WCS."""
    new = remove_wcs(old, removed, also=_OURS)
    new.set("WCSNAME", wcsname, "wfc3gwcs: Bellini et al. (2011) solution")
    for card in wcs_header.cards:
        new.set(card.keyword, card.value, card.comment)
    if "S_REGION" in old:
        new["S_REGION"] = (s_region(w), "footprint of the chip (ICRS, deg)")
    _provenance_cards(new, getattr(w, "wfc3gwcs_meta", None) or {})
    cd = report.wcs.wcs.cd
    new["ORIENTAT"] = (float(np.degrees(np.arctan2(cd[0, 1], cd[1, 1]))),
                       "position angle of image y axis (deg. e of n)")
    for key, (value, comment) in hst_terms(old, cd_matrix(old), cd).items():
        new.set(key, value, comment)
    for key in REFERENCE_KEYWORDS:  # SCI headers (stwcs's restores) may repeat them
        if key in new:
            new[key] = primary[key]
    new.remove("HDRNAME", ignore_missing=True)  # the headerlet the old WCS came from
    return new


def s_region(wcs) -> str:
    """Return ``POLYGON ICRS ra dec ...``: the footprint of a pipeline WCS (degrees)."""
    corners = np.asarray(wcs.footprint())
    return "POLYGON ICRS " + " ".join(f"{ra:.8f} {dec:.8f}" for ra, dec in corners)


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


def checked_paths(src: str | os.PathLike, dst: str | os.PathLike, overwrite: bool
                  ) -> tuple[Path, Path]:
    """Return ``(src, dst)`` as paths, refusing a missing source, an existing output
    without ``overwrite`` and an output that is the source (never modified)."""
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise FileNotFoundError(f"no such file: {src}")
    if dst.exists() and not overwrite:
        raise FileExistsError(f"{dst} exists; pass overwrite=True (command line:"
                              " --overwrite) to replace it")
    if dst.exists() and dst.resolve() == src.resolve():
        raise ValueError(f"the output {dst} is the input: the source is never modified;"
                         " give another output file")
    return src, dst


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


@dataclass(frozen=True)
class UpdatedFile:
    """What a batch write-back did with one file (small: a batch keeps one per file).

    Attributes
    ----------
    path : str
        The file written (or found valid and skipped).
    archive : str
        ``HDRNAME`` of the headerlet holding the previous WCS.
    errors : dict
        ``{"SCI,1": (rms_px, max_px, max_all_px), ...}``: the approximation's error
        (farther than 1 px from a line: rms and max; max next to the lines).
    skipped : bool
        The output existed and was a complete write-back (``skip_existing``).
    """

    path: str
    archive: str
    errors: dict
    skipped: bool = False


def is_written_back(path: str | os.PathLike) -> bool:
    """True if ``path`` is a complete file written by ``update_fits`` (every SCI extension
    carries its figures and the headerlet it names is there)."""
    from ..headers.checks import open_complete

    try:
        hdulist, _ = open_complete(path)
    except Exception:
        return False
    with hdulist:
        primary = hdulist[0].header
        if "WFC3GWCS" not in primary or "WGARCHIV" not in primary:
            return False
        if primary["WGARCHIV"] not in find_headerlets(hdulist):
            return False
        sci = [h for h in hdulist if h.name == "SCI"]
        return bool(sci) and all("DPERRFMX" in h.header for h in sci)


def _written_summary(path: str | os.PathLike) -> UpdatedFile:
    with fits.open(path) as hl:
        errors = {f"SCI,{h.ver}": (h.header["DPERRFRM"], h.header["DPERRFMX"],
                                   h.header["DPERRMAX"]) for h in hl if h.name == "SCI"}
        return UpdatedFile(os.fspath(path), str(hl[0].header["WGARCHIV"]), errors, True)


def _update_task(src: str, options: dict) -> UpdatedFile:
    """One file of a batch write-back (module level: it runs in worker processes too)."""
    options = dict(options)
    dst = Path(options.pop("output_dir")) / Path(src).name
    if options.pop("skip_existing") and dst.exists():
        if is_written_back(dst):
            return _written_summary(dst)
        log.warning("%s is not a complete write-back (an interrupted run?); writing it"
                    " again", dst)
        options["overwrite"] = True
    result = update_fits(src, dst, **options)
    return UpdatedFile(os.fspath(dst), result.archive,
                       {k: (r.rms_px, r.max_px, r.max_all_px)
                        for k, r in result.reports.items()})


def _update_many(sources, output_dir, *, scheduler, jobs, progress, skip_existing, **options):
    from ..wcs.batch import expand_inputs, run_batch

    output_dir = Path(output_dir)
    if not output_dir.is_dir():
        raise NotADirectoryError(f"{output_dir}: for many images the output is a directory,"
                                 " and it does not exist")
    items = [os.fspath(i) for i in expand_inputs(sources)]
    names: dict[str, str] = {}
    for item in items:
        name = Path(item).name
        if name in names:
            raise ValueError(f"{names[name]!r} and {item!r} would both be written as"
                             f" {output_dir / name}")
        names[name] = item
        if (output_dir / name).resolve() == Path(item).resolve():
            raise ValueError(f"the output of {item} is the input: the source is never"
                             " modified; give another output directory")
    shared = {"output_dir": os.fspath(output_dir), "skip_existing": skip_existing, **options}
    return run_batch(_update_task, items, progress=progress, what="update_fits",
                     scheduler=scheduler, jobs=jobs, shared=shared)


def update_fits(src, dst: str | os.PathLike, *, solution=None,
                wcsname: str = DEFAULT_WCSNAME, overwrite: bool = False,
                exposure: ExposureWCS | None = None, scheduler: Any = "sync",
                jobs: int | None = None, skip_existing: bool = False,
                progress: bool | None = None, **kwargs):
    """Write a copy of ``src`` whose SCI extensions carry this package's WCS.

    Given many images (a list or a glob pattern) ``dst`` is a directory: each copy keeps
    its input's file name there, and a :class:`~wfc3gwcs.wcs.batch.BatchResult` of
    :class:`UpdatedFile` is returned, in input order, one bad file never stopping the
    others. ``scheduler`` (``"sync"``, ``"threads"``, ``"processes"`` or a
    ``dask.distributed.Client``, see :mod:`wfc3gwcs.scheduling`) and ``jobs`` say where
    they are processed; ``skip_existing=True`` leaves an output that is already a complete
    write-back (:func:`is_written_back`) and writes again one that is not, so an
    interrupted run resumes.

    Parameters
    ----------
    src : str or os.PathLike
        The ``_flt``/``_flc`` exposure, opened read-only: its bytes are never changed.
    dst : str or os.PathLike
        The file to write (``.gz`` is compressed). Written to a temporary file in its
        directory, fsynced, then renamed into place: a failure leaves no partial file.
    solution, wcsname, exposure, reuse, **kwargs
        See :func:`fits_wcs_extensions`.
    overwrite : bool
        Replace an existing ``dst`` (default False: ``FileExistsError``).

    Returns
    -------
    FitsWriteback or BatchResult
        What was written, with each chip's measured error (many images: a BatchResult of
        :class:`UpdatedFile`).

    Notes
    -----
    Read the result with ``astropy.wcs.WCS(hdulist["SCI", 1].header, hdulist)`` (the
    ``hdulist`` argument is needed for the look-up tables) or stwcs
    ``HSTWCS(hdulist, ext=("SCI", 1))``. The previous WCS is the headerlet
    ``result.archive``: :func:`wfc3gwcs.restore_fits` (or stwcs
    ``headerlet.restore_from_headerlet``) writes it back. Drizzle the result with
    drizzlepac's ``updatewcs=False`` (``docs/drizzling.md``).
    """
    from ..solutions import solutions_by_chip
    from ..wcs.batch import is_many

    if is_many(src):
        if exposure is not None:
            raise ValueError("exposure= is one exposure's WCS; it cannot go with many images")
        return _update_many(src, dst, scheduler=scheduler, jobs=jobs, progress=progress,
                            skip_existing=skip_existing, overwrite=overwrite,
                            solution=solutions_by_chip(solution), wcsname=wcsname, **kwargs)
    src, dst = checked_paths(src, dst, overwrite)
    with fits.open(src, mode="readonly") as hdulist:
        result = fits_wcs_extensions(hdulist, solution=solution, wcsname=wcsname,
                                     exposure=exposure, **kwargs)
        out = result.apply(hdulist)
        _write_atomic(out, dst, overwrite)
    return result
