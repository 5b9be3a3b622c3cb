"""The normalised 3rd-order polynomial of Bellini et al. (2011), Sect. 2 and Table A."""

from __future__ import annotations

from collections.abc import Sequence

from astropy.modeling import Model
from astropy.modeling.models import Mapping, Polynomial2D, Scale, Shift

from ..conventions import POLY_CENTRE, POLY_NORM

__all__ = ["TERM_PARAMETERS", "normalised_polynomial", "polynomial_coefficients"]

#: ``Polynomial2D`` parameter carrying each normalised term w = 1..9 of Table A.
TERM_PARAMETERS: tuple[str, ...] = (
    "c1_0", "c0_1", "c2_0", "c1_1", "c0_2", "c3_0", "c2_1", "c1_2", "c0_3",
)


def _polynomial(coeffs: Sequence[float], name: str) -> Polynomial2D:
    if len(coeffs) != len(TERM_PARAMETERS):
        raise ValueError(f"need {len(TERM_PARAMETERS)} coefficients, got {len(coeffs)}")
    poly = Polynomial2D(3, name=name, **dict(zip(TERM_PARAMETERS, map(float, coeffs),
                                                 strict=True)))
    poly.c0_0.fixed = True
    return poly


def normalised_polynomial(a: Sequence[float], b: Sequence[float]) -> Model:
    """Return the polynomial correction ``(x, y) -> (sum a_w P_w, sum b_w P_w)``.

    Parameters
    ----------
    a, b : sequence of 9 float
        Table A coefficients a_w (for x) and b_w (for y), pixels, terms x~, y~, x~^2, x~y~,
        y~^2, x~^3, x~^2y~, x~y~^2, y~^3.

    Returns
    -------
    astropy.modeling.Model
        2 inputs, raw ``(x, y)`` in the paper's convention (centre of pixel (1, 1) at
        (0.5, 0.5)), normalised as x~ = (x - 2048)/2048, y~ = (y - 1024)/1024; 2 outputs, the
        corrections in pixels, to be *added* to (x, y). The last two members are
        ``Polynomial2D(degree=3)`` models named ``poly_x`` and ``poly_y`` that carry the
        normalised coefficients directly (``c1_0 = a_1``, ``c0_1 = a_2``, ...).
    """
    (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
    normalise = ((Shift(-cx, name="centre_x") | Scale(1.0 / nx, name="norm_x"))
                 & (Shift(-cy, name="centre_y") | Scale(1.0 / ny, name="norm_y")))
    normalise.name = "normalise"
    pair = _polynomial(a, "poly_x") & _polynomial(b, "poly_y")
    model = normalise | Mapping((0, 1, 0, 1)) | pair
    model.name = "polynomial"
    return model


def polynomial_coefficients(poly: Polynomial2D) -> tuple[float, ...]:
    """Return the 9 normalised coefficients (Table A order) carried by ``poly``."""
    return tuple(float(getattr(poly, p).value) for p in TERM_PARAMETERS)
