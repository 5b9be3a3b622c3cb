"""Headerlets: a WCS kept whole inside its file, with its own SIP and look-up tables.

A headerlet (the stwcs form, STScI's way of archiving HST WCSs) is a small FITS file
embedded in an extension ``EXTNAME = 'HDRLET'`` (``XTENSION = 'HDRLET'``) of the science
file: a primary header naming the WCS and its distortion (``HDRNAME``, ``WCSNAME``,
``DISTNAME``, ``SIPNAME``, ``NPOLFILE``, ``D2IMFILE``, ``IDCTAB``), one ``SIPWCS``
extension per science extension with the WCS keywords (linear part, SIP, the
``CPDIS``/``D2IM`` records, the ``IDC*``/``OC*`` terms; ``TG_ENAME``/``TG_EVER`` name the
target) and the ``WCSDVARR``/``D2IMARR`` tables it refers to. stwcs
(``headerlet.restore_from_headerlet``) and :func:`restore` both put it back as the
primary WCS.

The keywords are copied as cards, never re-derived, so a restored WCS is the archived one
to the last digit. Header keywords are FITS (1-based pixels).
"""

from __future__ import annotations

import gzip
import re
import time
from collections.abc import Iterable, Sequence

from astropy.io import fits

__all__ = [
    "HDRLET",
    "REFERENCE_KEYWORDS",
    "apply_headerlet",
    "distortion_name",
    "find_headerlets",
    "headerlet_hdu",
    "make_headerlet",
    "read_headerlet",
    "remove_wcs",
]

#: EXTNAME (and XTENSION) of a headerlet extension.
HDRLET = "HDRLET"

#: Primary-header keywords naming an exposure's distortion model (stwcs's list).
REFERENCE_KEYWORDS: tuple[str, ...] = ("NPOLFILE", "IDCTAB", "D2IMFILE", "SIPNAME", "DISTNAME")

# The linear part of a WCS and the figures of its fit, which alternates have too
# (``name + key``; stwcs's ``RMS_RA``/``NMATCH``... of an alignment).
_LINEAR = (r"WCSAXES|WCSNAME|CRPIX\d|CRVAL\d|CDELT\d|CTYPE\d|CUNIT\d|CROTA\d|CD\d_\d|PC\d_\d"
           r"|PV\d_\d+|PS\d_\d+|LONPOLE|LATPOLE|RADESYS|RESTFRQ|RESTWAV|MJDREF"
           r"|CRDER\d|CSYER\d|RMS_RA|RMS_DEC|NMATCH|CATALOG|FITNAME")
_LINEAR_KEY = re.compile(rf"^({_LINEAR})$")
# An alternate's own copy of a SIP polynomial (``A_3_1B``: an old stwcs convention that no
# reader applies), archived and removed with that alternate.
_ALT_SIP_KEY = re.compile(r"^(A_ORDER|B_ORDER|AP_ORDER|BP_ORDER|A_DMAX|B_DMAX"
                          r"|(A|B|AP|BP)_\d+_\d+)$")
#: Keywords of a primary WCS (no alternate letter) with its SIP polynomial.
WCS_KEY = re.compile(rf"^({_LINEAR}|A_ORDER|B_ORDER|AP_ORDER|BP_ORDER|A_DMAX|B_DMAX"
                     r"|(A|B|AP|BP)_\d+_\d+)$")
#: Keywords of the primary WCS's look-up tables, and the figures wfc3gwcs writes about them.
TABLE_KEY = re.compile(r"^(CPDIS\d|CPERR\d|D2IMDIS\d|D2IMERR\d|D2IMEXT|NPOLEXT|AXISCORR"
                       r"|DPERR[A-Z]+)$")
#: Record-valued keywords of the look-up tables (``DP1.EXTVER = 1``...).
RECORD_KEY = re.compile(r"^(DP\d|D2IM\d)\.")
#: The IDCTAB terms HST tools read from a SCI header (stwcs ``HSTWCS.readIDCCoeffs``).
IDC_KEY = re.compile(r"^(OCX1[01]|OCY1[01]|IDCSCALE|IDCTHETA|IDCXREF|IDCYREF|IDCV2REF"
                     r"|IDCV3REF|TDDALPHA|TDDBETA)$")
# Restored from the headerlet where it has them (not stwcs's: wfc3gwcs's own extras).
_EXTRA_KEY = re.compile(r"^(ORIENTAT|S_REGION)$")
_TABLE_EXTNAMES = ("WCSDVARR", "D2IMARR")


