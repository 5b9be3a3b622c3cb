"""Refusals of broken FITS files and headers, before any number is computed from them.

Each check raises :class:`HeaderError` naming the file or extension, the keyword and what
was found, so that a truncated file, a duplicated extension or an unreadable keyword
never becomes a plausible WCS:

* :func:`open_complete`: the file opens and holds every extension it declares (NEXTEND),
  with no truncated header, data or gzip stream;
* :func:`check_sci_extensions`: each SCI extension once (no duplicate EXTVER), each
  CCDCHIP once;
* :func:`check_wcs_keywords`: CRVAL, CRPIX and the CD matrix present, numbers, finite.
"""

from __future__ import annotations

import gzip
import os
import warnings
import zlib
from collections.abc import Iterable, Sequence

import numpy as np
from astropy.io import fits
from astropy.io.fits.verify import VerifyWarning

from ..errors import HeaderError

__all__ = ["WCS_KEYWORDS", "HeaderError", "check_sci_extensions", "check_wcs_keywords",
           "extver", "keyword_number", "open_complete"]


#: Accepted range of VAFACTOR, the velocity-aberration scale factor of the exposure
#: (``1 + v cos(theta) / c``: HST's and the Earth's velocities, |v| < 40 km/s, keep it within
#: 1.4e-4 of 1). A value outside 1 +- 0.01 is not an aberration factor (a corrupted or
#: foreign header) and would scale the plate scale by it.
VAFACTOR_RANGE: tuple[float, float] = (0.99, 1.01)


#: Keywords of the celestial WCS that must be present as finite numbers (the header's
#: linear WCS: reference pixel, reference value and the CD matrix of an _flt/_flc file).
WCS_KEYWORDS: tuple[str, ...] = ("CRPIX1", "CRPIX2", "CRVAL1", "CRVAL2",
                                 "CD1_1", "CD1_2", "CD2_1", "CD2_2")

_CHUNK = 1 << 24


def _check_gzip(path: str) -> None:
    """Read a gzip file to its end: a truncated or corrupted stream raises HeaderError."""
    try:
        with gzip.open(path, "rb") as stream:
            while stream.read(_CHUNK):
                pass
    except (EOFError, gzip.BadGzipFile, zlib.error, OSError) as exc:
        raise HeaderError(f"{path}: the gzip file is truncated or corrupted ({exc}); the"
                          " FITS extensions after the damage cannot be read") from exc


def _declared_extensions(hdulist: fits.HDUList, name: str) -> None:
    nextend = hdulist[0].header.get("NEXTEND")
    if nextend is None:
        return
    if isinstance(nextend, bool) or not isinstance(nextend, (int, np.integer)):
        raise HeaderError(f"{name}: NEXTEND = {nextend!r} in the primary header; needs the"
                          " number of extensions (an integer)")
    present = len(hdulist) - 1
    if present < nextend:
        raise HeaderError(f"{name}: the primary header declares NEXTEND = {nextend}"
                          f" extensions but only {present} can be read"
                          f" ({[h.name for h in hdulist[1:]]}): the file is truncated or"
                          " corrupted")


def open_complete(path_or_hdulist) -> tuple[fits.HDUList, bool]:
    """Open a FITS file read-only and check it is complete; return ``(hdulist, close)``.

    ``close`` says whether the caller opened it (and must close it). An HDUList given is
    checked against its NEXTEND only, and only if it was read from a file.

    Raises
    ------
    HeaderError
        For a file astropy cannot open, a truncated gzip stream, a header cut off
        ("Header size is not multiple of 2880"), data shorter than the headers declare, or
        fewer extensions than NEXTEND declares.
    TypeError
        If ``path_or_hdulist`` is neither a path nor an HDUList.
    """
    if isinstance(path_or_hdulist, fits.HDUList):
        if path_or_hdulist.filename():  # read from a file (one built in memory may differ)
            _declared_extensions(path_or_hdulist, path_or_hdulist.filename())
        return path_or_hdulist, False
    if not isinstance(path_or_hdulist, (str, os.PathLike)):
        raise TypeError(f"expected a path or an astropy.io.fits.HDUList, got"
                        f" {type(path_or_hdulist).__name__}")
    path = os.fspath(path_or_hdulist)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no such file: {path}")
    with open(path, "rb") as stream:
        is_gzip = stream.read(2) == b"\x1f\x8b"
    if is_gzip:
        _check_gzip(path)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", VerifyWarning)
        try:
            hdulist = fits.open(path, mode="readonly")
            hdulist.readall()
        except (OSError, EOFError, ValueError, IndexError) as exc:
            raise HeaderError(f"{path}: not a readable FITS file ({exc})") from exc
    try:
        damaged = [str(w.message) for w in caught if issubclass(w.category, VerifyWarning)
                   and ("corrupted" in str(w.message) or "truncated" in str(w.message))]
        if damaged:
            raise HeaderError(f"{path}: the file is truncated or corrupted (astropy:"
                              f" {damaged[0].strip()})")
        for w in caught:  # other astropy warnings are shown
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        if not is_gzip:
            size = os.path.getsize(path)
            info = hdulist.fileinfo(len(hdulist) - 1)
            end = info["datLoc"] + info["datSpan"]
            if size < end:
                raise HeaderError(f"{path}: the file holds {size} bytes but its headers"
                                  f" declare {end} (extension {len(hdulist) - 1} is cut"
                                  " off): the file is truncated")
        _declared_extensions(hdulist, path)
    except BaseException:
        hdulist.close()
        raise
    return hdulist, True


