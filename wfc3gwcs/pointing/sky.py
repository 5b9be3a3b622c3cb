"""The pointing's two steps of the pipeline: meta frame -> tangent plane -> sky.

* :func:`meta_to_tangent`: offsets from the reference point x 39.773 mas x VAFACTOR, then
  the conformal (rotation, parity, scale ratio) matrix; the place where an alignment
  correction would act. Analytic inverse.
* :func:`tangent_to_world`: arcsec -> deg, gnomonic (TAN) projection, rotation to the
  tangent point. Analytic inverse.
"""

from __future__ import annotations

from astropy.modeling import Model
from astropy.modeling.models import (
    AffineTransformation2D,
    Pix2Sky_TAN,
    RotateNative2Celestial,
    Scale,
    Shift,
)

from .pointing import Pointing

__all__ = ["meta_to_tangent", "tangent_to_world"]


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