def _is_wcs(name: str) -> bool:
    return bool(WCS_KEY.match(name) or TABLE_KEY.match(name) or RECORD_KEY.match(name)
                or IDC_KEY.match(name))


def distortion_name(sipname: str, npolname: str, d2imname: str) -> str:
    """Return a ``DISTNAME``, ``SIPNAME-NPOL-D2IM``, as stwcs builds it.

    ``npolname``/``d2imname`` are the tables' root names, ``"NOMODEL"`` for none (what
    stwcs's headerlets write: ``ibc301qrq_v5r1512gi-NOMODEL-NOMODEL``); only a name
    ``"NONE"`` is left out.
    """
    name = sipname.strip()
    if npolname != "NONE" or d2imname != "NONE":
        name += f"-{npolname.strip()}"
        if d2imname != "NONE":
            name += f"-{d2imname.strip()}"
    return name


def _card(card: fits.Card, name: str | None = None) -> fits.Card:
    """A copy of ``card``, its text kept to the character (under keyword ``name``)."""
    if name is None:
        return fits.Card.fromstring(card.image)
    return fits.Card.fromstring(name.ljust(8) + card.image[8:])


def _wcs_cards(header: fits.Header, key: str) -> list[fits.Card]:
    """The cards of the WCS ``key`` of ``header`` under primary names: the linear part of
    that key, then the SIP, tables and IDC terms (shared by every key of the header)."""
    key = key.strip()
    cards = []
    for card in header.cards:
        name = card.keyword
        if key:
            if name.endswith(key) and _LINEAR_KEY.match(name[:-1]):
                cards.append(_card(card, name[:-1]))
            elif name.endswith(key) and _ALT_SIP_KEY.match(name[:-1]):
                cards.append(_card(card))
        elif _LINEAR_KEY.match(name):
            cards.append(_card(card))
    for card in header.cards:
        name = card.keyword
        extra = not key and _EXTRA_KEY.match(name)  # the primary WCS's own footprint...
        if (_is_wcs(name) or extra) and not _LINEAR_KEY.match(name):
            cards.append(_card(card))
    return cards


def _table_hdus(header: fits.Header, hdulist: fits.HDUList) -> list[fits.ImageHDU]:
    """Copies of the ``WCSDVARR``/``D2IMARR`` extensions ``header``'s records refer to."""
    out = []
    for prefix, extname in (("DP", "WCSDVARR"), ("D2IM", "D2IMARR")):
        for axis in (1, 2):
            record = f"{prefix}{axis}.EXTVER"
            if record in header:
                ver = int(header[record])
                try:
                    hdu = hdulist[extname, ver]
                except KeyError as exc:
                    raise ValueError(f"{record} = {ver} but the file has no ({extname!r},"
                                     f" {ver}) extension: the look-up table is missing"
                                     ) from exc
                out.append(fits.ImageHDU(hdu.data.copy(), hdu.header.copy()))
    return out


def _reference_values(primary: fits.Header) -> dict[str, str]:
    """The primary header's distortion names, with stwcs's defaults where absent."""
    values = {k: str(primary.get(k, "N/A")).strip() or "N/A" for k in REFERENCE_KEYWORDS}
    if "SIPNAME" not in primary:
        values["SIPNAME"] = "UNKNOWN"
    if "DISTNAME" not in primary:
        values["DISTNAME"] = distortion_name(values["SIPNAME"],
                                             _root(values["NPOLFILE"], "_npl"),
                                             _root(values["D2IMFILE"], "_d2i"))
    return values


def _root(reference: str, suffix: str) -> str:
    """Root name of a reference file (``iref$x1_npl.fits`` -> ``x1``), NOMODEL for none."""
    if reference.strip().upper() in ("", "N/A", "NONE", "INDEF"):
        return "NOMODEL"
    name = reference.split("$")[-1].split("/")[-1].strip()
    name = re.sub(r"\.fits(\.gz)?$", "", name, flags=re.IGNORECASE)
    return name[:-len(suffix)] if name.endswith(suffix) else name


