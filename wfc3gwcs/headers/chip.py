"""Read and check one SCI extension of a WFC3/UVIS ``_flt``/``_flc`` file.

:func:`read_chip_header` refuses, with a message naming the keyword and what was found,
what the Bellini et al. (2011) solution does not apply to (another instrument or detector,
binned data, a filter without a solution, an image not within the chip, a header with no
celestial WCS) and returns a :class:`ChipHeader`: what the WCS builders need of the header.
The checks of the file as a whole are in :mod:`.checks`.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass
from typing import TypeAlias, cast

import numpy as np
from astropy.io import fits
from astropy.wcs import WCS as FitsWCS

from ..solution import FILTERS
from .checks import (
    VAFACTOR_RANGE,
    HeaderError,
    check_sci_extensions,
    check_wcs_keywords,
    extver,
    keyword_number,
    open_complete,
)
from .geometry import check_image_geometry

__all__ = [
    "ChipHeader",
    "ExtSpec",
    "HeaderError",
    "PathOrHDUList",
    "nearest_filter",
    "read_chip_header",
    "sci_extensions",
]

log = logging.getLogger(__name__)

#: A path to a FITS file or an open HDUList.
PathOrHDUList: TypeAlias = str | os.PathLike | fits.HDUList

#: An extension: index, ``(EXTNAME, EXTVER)`` or ``"SCI,1"``.
ExtSpec: TypeAlias = int | tuple[str, int] | str


def nearest_filter(name: str) -> str:
    """Return the filter of :data:`wfc3gwcs.FILTERS` closest in wavelength to ``name``.

    The wavelength is read from the name (WFC3 names carry it in nm: F502N -> 502).
    """
    match = re.fullmatch(r"F(\d{3,4})[A-Z]*", name.strip().upper())
    if not match:
        raise HeaderError(f"cannot read a wavelength from filter name {name!r}")
    wave = int(match.group(1))
    return min(FILTERS, key=lambda f: abs(_filter_wavelength(f) - wave))


def _filter_wavelength(name: str) -> int:
    """The wavelength in nm a bundled filter's name carries (``"F606W"`` -> 606)."""
    match = re.match(r"F(\d+)", name)
    assert match is not None, name  # every name of FILTERS has one
    return int(match.group(1))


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
    sizes = tuple(keyword_number(_value(primary, header, f"SIZAXIS{i}", n), f"SIZAXIS{i}",
                                 where, integer=True, positive=True)
                  for i, n in ((2, data_shape[0]), (1, data_shape[1])))
    if data_shape[0] > sizes[0] or data_shape[1] > sizes[1]:
        raise HeaderError(f"{where}: NAXIS2 x NAXIS1 = {data_shape} exceeds SIZAXIS2 x"
                          f" SIZAXIS1 = {sizes} (overscan present, e.g. a _raw file);"
                          " needs a calibrated _flt/_flc image")
    offsets = tuple(keyword_number(header.get(k, 0.0), k, where) for k in ("LTV1", "LTV2"))
    try:
        shape, ltv = check_image_geometry(cast("tuple[int, int]", sizes),
                                          cast("tuple[float, float]", offsets))
    except ValueError as exc:
        raise HeaderError(f"{where}: {exc}") from exc
    return cast("tuple[int, int]", data_shape), shape, ltv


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
