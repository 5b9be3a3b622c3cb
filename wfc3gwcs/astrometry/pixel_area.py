"""Pixel area maps from the analytic Jacobian of the distortion solution.

The area on the sky of a detector pixel is ``|det J|`` of the map detector -> tangent plane.
For the pipeline of :func:`wfc3gwcs.build_wcs` that Jacobian factorises exactly::

    J = s^2 r^2 * SCALE^-2 * det(L) * det(I + J_poly(u)) * det(I + J_table(x))

* ``I + J_table``: the look-up-table step ``u = x + T(x)`` (Sect. 3): the derivative of
  the bilinear table inside the lithographic zone of each pixel;
* ``I + J_poly``: the polynomial step ``x_c = u + P(u)`` at the table-corrected position
  (Sect. 2, the released routine's order);
* ``L``: chip[2] -> chip[1] linear terms (identity for chip[1]);
* ``SCALE``: the filter's scale into the meta frame (``X = 2048 + (x_c1 + DX - 2048)/SCALE``);
* ``s = 39.773 mas x VAFACTOR`` and ``r`` the pointing's scale ratio (the conformal
  meta -> tangent step; its rotation and parity do not change areas).

The tangent-plane area equals the solid angle to better than 1e-6: the gnomonic
projection scales areas by ``cos^3(theta)`` at a distance ``theta`` from the tangent point,
``1 - 5e-7`` at the corners of the field (~120 arcsec away), far below the 7 % the map
shows.

Two normalisations are offered (``units``):

* ``"arcsec2"``: the area in square arcsec;
* ``"relative"``: the STScI convention for the WFC3 pixel area maps, unity at the reference
  pixel near the centre of the two-chip mosaic, FITS (x, y) = (2072, 2046) on UVIS2 =
  chip[1] (astropy (2071, 2045)), the same reference for both chips. Multiplying an
  ``_flt`` image by this map gives point-source counts that match a drizzled image.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from astropy.io import fits

from ..conventions import CHIP_SHAPE_XY, PLATE_SCALE_MAS
from ..solution import Solution, normalize_chip, normalize_filter

__all__ = [
    "PAM_REFERENCE_PIXEL",
    "distortion_jacobian",
    "pixel_area",
    "pixel_area_map",
]

#: Reference pixel of the STScI WFC3/UVIS pixel area maps: chip 1 (UVIS2), astropy (x, y)
#: (FITS (2072, 2046)); ``units="relative"`` maps are 1 there.
PAM_REFERENCE_PIXEL: tuple[int, tuple[float, float]] = (1, (2071.0, 2045.0))

Units = Literal["arcsec2", "relative"]


def distortion_jacobian(filter: str, chip: int, x, y, *, solution: Solution | None = None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return the analytic Jacobian of detector pixels -> meta frame at ``(x, y)``.

    Parameters
    ----------
    filter : str
        One of :data:`wfc3gwcs.FILTERS`.
    chip : int
        1 (chip[1] = UVIS2, CCDCHIP=2) or 2 (chip[2] = UVIS1, CCDCHIP=1).
    x, y : array_like
        Full-chip detector pixels, **astropy convention** (centre of the first pixel at 0),
        inside the chip.
    solution : Solution, optional
        Numbers to use instead of the bundled ones (e.g. with fitted look-up tables).

    Returns
    -------
    (dX_dx, dX_dy, dY_dx, dY_dy) : numpy.ndarray
        Derivatives of the meta position ``(X, Y)`` (paper convention; a convention shift
        does not change derivatives) with respect to ``(x, y)``, dimensionless (meta pixels
        per detector pixel), shaped like the broadcast of ``x`` and ``y``. The look-up table
        contributes the derivative of its bilinear form inside the zone of each point (the
        table is discontinuous across lithographic lines; on a line the zone that owns it is
        used, as in its evaluation). Computed by the same compiled kernel as the forward
        model (:mod:`wfc3gwcs.fast.kernels`).
    """
    from ..distortion import distortion_model

    # (refuses a solution of another filter or chip, naming both)
    chain = distortion_model(filter, chip, solution=solution, bounds_error=False)
    jac, bad = chain.jacobian(x, y)
    if bad:
        raise ValueError(f"{bad} point(s) outside the chip or non-finite; (x, y) must be"
                         " full-chip astropy pixels, -0.5 <= x <= 4095.5, -0.5 <= y <= 2050.5")
    return jac


def pixel_area(filter: str, chip: int, x, y, *, solution: Solution | None = None,
               units: Units = "arcsec2", vafactor: float = 1.0, scale_ratio: float = 1.0
               ) -> np.ndarray:
    """Return the sky area of the pixels at ``(x, y)`` (full-chip astropy pixels).

    See :func:`pixel_area_map` for ``units``, ``vafactor`` and ``scale_ratio``.
    """
    if units not in ("arcsec2", "relative"):
        raise ValueError(f"units must be 'arcsec2' or 'relative', got {units!r}")
    j11, j12, j21, j22 = distortion_jacobian(filter, chip, x, y, solution=solution)
    meta_area = np.abs(j11 * j22 - j12 * j21)
    if units == "relative":
        ref_chip, (rx, ry) = PAM_REFERENCE_PIXEL
        ref_solution = solution if (solution is not None and solution.chip == ref_chip) \
            else None
        r11, r12, r21, r22 = distortion_jacobian(filter, ref_chip, rx, ry,
                                                 solution=ref_solution)
        return meta_area / float(abs(r11 * r22 - r12 * r21))
    scale = PLATE_SCALE_MAS * 1e-3 * float(vafactor) * float(scale_ratio)
    return meta_area * scale**2


