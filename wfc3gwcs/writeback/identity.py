"""What a written-back file says about its WCS: the keywords HST tools read to name it.

stwcs and drizzlepac name a distortion model from the primary header: ``IDCTAB`` (the
polynomial), ``NPOLFILE`` (the look-up tables, ``WCSDVARR``), ``D2IMFILE`` (the
detector-to-image table, ``D2IMARR``), and from those ``SIPNAME`` and ``DISTNAME``; a
headerlet made from the file is named after them. After ``wfc3gwcs update`` they name this
solution, ``<tag>_idc.fits``, ``<tag>_npl.fits``, ``<tag>_d2i.fits`` with ``<tag>`` e.g.
``bellini2011_F606W`` (see :func:`solution_tag`): files that do not exist, so that
``stwcs.updatewcs`` stops with "IDCTAB file ... not found" instead of replacing the WCS with
the pipeline's or deleting its tables (which it does when ``NPOLFILE = 'N/A'``).

:func:`hst_terms` keeps the IDCTAB terms HST tools read from a SCI header consistent with
the new WCS: ``IDCSCALE`` is the solution's meta-frame scale, and the linear terms
``OCX1j``/``OCY1j`` are carried through the rotation that related them to the old ``CD``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

import numpy as np
from astropy.io import fits

from ..conventions import PLATE_SCALE_MAS
from ..solution import Solution, bundled_solution
from .headerlet import distortion_name

__all__ = ["hst_terms", "identity_keywords", "solution_tag"]


def solution_tag(filter: str, solutions: Mapping[int, Solution | None]) -> str:
    """Return the name of the solution of ``filter`` used for ``solutions`` (by chip).

    ``bellini2011_<FILTER>`` for the bundled released solution (``None`` stands for it),
    ``b2011paper_<FILTER>`` for the paper as printed, else ``wg<digest>_<FILTER>`` with
    the first 9 hex digits of the chips' combined :meth:`~wfc3gwcs.Solution.digest`, so
    that another solution never shares a name. At most 18 characters, so that a
    ``DISTNAME`` (three of them and a 9-character root name) fits one FITS string.
    """
    chips = sorted(solutions)
    given = [solutions[c] or bundled_solution(filter, c) for c in chips]
    sources: tuple[tuple[Literal["released", "paper"], str], ...] = (
        ("released", "bellini2011"), ("paper", "b2011paper"))
    for source, name in sources:
        if all(s == bundled_solution(filter, c, source=source)
               for s, c in zip(given, chips, strict=True)):
            return f"{name}_{filter}"
    import hashlib

    digest = hashlib.sha256("".join(s.digest() for s in given).encode()).hexdigest()
    return f"wg{digest[:9]}_{filter}"


def identity_keywords(tag: str, rootname: str, *, tables: bool, d2im: bool
                      ) -> dict[str, tuple[str, str]]:
    """Return the primary-header names of the written distortion model.

    ``tables``/``d2im``: whether ``WCSDVARR``/``D2IMARR`` tables were written (``N/A``
    otherwise, as the pipeline writes for a model without them).
    """
    npol = f"{tag}_npl.fits" if tables else "N/A"
    d2im_file = f"{tag}_d2i.fits" if d2im else "N/A"
    sipname = f"{rootname}_{tag}" if rootname else tag
    distname = distortion_name(sipname, tag if tables else "NOMODEL",
                               tag if d2im else "NOMODEL")
    return {
        "IDCTAB": (f"{tag}_idc.fits", "wfc3gwcs polynomial, no such file"),
        "NPOLFILE": (npol, "wfc3gwcs tables in WCSDVARR, no file"),
        "D2IMFILE": (d2im_file, "wfc3gwcs table in D2IMARR, no file"),
        "SIPNAME": (sipname, ""),
        "DISTNAME": (distname, ""),
    }


def hst_terms(old: fits.Header, old_cd: np.ndarray, new_cd: np.ndarray
              ) -> dict[str, tuple[float, str]]:
    """Return ``IDCSCALE`` and ``OCX10..OCY11`` for a SCI header whose CD becomes ``new_cd``.

    The pipeline relates its CD to the IDCTAB's linear terms by a rotation (with parity)
    ``R``: ``CD = R OC / 3600``. The new terms keep the old header's ``R``:
    ``OC_new = OC_old CD_old^-1 CD_new``. Terms the old header lacks are not written.
    """
    out: dict[str, tuple[float, str]] = {
        "IDCSCALE": (PLATE_SCALE_MAS / 1000.0, "[arcsec] meta-frame scale of this solution")}
    names = ("OCX11", "OCX10", "OCY11", "OCY10")
    if all(k in old for k in names):
        oc = np.array([[old["OCX11"], old["OCX10"]], [old["OCY11"], old["OCY10"]]], float)
        new = oc @ np.linalg.solve(np.asarray(old_cd, float), np.asarray(new_cd, float))
        for name, value in zip(names, new.ravel(), strict=True):
            out[name] = (float(value), "[arcsec] linear term of this WCS, IDC frame")
    return out
