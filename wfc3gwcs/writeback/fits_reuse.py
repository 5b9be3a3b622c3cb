"""The FITS approximation of a solution's chip, fitted once and moved to every pointing.

The TAN-SIP + look-up-table approximation of :mod:`wfc3gwcs.writeback.lookup` describes the
distortion in pixel space, before ``CD``: for one solution, chip and image geometry it does
not depend on where the exposure points. It is fitted once, for a fixed canonical pointing,
and cached by the solution's content (:meth:`~wfc3gwcs.Solution.digest`, so an edited or
another solution never gets a stale one); for each exposure only ``CRVAL`` and ``CD``
change:

* ``CRVAL`` is the exposure's sky position of the meta point at which the canonical fit put
  it (the smooth chain at ``CRPIX``);
* ``CD = J J0^-1 CD0``, with ``J`` (``J0``) the Jacobian there of the map from the meta
  frame to the FITS intermediate world coordinates about ``CRVAL`` for the exposure (the
  canonical pointing).

A rotation of the pointing moves the whole chain rigidly over the sphere, which this
reproduces exactly; a change of scale (VAFACTOR, the fitted scale) changes the tangent
projection's second-order term by the same relative amount (~1e-4 of ~1e-4 px). Each moved
approximation is checked against the exposure's own WCS on a coarse grid: if it differs
from the canonical fit's error there by more than :data:`TRANSFER_TOLERANCE` the chip is
fitted afresh, so a reused approximation is never worse than a fitted one by more than that.
Fitted once, the write-back costs little more than its I/O. The fits are kept on disk too
(``WFC3GWCS_CACHE_DIR``, default ``~/.cache/wfc3gwcs``; keyed by the package version and
the solution's content), so every worker process and the next run read them instead of
fitting again; a read-only or missing cache folder only costs the fit.

Pixel conventions: ``CRPIX`` is FITS (1-based); grids are image pixels, astropy (0-based).
"""

from __future__ import annotations

import copy
import hashlib
import logging
import os
import threading
import warnings
from collections import OrderedDict
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from astropy.io import fits
from astropy.modeling.models import RotateCelestial2Native, Sky2Pix_TAN
from astropy.wcs import WCS as FitsWCS
from astropy.wcs import FITSFixedWarning
from gwcs import WCS

from ..pointing.pointing import Pointing
from ..solution import Solution
from ..wcs.pipeline import build_wcs
from .lookup import ChipFitsWCS, cd_form, wcs_record, wcs_to_fits

__all__ = ["CANONICAL_POINTING", "TRANSFER_TOLERANCE", "clear_cache", "reused_fits_wcs"]

log = logging.getLogger(__name__)

#: Where the approximation of each (solution, chip) is fitted.
CANONICAL_POINTING = Pointing(ra=180.0, dec=0.0, orientation=0.0)

#: Largest change (pixels) of the error on the check grid that a moved approximation may
#: show against the canonical fit before the chip is fitted afresh.
TRANSFER_TOLERANCE: float = 1e-6

#: Approximations kept (each holds ~9 MB of tables).
CACHE_SIZE: int = 24

# meta pixels, the Jacobians' step: the maps pass through the sky in degrees (an RA's ulp is
# ~3e-14 deg), so a short step would be rounding noise; a fourth-order stencil keeps a long
# one exact for these smooth maps
_STEP = 64.0
_CHECK_STEP = 61.3  # pixels, the coarse grid on which each moved approximation is checked


@dataclass(frozen=True)
class _Canonical:
    fits: ChipFitsWCS
    meta_at_crval: tuple[float, float]  # meta (paper) position of CRVAL
    jacobian: np.ndarray  # meta -> intermediate world coordinates (deg / meta px)
    check: tuple[np.ndarray, np.ndarray, np.ndarray]  # x, y, error (px) of the canonical


_cache: OrderedDict[tuple, _Canonical] = OrderedDict()
_lock = threading.Lock()


def clear_cache() -> None:
    """Forget every approximation kept in this process (not those on disk)."""
    with _lock:
        _cache.clear()


def _meta_to_iwc(wcs: WCS, crval: tuple[float, float]):
    """The map meta (X, Y) -> intermediate world coordinates (deg) about ``crval``."""
    to_sky = wcs.get_transform("meta", "world")
    to_iwc = RotateCelestial2Native(crval[0], crval[1], 180.0) | Sky2Pix_TAN()
    return lambda X, Y: to_iwc(*to_sky(X, Y))


