"""Builders of the three steps of the pipeline, each with an analytic or exact inverse.

* :func:`detector_to_meta`: image pixels (astropy, 0-based) -> subarray offset (LTV) ->
  the Bellini et al. (2011) distortion chain -> meta (paper convention). Its inverse is the
  chain's exact (Newton) inverse followed by the inverse offset and an image mask that
  gives NaN in *both* coordinates outside the image.
* :func:`meta_to_tangent` and :func:`tangent_to_world`: the pointing's two steps, built in
  :mod:`wfc3gwcs.pointing.sky` (imported here with the image checks of
  :mod:`wfc3gwcs.headers.geometry`, so the pipeline's builders are found in one place).

All are standard astropy models except the distortion chain of :mod:`wfc3gwcs.distortion`.
"""

from __future__ import annotations

import numpy as np
from astropy.modeling import Model
from astropy.modeling.models import Mapping, Shift, Tabular2D

from ..conventions import CHIP_SHAPE_XY
from ..distortion import distortion_model
from ..headers.geometry import check_image_geometry
from ..pointing.sky import meta_to_tangent, tangent_to_world
from ..solution import Solution

__all__ = [
    "check_image_geometry",
    "detector_to_meta",
    "image_bounding_box",
    "image_mask",
    "meta_to_tangent",
    "tangent_to_world",
]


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