def pixel_area_map(filter: str, chip: int, *, solution: Solution | None = None,
                   units: Units = "relative", step: int = 1, vafactor: float = 1.0,
                   scale_ratio: float = 1.0, path: str | None = None,
                   overwrite: bool = False) -> np.ndarray:
    """Return (and optionally write) the pixel area map of one full chip.

    Parameters
    ----------
    filter : str
        One of :data:`wfc3gwcs.FILTERS`.
    chip : int
        1 (chip[1] = UVIS2 = SCI,1 of an ``_flt``) or 2 (chip[2] = UVIS1 = SCI,2).
    solution : Solution, optional
        Numbers to use instead of the bundled ones (e.g. with fitted look-up tables). For
        ``units="relative"`` the reference area is taken from ``solution`` if it is a
        chip-1 solution, else from the bundled chip-1 solution of ``filter``.
    units : {"relative", "arcsec2"}
        ``"relative"`` (default): normalised like the STScI WFC3 pixel area maps, 1 at the
        pixel FITS (2072, 2046) of UVIS2 = chip[1] (astropy (2071, 2045)) for both chips, so
        the two chips' maps are on one scale; ``"arcsec2"``: area in square arcsec with the
        plate scale 39.773 mas x ``vafactor`` x ``scale_ratio``.
    step : int
        Sample every ``step``-th pixel (1 = every pixel: a 2051 x 4096 map).
    vafactor, scale_ratio : float
        Velocity-aberration factor and pointing scale ratio (only for ``"arcsec2"``; see
        :class:`~wfc3gwcs.Pointing`).
    path : str, optional
        If given, also write the map to this FITS file (primary HDU, keywords FILTER,
        CHIP, CCDCHIP, BUNIT, PAMNORM, PAMREFX/PAMREFY (FITS convention), STEP).
    overwrite : bool
        Overwrite ``path`` if it exists.

    Returns
    -------
    numpy.ndarray
        Shape ``(ceil(2051/step), ceil(4096/step))``; element ``[j, i]`` is the pixel at
        full-chip astropy ``(x, y) = (i * step, j * step)`` (centre of the first pixel at
        0). For a subarray image of shape ``(ny, nx)`` with offsets ``LTV1, LTV2`` (image
        pixel = full-chip pixel + LTV), its map is
        ``full[-LTV2:-LTV2 + ny, -LTV1:-LTV1 + nx]`` of the ``step=1`` map.
    """
    if int(step) < 1:
        raise ValueError(f"step must be a positive integer, got {step!r}")
    step = int(step)
    filter, chip = normalize_filter(filter), normalize_chip(chip)
    xs = np.arange(0, CHIP_SHAPE_XY[0], step, dtype=float)
    ys = np.arange(0, CHIP_SHAPE_XY[1], step, dtype=float)
    out = np.empty((ys.size, xs.size))
    rows = max(1, 2**20 // xs.size)  # about a million pixels per chunk
    for j0 in range(0, ys.size, rows):
        yy, xx = np.meshgrid(ys[j0:j0 + rows], xs, indexing="ij")
        out[j0:j0 + rows] = pixel_area(filter, chip, xx, yy, solution=solution, units=units,
                                       vafactor=vafactor, scale_ratio=scale_ratio)
    if path is not None:
        hdu = fits.PrimaryHDU(out.astype(np.float32))
        h = hdu.header
        h["FILTER"] = (filter, "filter of the distortion solution")
        h["CHIP"] = (chip, "Bellini et al. (2011) chip[n]")
        h["CCDCHIP"] = (2 if chip == 1 else 1, "FITS CCDCHIP (chip[1] = UVIS2)")
        h["BUNIT"] = ("arcsec**2" if units == "arcsec2" else "",
                      "pixel area" if units == "arcsec2" else "relative pixel area")
        h["PAMNORM"] = (units, "arcsec2 or relative (1 at PAMREFX,PAMREFY)")
        _, (rx, ry) = PAM_REFERENCE_PIXEL
        h["PAMREFX"] = (rx + 1, "relative: ref. pixel x (FITS), UVIS2")
        h["PAMREFY"] = (ry + 1, "relative: ref. pixel y (FITS), UVIS2")
        h["STEP"] = (step, "map samples every STEP-th detector pixel")
        h["ORIGIN"] = "wfc3gwcs"
        h["REFERENC"] = ("2011PASP..123..622B", "Bellini, Anderson & Bedin (2011)")
        hdu.writeto(path, overwrite=overwrite)
    return out
