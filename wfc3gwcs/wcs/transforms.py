"""Builders of the three steps of the pipeline, each with an analytic or exact inverse.

* :func:`detector_to_meta`: image pixels (astropy, 0-based) -> subarray offset (LTV) ->
  the Bellini et al. (2011) distortion chain -> meta (paper convention). Its inverse is the
  chain's exact (Newton) inverse followed by the inverse offset and an image mask that
  gives NaN in *both* coordinates outside the image.
* :func:`meta_to_tangent`: offsets from the reference point x 39.773 mas x VAFACTOR, then
  the conformal (rotation, parity, scale ratio) matrix; the place where an alignment
  correction would act. Analytic inverse.
* :func:`tangent_to_world`: arcsec -> deg, gnomonic (TAN) projection, rotation to the
  tangent point. Analytic inverse.

All are standard astropy models except the distortion chain of :mod:`wfc3gwcs.distortion`.
"""

from __future__ import annotations

import numpy as np
from astropy.modeling import Model
from astropy.modeling.models import (
    AffineTransformation2D,
    Mapping,
    Pix2Sky_TAN,
    RotateNative2Celestial,
    Scale,
    Shift,
    Tabular2D,
)

from ..conventions import CHIP_SHAPE_XY
from ..distortion import distortion_model
from ..solution import Solution
from .pointing import Pointing

__all__ = [
    "check_image_geometry",
    "detector_to_meta",
    "image_bounding_box",
    "image_mask",
    "meta_to_tangent",
    "tangent_to_world",
]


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


def image_bounding_box(shape: tuple[int, int]) -> tuple[tuple[float, float], ...]:
    """Return ``((x_lo, x_hi), (y_lo, y_hi))``: pixel edges of an image of ``shape`` (ny, nx).

    In image pixels, astropy convention: ``(-0.5, nx - 0.5)`` and ``(-0.5, ny - 0.5)``.
    """
    ny, nx = shape
    return ((-0.5, nx - 0.5), (-0.5, ny - 0.5))


def image_mask(shape: tuple[int, int]) -> Model:
    """Return a model ``(x, y) -> (x, y)`` that gives NaN in both outputs outside the image.

    Inside the bounding box (edges included) of an image of ``shape`` ``(ny, nx)``, in image
    pixels (astropy convention), it is the identity; outside, or where either input is
    NaN, both outputs are NaN. Built from standard models: a 2 x 2 zero ``Tabular2D``
    (NaN outside its grid) added to each coordinate.
    """
    (x_lo, x_hi), (y_lo, y_hi) = image_bounding_box(shape)
    zero = Tabular2D(points=(np.array([x_lo, x_hi]), np.array([y_lo, y_hi])),
                     lookup_table=np.zeros((2, 2)), method="linear", bounds_error=False,
                     fill_value=np.nan, name="outside_image_nan")
    model = Mapping((0, 1, 0, 1)) | (Mapping((0,), n_inputs=2) + zero) & (
        Mapping((1,), n_inputs=2) + zero)
    model.name = "image_mask"
    return model


def detector_to_meta(filter: str, chip: int, *, shape: tuple[int, int] | None = None,
                     ltv: tuple[float, float] = (0.0, 0.0),
                     solution: Solution | None = None) -> Model:
    """Return image pixels -> meta frame, with an exact inverse.

    Parameters
    ----------
    filter : str
        A filter of :data:`wfc3gwcs.FILTERS`.
    chip : int
        1 (chip[1] = UVIS2, CCDCHIP=2) or 2 (chip[2] = UVIS1, CCDCHIP=1).
    shape : (int, int), optional
        Image shape ``(ny, nx)``; default the full chip ``(2051, 4096)``.
    ltv : (float, float)
        ``(LTV1, LTV2)`` of the image: full-chip pixel = image pixel - LTV.
    solution : Solution, optional
        Numbers to use instead of the bundled solution.

    Returns
    -------
    astropy.modeling.Model
        Input ``(x, y)``: image pixels, astropy convention (0-based). Output ``(X, Y)``:
        meta frame, paper convention. Off the chip the output is NaN; the inverse gives
        NaN in both coordinates for meta points whose preimage is off the image.
    """
    if shape is None:
        shape = (CHIP_SHAPE_XY[1], CHIP_SHAPE_XY[0])
    shape, (ltv1, ltv2) = check_image_geometry(shape, ltv)
    dist = distortion_model(filter, chip, solution=solution, bounds_error=False)
    to_chip = Shift(-ltv1, name="ltv1") & Shift(-ltv2, name="ltv2")
    to_chip.name = "image_to_chip"
    forward = to_chip | dist
    forward.inverse = dist.inverse | to_chip.inverse | image_mask(shape)
    forward.name = "detector_to_meta"
    forward.inputs = ("x", "y")
    forward.outputs = ("X", "Y")
    return forward


def meta_to_tangent(pointing: Pointing) -> Model:
    """Return meta ``(X, Y)`` (pixels, paper convention) -> standard ``(xi, eta)`` (arcsec).

    ``Shift(-X0) & Shift(-Y0) | Scale(s) & Scale(s) | AffineTransformation2D(M)`` with
    ``s = 39.773 mas x VAFACTOR`` in arcsec and ``M`` = ``pointing.rotation_matrix()``
    (orientation, parity and scale ratio). The affine step is where an alignment correction
    would act. Every piece has an analytic inverse.
    """
    x0, y0 = pointing.reference
    s = pointing.nominal_scale
    offsets = Shift(-x0, name="minus_X0") & Shift(-y0, name="minus_Y0")
    scale = Scale(s, name="plate_scale_x") & Scale(s, name="plate_scale_y")
    conformal = AffineTransformation2D(matrix=pointing.rotation_matrix(),
                                       translation=[0.0, 0.0], name="conformal")
    model = offsets | scale | conformal
    model.name = "meta_to_tangent"
    model.inputs = ("X", "Y")
    model.outputs = ("xi", "eta")
    return model


def tangent_to_world(pointing: Pointing) -> Model:
    """Return standard ``(xi, eta)`` (arcsec) -> ICRS ``(ra, dec)`` (deg) about the tangent point.

    ``Scale(1/3600) & Scale(1/3600) | Pix2Sky_TAN() | RotateNative2Celestial(ra, dec, 180)``,
    analytic inverse.
    """
    deg = Scale(1.0 / 3600.0, name="arcsec_to_deg_x") & Scale(1.0 / 3600.0,
                                                            name="arcsec_to_deg_y")
    model = deg | Pix2Sky_TAN(name="tan") | RotateNative2Celestial(
        pointing.ra, pointing.dec, 180.0, name="sky_rotation")
    model.name = "tangent_to_world"
    model.inputs = ("xi", "eta")
    model.outputs = ("ra", "dec")
    return model
