"""Put back a WCS archived in a headerlet: undo ``wfc3gwcs update`` on a copy of the file.

:func:`restore_wcs` does it in memory, :func:`restore_fits` writes a new file atomically
(the source is never modified). The headerlet's cards and tables are copied as they were
archived, so the restored WCS is the archived one to the last digit; stwcs's
``headerlet.restore_from_headerlet`` reads the same extensions.
"""

from __future__ import annotations

import os

from astropy.io import fits

from .headerlet import apply_headerlet, find_headerlets, read_headerlet

__all__ = ["restore_fits", "restore_wcs"]

# Keywords that wfc3gwcs's write-back adds to the primary header.
_WRITTEN = ("WFC3GWCS", "WGARCHIV")


def _archived_name(hdulist: fits.HDUList) -> str:
    """The HDRNAME of the WCS the last wfc3gwcs write-back archived (``WGARCHIV``)."""
    name = str(hdulist[0].header.get("WGARCHIV", "")).strip()
    if not name:
        names = find_headerlets(hdulist)
        raise ValueError("this file has no WGARCHIV keyword (no wfc3gwcs write-back); pass"
                         f" hdrname=, one of the headerlets present: {sorted(names) or 'none'}")
    return name


def restore_wcs(hdulist: fits.HDUList, hdrname: str | None = None) -> fits.HDUList:
    """Return a copy of ``hdulist`` whose primary WCS is the one archived as ``hdrname``.

    Parameters
    ----------
    hdulist : astropy.io.fits.HDUList
        The file (not modified).
    hdrname : str, optional
        ``HDRNAME`` of the headerlet to restore; default the WCS that the last
        ``wfc3gwcs update`` of this file replaced.

    Returns
    -------
    astropy.io.fits.HDUList
        Its primary WCS (linear part, SIP, look-up tables) and the primary header's
        distortion names are the headerlet's; the alternate WCSs archived with it
        (same distortion) are alternates again; the headerlets stay in the file.

    Raises
    ------
    ValueError
        If there is no headerlet ``hdrname`` (the names present are listed).
    """
    name = _archived_name(hdulist) if hdrname is None else hdrname
    names = find_headerlets(hdulist)
    if name not in names:
        raise ValueError(f"no headerlet with HDRNAME = {name!r} in this file; headerlets"
                         f" present: {sorted(names) or 'none'}")
    headerlet = read_headerlet(hdulist[names[name]])
    distname = headerlet[0].header.get("DISTNAME")
    alternates = []
    for index in names.values():
        hl = read_headerlet(hdulist[index])
        if hl[0].header.get("ALTKEYS") and hl[0].header.get("DISTNAME") == distname:
            alternates.append(hl)
    out = apply_headerlet(hdulist, headerlet, alternates)
    for k in _WRITTEN:
        out[0].header.remove(k, ignore_missing=True)
    out[0].header.add_history(f"wfc3gwcs: primary WCS restored from headerlet {name!r}")
    if "NEXTEND" in out[0].header:
        out[0].header["NEXTEND"] = len(out) - 1
    return out


def restore_fits(src: str | os.PathLike, dst: str | os.PathLike, *,
                 hdrname: str | None = None, overwrite: bool = False) -> str:
    """Write a copy of ``src`` whose primary WCS is the one archived as ``hdrname``.

    Parameters
    ----------
    src, dst : str or os.PathLike
        The file written by ``wfc3gwcs update`` (or any file with headerlets; opened
        read-only) and the copy to write (``.gz`` compressed), atomically.
    hdrname : str, optional
        See :func:`restore_wcs`.
    overwrite : bool
        Replace an existing ``dst`` (default False: ``FileExistsError``).

    Returns
    -------
    str
        The ``HDRNAME`` restored.
    """
    from .update import _write_atomic, checked_paths

    src, dst = checked_paths(src, dst, overwrite)
    with fits.open(src, mode="readonly") as hdulist:
        name = _archived_name(hdulist) if hdrname is None else hdrname
        out = restore_wcs(hdulist, name)
        _write_atomic(out, dst, overwrite)
    return name

