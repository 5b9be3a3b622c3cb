"""The normalised 3rd-order polynomial of Bellini et al. (2011), Sect. 2 and Table A.

As in the authors' released routine the polynomial is evaluated at the *table-corrected*
position ``(u, v) = (x + dxt, y + dyt)`` with ``u~ = (u - 2048)/2048`` and
``v~ = (v - 1025)/1025`` (paper convention), so each coefficient is its term's largest
contribution over the chip.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from astropy.modeling import CompoundModel, Model
from astropy.modeling.models import Mapping, Polynomial2D, Scale, Shift

from ..conventions import POLY_CENTRE, POLY_NORM

__all__ = [
    "BASIS_POWERS",
    "TERM_PARAMETERS",
    "PolynomialParts",
    "fit_inverse_start",
    "normalised_polynomial",
    "poly_basis",
    "polynomial_coefficients",
    "polynomial_parts",
]

#: ``Polynomial2D`` parameter carrying each normalised term w = 1..9 of Table A.
TERM_PARAMETERS: tuple[str, ...] = (
    "c1_0", "c0_1", "c2_0", "c1_1", "c0_2", "c3_0", "c2_1", "c1_2", "c0_3",
)

#: Powers (i, j) of u~^i v~^j: index 0 is the constant, 1..9 the Table A terms w = 1..9.
BASIS_POWERS: tuple[tuple[int, int], ...] = (
    (0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3),
)


def _polynomial(coeffs: Sequence[float], name: str) -> Polynomial2D:
    if len(coeffs) != len(TERM_PARAMETERS):
        raise ValueError(f"need {len(TERM_PARAMETERS)} coefficients, got {len(coeffs)}")
    poly = Polynomial2D(3, name=name, **dict(zip(TERM_PARAMETERS, map(float, coeffs),
                                                 strict=True)))
    poly.c0_0.fixed = True
    return poly


def normalised_polynomial(a: Sequence[float], b: Sequence[float]) -> Model:
    """Return the polynomial correction ``(u, v) -> (sum a_w P_w, sum b_w P_w)``.

    Parameters
    ----------
    a, b : sequence of 9 float
        Table A coefficients a_w (for x) and b_w (for y), pixels, terms u~, v~, u~^2, u~v~,
        v~^2, u~^3, u~^2v~, u~v~^2, v~^3.

    Returns
    -------
    astropy.modeling.Model
        2 inputs, the table-corrected position ``(u, v)`` in the paper's convention
        (centre of pixel (1, 1) at (0.5, 0.5)), normalised as u~ = (u - 2048)/2048,
        v~ = (v - 1025)/1025; 2 outputs, the corrections in pixels, to be *added* to
        ``(u, v)``. The last two members are ``Polynomial2D(degree=3)`` models named
        ``poly_x`` and ``poly_y`` that carry the normalised coefficients directly
        (``c1_0 = a_1``, ``c0_1 = a_2``, ...).
    """
    (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
    normalise = ((Shift(-cx, name="centre_x") | Scale(1.0 / nx, name="norm_x"))
                 & (Shift(-cy, name="centre_y") | Scale(1.0 / ny, name="norm_y")))
    normalise.name = "normalise"
    pair = _polynomial(a, "poly_x") & _polynomial(b, "poly_y")
    model = normalise | Mapping((0, 1, 0, 1)) | pair
    model.name = "polynomial"
    return model


@dataclass(frozen=True)
class PolynomialParts:
    """The leaf models of a :func:`normalised_polynomial`, found by structure."""

    centre_x: Shift
    norm_x: Scale
    centre_y: Shift
    norm_y: Scale
    poly_x: Polynomial2D
    poly_y: Polynomial2D

    @property
    def leaves(self) -> tuple[Model, ...]:
        """The leaves in the order of the kernels' parameter vector."""
        return (self.centre_x, self.centre_y, self.norm_x, self.norm_y, self.poly_x,
                self.poly_y)


def _pair(model, op: str, left: type, right: type):
    if (isinstance(model, CompoundModel) and model.op == op
            and isinstance(model.left, left) and isinstance(model.right, right)):
        return model.left, model.right
    return None


