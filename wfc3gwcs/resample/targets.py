"""What a resampling source or target is: checks and the facts the fused paths need.

A target must have exactly two world axes, right ascension and declination (what drizzle
and reproject put images on); an ``astropy.wcs.WCS`` with a celestial TAN projection and
no distortion, a :class:`~wfc3gwcs.resample.grid.GridWCS` and a chip WCS of this package
have fused paths (:mod:`wfc3gwcs.resample.pixel_map`). Errors name the value and what is
accepted.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["celestial_tan_wcsprm", "check_celestial", "checked_shape", "is_astropy_wcs",
           "source_shape", "tan_wcsprm_or_none", "world_footprint"]

_RA_DEC = ("pos.eq.ra", "pos.eq.dec")


def is_astropy_wcs(obj: Any) -> bool:
    from astropy.wcs import WCS

    return isinstance(obj, WCS)


def check_celestial(wcs: Any, what: str) -> None:
    """Raise ``ValueError`` unless ``wcs`` (any APE 14 WCS) has two pixel axes and exactly
    two world axes, right ascension and declination, in ICRS where it says its frame."""
    try:
        types = tuple(wcs.world_axis_physical_types)
        npix = int(wcs.pixel_n_dim)
    except (AttributeError, TypeError) as err:
        raise ValueError(f"{what} must be a WCS (astropy.wcs.WCS, gwcs.WCS or another APE 14 "
                         f"WCS); got {type(wcs).__name__}") from err
    if npix != 2 or sorted(map(str, types)) != sorted(_RA_DEC):
        raise ValueError(f"{what} must have two pixel axes and two celestial world axes "
                         f"{_RA_DEC}; it has {npix} pixel axes and world axes {types}")
    if is_astropy_wcs(wcs):
        wcsprm = wcs.wcs
        radesys = (wcsprm.radesys or "ICRS").strip().upper()
        if radesys != "ICRS":
            raise ValueError(f"{what} has RADESYS = {radesys!r}: pixel maps compare ICRS "
                             "world values as they are (as drizzle's calc_pixmap does), so "
                             "the target must be RADESYS = 'ICRS'")


def tan_wcsprm_or_none(wcs: Any):
    """``wcs.wcs`` (set) if ``wcs`` is an ``astropy.wcs.WCS`` with two celestial axes, a
    TAN projection and no distortion (SIP, lookup tables, detector-to-image); else
    None."""
    if not is_astropy_wcs(wcs):
        return None
    if (wcs.sip is not None or wcs.cpdis1 is not None or wcs.cpdis2 is not None
            or wcs.det2im1 is not None or wcs.det2im2 is not None):
        return None
    wcsprm = wcs.wcs
    if wcsprm.naxis != 2:
        return None
    wcsprm.set()
    if wcsprm.lng < 0 or wcsprm.lat < 0:
        return None
    ctype = [c.upper() for c in wcsprm.ctype]
    if not all(c[4:] == "-TAN" for c in ctype):
        return None
    if any(abs(v) != 0 for _, _, v in wcsprm.get_pv()):
        return None  # TAN takes no PV parameters; anything else is not plain TAN
    return wcsprm


def celestial_tan_wcsprm(wcs: Any, what: str):
    """:func:`tan_wcsprm_or_none`, raising ``ValueError`` (naming ``what``) for anything
    else."""
    wcsprm = tan_wcsprm_or_none(wcs)
    if wcsprm is None:
        raise ValueError(f"{what} must be an astropy.wcs.WCS with CTYPE RA---TAN/DEC--TAN and "
                         f"no distortion (SIP, lookup tables); got {_describe(wcs)}")
    check_celestial(wcs, what)
    return wcsprm


def _describe(wcs: Any) -> str:
    if is_astropy_wcs(wcs):
        extra = [name for name in ("sip", "cpdis1", "cpdis2", "det2im1", "det2im2")
                 if getattr(wcs, name) is not None]
        return f"CTYPE {list(wcs.wcs.ctype)}" + (f" with {', '.join(extra)}" if extra else "")
    return type(wcs).__name__


def source_shape(wcs: Any, shape: Sequence[int] | None) -> tuple[int, int]:
    """``(ny, nx)`` of a pixel map of ``wcs`` as drizzle's ``calc_pixmap`` takes it:
    ``shape``, else ``wcs.array_shape``, else the bounding box (``ceil(upper + 0.5)``)."""
    if shape is None:
        shape = getattr(wcs, "array_shape", None)
    if shape is None:
        bbox = getattr(wcs, "bounding_box", None)
        if bbox is not None:
            try:
                intervals = bbox.bounding_box(order="F")
            except AttributeError:
                intervals = tuple(bbox)
            if np.ndim(intervals) == 2 and len(intervals) == 2:
                shape = tuple(math.ceil(lim[1] + 0.5) for lim in intervals[::-1])
    if shape is None:
        raise ValueError(f"the source {type(wcs).__name__} has no array_shape (pixel_shape) "
                         "and no bounding box: pass shape=(ny, nx)")
    return checked_shape(shape)


def checked_shape(shape: Any) -> tuple[int, int]:
    """``shape`` as ``(ny, nx)``, two positive integers, or ``ValueError`` naming it."""
    try:
        ny, nx = (int(n) for n in shape)
    except (TypeError, ValueError):
        raise ValueError(f"shape must be (ny, nx), two positive integers; got {shape!r}"
                         ) from None
    if ny < 1 or nx < 1:
        raise ValueError(f"shape must be (ny, nx), two positive integers; got {shape!r}")
    return ny, nx


def world_footprint(wcss: Sequence[Any], per_side: int = 64
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ra, dec, scales)``: points (deg) along the edges of each WCS's image (pixel
    edges, astropy convention) and each WCS's pixel scale (arcsec, the square root of
    the pixel's area at its centre)."""
    ras, decs, scales = [], [], []
    for i, wcs in enumerate(wcss):
        check_celestial(wcs, f"source {i}")
        ny, nx = source_shape(wcs, None)
        u = np.linspace(0.0, 1.0, per_side)
        xs = np.concatenate([u * nx, np.full(per_side, nx), (1 - u) * nx, np.zeros(per_side)])
        ys = np.concatenate([np.zeros(per_side), u * ny, np.full(per_side, ny), (1 - u) * ny])
        # the outer edges of the edge pixels (just inside, so that a bounding box keeps them)
        xs = np.clip(xs - 0.5, -0.5 + 1e-6, nx - 0.5 - 1e-6)
        ys = np.clip(ys - 0.5, -0.5 + 1e-6, ny - 0.5 - 1e-6)
        ra, dec = (np.asarray(v, dtype=float) for v in _world(wcs, xs, ys))
        if not (np.all(np.isfinite(ra)) and np.all(np.isfinite(dec))):
            raise ValueError(f"source {i}: its image edges have no sky position (NaN)")
        ras.append(ra)
        decs.append(dec)
        cx, cy = (nx - 1) / 2.0, (ny - 1) / 2.0
        a, d = (np.asarray(v, dtype=float)
                for v in _world(wcs, np.array([cx, cx + 1.0, cx]), np.array([cy, cy, cy + 1.0])))
        cosd = math.cos(math.radians(d[0]))
        da = (a[1:] - a[0] + 180.0) % 360.0 - 180.0  # across ra = 0 too
        j = np.array([da * cosd, d[1:] - d[0]])
        scales.append(math.sqrt(abs(np.linalg.det(j))) * 3600.0)
    return np.concatenate(ras), np.concatenate(decs), np.array(scales)


def _world(wcs: Any, x: np.ndarray, y: np.ndarray):
    out = wcs.pixel_to_world_values(x, y)
    if is_astropy_wcs(wcs) and wcs.wcs.lng == 1:
        out = out[::-1]
    return out