def make_headerlet(hdulist: fits.HDUList, sci_exts: Sequence[tuple[str, int]], *,
                   hdrname: str, key: str = " ", alternates: str = "",
                   descrip: str = "") -> fits.HDUList:
    """Return the headerlet (an HDUList) of WCS ``key`` of the extensions ``sci_exts``.

    Parameters
    ----------
    hdulist : astropy.io.fits.HDUList
        The science file (not modified).
    sci_exts : sequence of (str, int)
        ``[("SCI", 1), ("SCI", 2)]``: the extensions whose WCS is archived.
    hdrname : str
        ``HDRNAME`` of the headerlet (stwcs archives a primary WCS under its WCSNAME).
    key : str
        ``" "`` for the primary WCS, else the alternate's letter (its linear part and the
        file's distortion, which every key of a header shares).
    alternates : str
        The alternate keys this WCS was also stored under (``ALTKEYS``, so that
        :func:`apply_headerlet` can put them back).
    descrip : str
        ``DESCRIP`` of the headerlet.
    """
    primary = hdulist[0].header
    refs = _reference_values(primary)
    first = hdulist[sci_exts[0]].header
    wcsname = str(first.get("WCSNAME" + key.strip(), hdrname))
    phdu = fits.PrimaryHDU()
    ph = phdu.header
    ph["DESTIM"] = (str(primary.get("ROOTNAME", "")).strip(), "Destination observation root")
    ph["HDRNAME"] = (hdrname, "Headerlet name")
    ph["DATE"] = (time.strftime("%Y-%m-%dT%H:%M:%S"), "Date FITS file was generated")
    ph["WCSNAME"] = (wcsname, "Coordinate system title")
    ph["DISTNAME"] = (refs["DISTNAME"], "Distortion model name")
    ph["SIPNAME"] = (refs["SIPNAME"], "origin of SIP polynomial distortion model")
    ph["NPOLFILE"] = (refs["NPOLFILE"], "origin of non-polynomial distortion model")
    ph["D2IMFILE"] = (refs["D2IMFILE"], "origin of detector to image correction")
    ph["IDCTAB"] = (refs["IDCTAB"], "origin of Polynomial Distortion")
    ph["AUTHOR"] = ("wfc3gwcs", "headerlet created by this user")
    ph["DESCRIP"] = (descrip[:46], "description of the solution")
    for k in ("RMS_RA", "RMS_DEC"):
        ph[k] = (first.get(f"CRDER{1 if k == 'RMS_RA' else 2}{key.strip()}", 0),
                 "RMS at ref pix of headerlet solution")
    ph["NMATCH"] = (first.get("NMATCH" + key.strip(), 0), "Number of sources used")
    ph["CATALOG"] = (first.get("CATALOG" + key.strip(), ""), "Astrometric catalog used")
    for k in ("UPWCSVER", "PYWCSVER"):
        ph[k] = (primary.get(k, " "), "Version of STWCS/PYWCS used to update the WCS")
    if alternates:
        ph["ALTKEYS"] = (alternates, "alternate keys that held this WCS (wfc3gwcs)")
    hdus: list[fits.hdu.base.ExtensionHDU] = []
    tables: list[fits.ImageHDU] = []
    for ext in sci_exts:
        header = hdulist[ext].header
        sip = fits.Header(_wcs_cards(header, key))
        sip["TG_ENAME"] = (ext[0], "Target science data extname")
        sip["TG_EVER"] = (int(ext[1]), "Target science data extver")
        hdus.append(fits.ImageHDU(header=sip, name="SIPWCS", ver=int(ext[1])))
        tables += _table_hdus(header, hdulist)
    return fits.HDUList([phdu, *hdus, *tables])


def headerlet_hdu(headerlet: fits.HDUList, extver: int) -> fits.hdu.base.NonstandardExtHDU:
    """Return ``headerlet`` as an ``HDRLET`` extension (stwcs's ``HeaderletHDU`` form)."""
    hdu = fits.FitsHDU.fromhdulist(headerlet, compress=False)
    ph = headerlet[0].header
    hdu.header["XTENSION"] = HDRLET
    for k in ("HDRNAME", "DATE", "SIPNAME", "WCSNAME", "DISTNAME", "NPOLFILE", "D2IMFILE"):
        hdu.header[k] = (ph[k], ph.comments[k])
    hdu.header["EXTNAME"] = (HDRLET, "Extension name")
    hdu.header["EXTVER"] = int(extver)
    return hdu


def read_headerlet(hdu) -> fits.HDUList:
    """Return the headerlet inside an ``HDRLET`` extension, read with or without stwcs."""
    if hasattr(hdu, "hdulist"):  # astropy's FitsHDU, stwcs's HeaderletHDU
        return fits.HDUList([h.copy() for h in hdu.hdulist])
    data = bytes(hdu.data) if hdu.data is not None else b""
    if hdu.header.get("COMPRESS", False):
        data = gzip.decompress(data)
    inner = fits.HDUList.fromstring(data)
    return fits.HDUList([h.copy() for h in inner])