def keyword_number(value, key: str, where: str = "", *, integer: bool = False,
                   positive: bool = False, within: tuple[float, float] | None = None,
                   why: str = "") -> float | int:
    """Return a header keyword's value as a finite number, or raise HeaderError naming it.

    Text, booleans and non-finite values are refused (astropy would read text as 0 in a
    WCS); ``integer`` requires a whole number, ``positive`` a value > 0, ``within = (lo,
    hi)`` one with ``lo <= value <= hi`` (``why``, if given, says why in the message).
    """
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.number))
    if ok:
        ok = bool(np.isfinite(float(value)))
    if ok and integer:
        ok = float(value) == int(value)
    if ok and positive:
        ok = float(value) > 0
    if ok and within is not None:
        ok = within[0] <= float(value) <= within[1]
    if not ok:
        need = ("a positive " if positive else "a finite ") + ("integer" if integer
                                                              else "number")
        if within is not None:
            need += f" within {within[0]} <= {key} <= {within[1]}"
        raise HeaderError(f"{where}: {key} = {value!r}; needs {need}"
                          + (f" ({why})" if why else ""))
    return int(value) if integer else float(value)


def extver(header: fits.Header) -> int:
    """Return EXTVER (1 if absent); anything but a positive integer raises HeaderError."""
    value = header.get("EXTVER", 1)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise HeaderError(f"extension {header.get('EXTNAME', '?')!r}: EXTVER = {value!r};"
                          " needs a positive integer (1, 2, ...)")
    return int(value)


def check_sci_extensions(exts: Sequence[tuple[str, int]], ccdchips: Iterable[int] = (),
                         where: str = "") -> None:
    """Refuse duplicated SCI extensions (same EXTVER) and duplicated CCDCHIPs.

    ``exts`` are the ``(EXTNAME, EXTVER)`` of the SCI extensions, ``ccdchips`` their
    CCDCHIP in the same order (or empty, to check EXTVER only).
    """
    seen: dict = {}
    for ext in exts:
        if ext in seen:
            raise HeaderError(f"{where}: two SCI extensions have EXTVER = {ext[1]}; each"
                              " chip needs its own EXTVER (SCI,1 and SCI,2)")
        seen[ext] = True
    chips = list(ccdchips)
    for i, chip in enumerate(chips):
        if chip in chips[:i]:
            first = exts[chips.index(chip)]
            raise HeaderError(
                f"{where}: SCI,{first[1]} and SCI,{exts[i][1]} both have CCDCHIP = {chip};"
                " the two chips of an exposure are CCDCHIP = 2 (UVIS2, SCI,1) and"
                " CCDCHIP = 1 (UVIS1, SCI,2)")


def check_wcs_keywords(header: fits.Header, where: str = "") -> None:
    """Refuse a header whose celestial WCS keywords are missing or not finite numbers.

    astropy.wcs reads an unconvertible value (``CRVAL1 = 'abc'``) as 0 and a missing CD
    element as 0 (with a ``FITSFixedWarning`` at most): a WCS many arcminutes off. Here
    each of :data:`WCS_KEYWORDS` must be present, a number (not text or a boolean) and
    finite, and CRVAL2 (a declination) within [-90, 90].
    """
    missing = [k for k in WCS_KEYWORDS if k not in header]
    if missing:
        raise HeaderError(f"{where}: WCS keyword(s) {', '.join(missing)} missing; needs"
                          f" {', '.join(WCS_KEYWORDS)} (a _flt/_flc header's linear WCS)")
    for key in WCS_KEYWORDS:
        value = header[key]
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
            raise HeaderError(f"{where}: {key} = {value!r} is not a number; needs a number"
                              " (degrees for CRVAL, pixels for CRPIX, degrees/pixel for CD)")
        if not np.isfinite(float(value)):
            raise HeaderError(f"{where}: {key} = {value!r} is not finite")
    if not -90.0 <= float(header["CRVAL2"]) <= 90.0:
        raise HeaderError(f"{where}: CRVAL2 = {header['CRVAL2']!r}; a declination needs"
                          " -90 <= CRVAL2 <= 90 (degrees)")