def _jacobian(f, X: float, Y: float) -> np.ndarray:
    """Jacobian of ``f`` at ``(X, Y)``: the five-point stencil (error O(h^4))."""
    h = _STEP
    d = np.array([2 * h, h, -h, -2 * h])
    zero = np.zeros(4)
    u, v = (np.asarray(c, dtype=float) for c in f(np.concatenate([X + d, X + zero]),
                                                  np.concatenate([Y + zero, Y + d])))
    weights = np.array([-1.0, 8.0, -8.0, 1.0]) / (12 * h)
    return np.array([[weights @ u[:4], weights @ u[4:]], [weights @ v[:4], weights @ v[4:]]])


def _check_grid(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    ny, nx = shape
    x, y = np.meshgrid(np.append(np.arange(0.0, nx, _CHECK_STEP), nx - 1.0),
                       np.append(np.arange(0.0, ny, _CHECK_STEP), ny - 1.0))
    return x.ravel(), y.ravel()


def _error_px(wcs: WCS, fits_wcs, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Errors (px, x and y stacked) of ``fits_wcs`` against ``wcs``, in the chip's frame.

    Both sky positions are projected about ``CRVAL`` and the difference taken back to
    pixels through ``CD``: the same error field gives the same numbers at any pointing.
    """
    crval = tuple(float(c) for c in fits_wcs.wcs.crval)
    to_iwc = RotateCelestial2Native(crval[0], crval[1], 180.0) | Sky2Pix_TAN()
    u, v = to_iwc(*wcs(x, y, with_bounding_box=False))
    u_f, v_f = to_iwc(*fits_wcs.all_pix2world(x, y, 0))
    d = np.linalg.solve(fits_wcs.wcs.cd, np.vstack([u_f - u, v_f - v]))
    return d.ravel()


def _key(solution: Solution, info: dict, kwargs: dict) -> tuple:
    return (solution.digest(), tuple(info["shape"]), tuple(info["ltv"]),
            tuple(sorted(kwargs.items())))


def _cache_dir() -> Path | None:
    """Where fitted approximations are kept between processes (None: nowhere).

    ``WFC3GWCS_CACHE_DIR`` if set (``""``, ``0`` or ``off``: no disk cache), else
    ``$XDG_CACHE_HOME/wfc3gwcs`` or ``~/.cache/wfc3gwcs``.
    """
    value = os.environ.get("WFC3GWCS_CACHE_DIR")
    if value is not None:
        return None if value.strip().lower() in ("", "0", "off", "no") else Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                             ".cache")
    return Path(base) / "wfc3gwcs"


def _cache_file(key: tuple) -> Path | None:
    directory = _cache_dir()
    if directory is None:
        return None
    from .._version import __version__

    digest = hashlib.sha256(repr((__version__, key)).encode()).hexdigest()[:32]
    return directory / f"fits-approximation-{digest}.fits"


_FIGURES = (("WGRMS", "rms_px"), ("WGMAX", "max_px"), ("WGMAXALL", "max_all_px"),
            ("WGRMSALL", "rms_all_px"), ("WGN", "n"), ("WGSTEP", "check_step"),
            ("WGSIPDEG", "sip_degree"), ("WGTABLES", "tables"))


def _to_hdulist(fitted: ChipFitsWCS) -> fits.HDUList:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FITSFixedWarning)
        hdulist = fitted.wcs.to_fits(relax=True)
    for key, name in _FIGURES:
        hdulist[0].header[key] = getattr(fitted, name)
    for note in fitted.notes:
        hdulist[0].header.add_history(note)
    return hdulist


def _from_hdulist(hdulist: fits.HDUList, shape: tuple[int, int]) -> ChipFitsWCS:
    header = cd_form(hdulist[0].header)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FITSFixedWarning)
        w = FitsWCS(header, hdulist)
    w.pixel_shape = (shape[1], shape[0])
    kinds = {"rms_px": float, "max_px": float, "max_all_px": float, "rms_all_px": float,
             "n": int, "check_step": float, "sip_degree": int, "tables": bool}
    values = {name: kinds[name](header[key]) for key, name in _FIGURES}
    notes = [str(h) for h in header.get("HISTORY", [])]
    return ChipFitsWCS(wcs=w, notes=notes, **values)


def _fitted(solution: Solution, info: dict, kwargs: dict, key: tuple, wcs0: WCS
            ) -> ChipFitsWCS:
    """The canonical fit, from the disk cache or fitted (then kept there); always as read
    back from its FITS form, so that a fit and a cached one give the same file."""
    shape = tuple(info["shape"])
    path = _cache_file(key)
    if path is not None and path.is_file():
        try:
            with fits.open(path, lazy_load_hdus=False) as hdulist:
                return _from_hdulist(hdulist, shape)
        except Exception as exc:  # a damaged cache file is fitted again
            log.info("cache file %s unreadable (%s); fitting again", path, exc)
    hdulist = _to_hdulist(wcs_to_fits(wcs0, solution=solution, **kwargs))
    if path is not None:
        from .._atomic import atomic_write

        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write(path, hdulist.writeto, overwrite=True)
        except OSError as exc:  # a read-only home: keep it in this process only
            log.info("cannot keep the fitted approximation in %s (%s)", path.parent, exc)
    return _from_hdulist(fits.HDUList.fromstring(_bytes(hdulist)), shape)


def _bytes(hdulist: fits.HDUList) -> bytes:
    import io

    buffer = io.BytesIO()
    hdulist.writeto(buffer)
    return buffer.getvalue()


def _canonical(solution: Solution, info: dict, kwargs: dict) -> _Canonical:
    key = _key(solution, info, kwargs)
    with _lock:
        if key in _cache:
            _cache.move_to_end(key)
            return _cache[key]
    filter, chip = info["filter"], int(info["chip"])
    shape, ltv = tuple(info["shape"]), tuple(info["ltv"])
    wcs0 = build_wcs(filter, chip, CANONICAL_POINTING, shape=shape, ltv=ltv,
                     solution=solution)
    fitted = _fitted(solution, info, kwargs, key, wcs0)
    w = fitted.wcs.wcs
    crval = (float(w.crval[0]), float(w.crval[1]))
    # the meta position of CRVAL: the canonical chain's inverse from the sky
    X, Y = wcs0.get_transform("meta", "world").inverse(*crval)
    jac = _jacobian(_meta_to_iwc(wcs0, crval), float(X), float(Y))
    x, y = _check_grid(shape)
    entry = _Canonical(fitted, (float(X), float(Y)), jac,
                       (x, y, _error_px(wcs0, fitted.wcs, x, y)))
    with _lock:
        _cache[key] = entry
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return entry


def reused_fits_wcs(wcs: WCS, *, solution: Solution | None = None, **kwargs
                    ) -> ChipFitsWCS:
    """Return the FITS WCS of a pipeline WCS from its solution's cached approximation.

    The same result as :func:`wfc3gwcs.writeback.lookup.wcs_to_fits` (to
    :data:`TRANSFER_TOLERANCE` pixels on a check grid, else it is that function's result),
    at the cost of one fit per solution, chip and image geometry in a process. The error
    figures are the canonical fit's. Parameters as :func:`~wfc3gwcs.writeback.lookup.wcs_to_fits`.
    """
    info, sol = wcs_record(wcs, solution)
    filter, chip = info["filter"], int(info["chip"])
    canonical = _canonical(sol, info, kwargs)
    to_sky = wcs.get_transform("meta", "world")
    ra, dec = to_sky(*canonical.meta_at_crval)
    crval = (float(ra), float(dec))
    jac = _jacobian(_meta_to_iwc(wcs, crval), *canonical.meta_at_crval)
    moved = copy.deepcopy(canonical.fits.wcs)
    moved.wcs.crval = crval
    moved.wcs.cd = jac @ np.linalg.solve(canonical.jacobian, canonical.fits.wcs.wcs.cd)
    moved.wcs.set()
    x, y, err0 = canonical.check
    change = np.abs(_error_px(wcs, moved, x, y) - err0)
    if not np.all(np.isfinite(change)) or change.max() > TRANSFER_TOLERANCE:
        log.info("%s chip %d: the cached FITS approximation moved to this pointing differs"
                 " by %.2g px on the check grid; fitting it afresh", filter, chip,
                 float(np.nanmax(change)) if np.isfinite(change).any() else float("nan"))
        return wcs_to_fits(wcs, solution=solution, **kwargs)
    return replace(canonical.fits, wcs=moved,
                   notes=[*canonical.fits.notes, "reused: fitted once for this solution"
                          " and chip, moved to this pointing by CRVAL and CD"])