def find_headerlets(hdulist: fits.HDUList) -> dict[str, int]:
    """Return ``{HDRNAME: index}`` of the headerlet extensions of ``hdulist``."""
    return {str(h.header.get("HDRNAME", "")).strip(): i for i, h in enumerate(hdulist)
            if i and str(h.header.get("EXTNAME", "")).strip().upper() == HDRLET}


def remove_wcs(header: fits.Header, keys: Iterable[str] = (),
               also: re.Pattern | None = None) -> fits.Header:
    """Return ``header`` without its primary WCS (linear part, SIP, tables, IDC terms),
    without the linear part of the alternates ``keys``, and without the keywords ``also``
    matches (one pass over the cards)."""
    alt = {k.strip() for k in keys if k.strip()}

    def drop(name: str) -> bool:
        if _is_wcs(name) or (also is not None and also.match(name)):
            return True
        return bool(alt and name[-1:] in alt and (_LINEAR_KEY.match(name[:-1])
                                                  or _ALT_SIP_KEY.match(name[:-1])))

    return fits.Header([_card(c) for c in header.cards if not drop(c.keyword)])


def apply_headerlet(hdulist: fits.HDUList, headerlet: fits.HDUList,
                    alternates: Sequence[fits.HDUList] = ()) -> fits.HDUList:
    """Return a copy of ``hdulist`` whose primary WCS is ``headerlet``'s.

    The current primary WCS and tables of every target extension are replaced by the
    headerlet's cards and tables; the primary header's distortion names
    (:data:`REFERENCE_KEYWORDS`) are the headerlet's. Each headerlet of ``alternates``
    (same distortion, ``ALTKEYS`` set) is put back as those alternate keys.
    """
    targets = {}
    for h in headerlet[1:]:
        if str(h.header.get("EXTNAME", "")).strip().upper() == "SIPWCS":
            targets[(str(h.header["TG_ENAME"]).strip().upper(), int(h.header["TG_EVER"]))] = h
    if not targets:
        raise ValueError(f"headerlet {headerlet[0].header.get('HDRNAME')!r} has no SIPWCS"
                         " extension: nothing to restore")
    out = fits.HDUList()
    for hdu in hdulist:
        if hdu.name in _TABLE_EXTNAMES:
            continue
        if isinstance(hdu, fits.hdu.base.NonstandardExtHDU):
            out.append(hdu)  # headerlets: astropy's copy() of these drops their data
            continue
        new = hdu.copy()
        label = (hdu.name, hdu.ver)
        if label in targets:
            keys = "".join(str(a[0].header.get("ALTKEYS", "")) for a in alternates)
            header = remove_wcs(hdu.header, keys)
            for card in _wcs_cards(targets[label].header, " "):
                if _EXTRA_KEY.match(card.keyword) and card.keyword in header:
                    header[card.keyword] = (card.value, card.comment)  # where it was
                else:
                    header.append(card)
            for k in REFERENCE_KEYWORDS:  # where the SCI header repeats the primary's
                if k in header and k in headerlet[0].header:
                    header[k] = headerlet[0].header[k]
            for alt in alternates:
                cards = {c.keyword: c for c in _wcs_cards(_target(alt, label).header, " ")
                         if _LINEAR_KEY.match(c.keyword)}
                for key in str(alt[0].header.get("ALTKEYS", "")):
                    for name, card in cards.items():
                        header.append(_card(card, name + key))
            new.header = header
        out.append(new)
    ph = headerlet[0].header
    for k in REFERENCE_KEYWORDS:
        if k in ph:
            out[0].header.set(k, ph[k], ph.comments[k])
    out.extend(fits.ImageHDU(h.data.copy(), h.header.copy()) for h in headerlet[1:]
               if h.name in _TABLE_EXTNAMES)
    return out


def _target(headerlet: fits.HDUList, label: tuple[str, int]):
    for h in headerlet[1:]:
        if (str(h.header.get("TG_ENAME", "")).strip().upper(),
                int(h.header.get("TG_EVER", -1))) == label:
            return h
    raise ValueError(f"headerlet {headerlet[0].header.get('HDRNAME')!r} has no WCS for"
                     f" {label}")
