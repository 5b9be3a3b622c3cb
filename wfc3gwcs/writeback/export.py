"""FITS SIP export of a pipeline WCS with its error measured honestly on a dense grid."""

from __future__ import annotations

import numpy as np
from astropy.coordinates import SkyCoord
from astropy.io import fits
from astropy.wcs import WCS as FitsWCS
from gwcs import WCS

__all__ = ["meta_scale", "sip_error", "to_fits_sip"]


def meta_scale(wcs: WCS) -> float:
    """Return the scale of ``wcs``'s meta -> tangent step, arcsec per meta pixel.

    Read from the transform itself (one meta pixel along +Y at the origin of the meta
    frame), so it works for a WCS read back from ASDF too.
    """
    step = wcs.get_transform("meta", "tangent")
    xi0, eta0 = step(0.0, 0.0)
    xi1, eta1 = step(0.0, 1.0)
    return float(np.hypot(xi1 - xi0, eta1 - eta0))


def sip_error(wcs: WCS, header: fits.Header, *, step: int = 8) -> tuple[float, float]:
    """Return ``(max_px, rms_px)``: the SIP header against ``wcs`` on a dense pixel grid.

    The grid covers the bounding box every ``step`` pixels (image pixels, astropy
    convention, both edges' pixel centres included); the error of a pixel is the angular
    separation of the two sky positions divided by the WCS's scale at that pixel.
    """
    (x_lo, x_hi), (y_lo, y_hi) = wcs.bounding_box.bounding_box()
    xs = np.unique(np.append(np.arange(x_lo + 0.5, x_hi, step), x_hi - 0.5))
    ys = np.unique(np.append(np.arange(y_lo + 0.5, y_hi, step), y_hi - 0.5))
    x, y = np.meshgrid(xs, ys)
    ra, dec = wcs(x, y)
    ra_s, dec_s = FitsWCS(header).all_pix2world(x, y, 0)
    arcsec_per_px = meta_scale(wcs)
    sep = SkyCoord(ra, dec, unit="deg").separation(SkyCoord(ra_s, dec_s, unit="deg"))
    px = sep.to_value("arcsec") / arcsec_per_px
    return float(px.max()), float(np.sqrt(np.mean(px**2)))


def to_fits_sip(wcs: WCS, *, max_pix_error: float = 0.01, step: int = 8,
                **kwargs) -> tuple[fits.Header, float]:
    """Return a FITS TAN-SIP header approximating ``wcs`` and its measured max error.

    Calls ``gwcs.WCS.to_fits_sip`` (lowest SIP degree meeting ``max_pix_error`` on gwcs's
    own fit grid), then measures the error on a grid every ``step`` pixels with
    :func:`sip_error` and records it as ``SIPDNERR`` (max, pixels) and ``SIPDNRMS`` in the
    header. Pixel keywords (CRPIX) follow FITS (1-based); the error is in image pixels.
    """
    header = wcs.to_fits_sip(max_pix_error=max_pix_error, **kwargs)
    max_px, rms_px = sip_error(wcs, header, step=step)
    header["SIPDNERR"] = (max_px, f"[pix] max SIP error on a {step}-px grid")
    header["SIPDNRMS"] = (rms_px, f"[pix] rms SIP error on a {step}-px grid")
    return header, max_px
