"""The image geometry a header gives (shape and subarray offset), checked against the chip."""

from __future__ import annotations

from ..conventions import CHIP_SHAPE_XY

__all__ = ["check_image_geometry"]


def check_image_geometry(shape: tuple[int, int], ltv: tuple[float, float]
                         ) -> tuple[tuple[int, int], tuple[float, float]]:
    """Validate an image ``shape`` and offset ``ltv`` against the 4096 x 2051 chip.

    Parameters
    ----------
    shape : (int, int)
        Image shape in numpy order ``(ny, nx)``, unbinned pixels.
    ltv : (float, float)
        ``(LTV1, LTV2)``: image pixel = full-chip pixel + LTV (the FITS/IRAF LTV keywords
        with LTM = 1). Being a difference of positions, it is the same in every origin
        convention: ``x_image_0based = x_fullchip_0based + LTV1``.

    Returns
    -------
    (shape, ltv) as ints and floats.
    """
    ny, nx = (int(n) for n in shape)
    ltv1, ltv2 = (float(v) for v in ltv)
    if nx < 1 or ny < 1:
        raise ValueError(f"image shape must be positive, got (ny, nx) = {(ny, nx)}")
    x0, y0 = -ltv1, -ltv2  # full-chip 0-based position of the image's first pixel
    if x0 < 0 or y0 < 0 or x0 + nx > CHIP_SHAPE_XY[0] or y0 + ny > CHIP_SHAPE_XY[1]:
        raise ValueError(
            f"image of (ny, nx) = {(ny, nx)} with (LTV1, LTV2) = {(ltv1, ltv2)} covers"
            f" full-chip columns {x0:g}..{x0 + nx - 1:g} and rows {y0:g}..{y0 + ny - 1:g}"
            f" (0-based); it must lie within the {CHIP_SHAPE_XY[0]} x {CHIP_SHAPE_XY[1]} chip"
        )
    return (ny, nx), (ltv1, ltv2)