def polynomial_parts(model) -> PolynomialParts | None:
    """Return the parts of ``model`` if it has the structure of :func:`normalised_polynomial`
    (``(Shift | Scale) & (Shift | Scale) | Mapping((0, 1, 0, 1)) | Polynomial2D(3) &
    Polynomial2D(3)``, any names), else None."""
    if not (isinstance(model, CompoundModel) and model.op == "|"):
        return None
    head = _pair(model.left, "|", CompoundModel, Mapping)
    pair = _pair(model.right, "&", Polynomial2D, Polynomial2D)
    if head is None or pair is None or head[1].mapping != (0, 1, 0, 1):
        return None
    if any(p.degree != 3 for p in pair):
        return None
    axes = _pair(head[0], "&", CompoundModel, CompoundModel)
    if axes is None:
        return None
    xs, ys = (_pair(a, "|", Shift, Scale) for a in axes)
    if xs is None or ys is None:
        return None
    return PolynomialParts(xs[0], xs[1], ys[0], ys[1], pair[0], pair[1])


def polynomial_coefficients(poly: Polynomial2D) -> tuple[float, ...]:
    """Return the 9 normalised coefficients (Table A order) carried by ``poly``."""
    return tuple(float(getattr(poly, p).value) for p in TERM_PARAMETERS)


def poly_basis(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return the 10 basis functions at table-corrected ``(u, v)`` (paper convention),
    shape ``(n, 10)``: the design matrix of linear fits of the coefficients.

    Column 0 is the constant, columns 1..9 the Table A terms w = 1..9 of
    u~ = (u - 2048)/2048, v~ = (v - 1025)/1025.
    """
    (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
    s = (np.ravel(u) - cx) / nx
    t = (np.ravel(v) - cy) / ny
    out = np.empty((s.size, len(BASIS_POWERS)))
    out[:, 0] = 1.0
    out[:, 1] = s
    out[:, 2] = t
    np.multiply(s, s, out=out[:, 3])
    np.multiply(s, t, out=out[:, 4])
    np.multiply(t, t, out=out[:, 5])
    np.multiply(out[:, 3], s, out=out[:, 6])
    np.multiply(out[:, 3], t, out=out[:, 7])
    np.multiply(out[:, 5], s, out=out[:, 8])
    np.multiply(out[:, 5], t, out=out[:, 9])
    return out


@lru_cache(maxsize=8)
def _monomials(degree: int) -> Polynomial2D:
    return Polynomial2D(degree)


def fit_inverse_start(displacement, domain, *, degree: int,
                      centre: tuple[float, float] = POLY_CENTRE,
                      norm: tuple[float, float] = POLY_NORM,
                      shape: tuple[int, int] = (49, 97)) -> tuple[tuple[str, ...], np.ndarray]:
    """A fitted start of the inverse of ``(u, v) -> (u, v) + P(u, v)`` (paper convention).

    Returns ``(names, coef)``: the parameter names of ``Polynomial2D(degree)`` and their
    values (``coef[0]`` for ``Q_x``, ``coef[1]`` for ``Q_y``), polynomials in the
    normalised corrected position ``((xc - centre[0]) / norm[0], (yc - centre[1]) /
    norm[1])`` with ``u ~ xc + Q_x``, ``v ~ yc + Q_y``; least squares on a grid of
    ``shape`` (rows, columns) table-corrected positions over ``domain``
    ``((x0, x1), (y0, y1))``. ``displacement(u, v)`` returns ``P``; ``ValueError`` if it
    is not finite there. Used by the inverse kernel (its seed) and the portable ASDF form
    (its stored start).
    """
    (x0, x1), (y0, y1) = domain
    u, v = (a.ravel() for a in np.meshgrid(np.linspace(x0, x1, shape[1]),
                                           np.linspace(y0, y1, shape[0])))
    du, dv = (np.ravel(d) for d in displacement(u, v))
    if not (np.all(np.isfinite(du)) and np.all(np.isfinite(dv))):
        raise ValueError("the polynomial is not finite over the domain of its inverse's"
                         f" start {domain!r} (paper convention)")
    xc, yc = u + du, v + dv
    s, t = (xc - centre[0]) / norm[0], (yc - centre[1]) / norm[1]
    basis = _monomials(degree)
    design = np.asarray(basis.fit_deriv(s, t, *basis.parameters))  # (points, terms)
    # least squares by the normal equations: the monomials of the normalised position are
    # well conditioned, and this stays off LAPACK's threaded QR/SVD, which took 5-40 ms
    # here for 861 x 15 when OpenBLAS's threads had to wake up (this: ~0.05 ms)
    coef = np.linalg.solve(design.T @ design, design.T @ np.stack([-du, -dv], axis=1))
    return basis.param_names, coef.T
