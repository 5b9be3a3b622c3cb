"""Exact inverses of the two correction steps, derived from the live forward models.

The released routine corrects a raw position in two steps, ``u = x + T(x)`` (look-up
table) then ``xc = u + P(u)`` (polynomial), so the inverse is two independent solves:
:class:`PolynomialInverse` (smooth; Newton) then :class:`TableInverse` (piecewise
bilinear with jumps at the lithographic lines; Newton per zone). Both read the forward
model they invert at each evaluation -- the same ``Polynomial2D`` objects and the same
look-up table -- so editing a forward parameter moves the inverse with it, as astropy's
``Shift.inverse`` does. Both evaluate through :mod:`wfc3gwcs.fast.kernels`.
"""

from __future__ import annotations

import numpy as np
from astropy.modeling import CompoundModel, Model
from astropy.modeling.models import Identity

from .._masks import remask, unmask
from .lithographic import LithographicTable
from .polynomial import PolynomialParts, polynomial_parts

__all__ = ["PolynomialInverse", "TableInverse"]


class _StepInverse(Model):
    n_inputs = 2
    n_outputs = 2
    _separable = False
    standard_broadcasting = True

    def __init__(self, *, tolerance: float = 1e-10, max_iterations: int = 30,
                 bounds_error: bool = True, fill_value: float = np.nan, **kwargs):
        super().__init__(**kwargs)
        tolerance = float(tolerance)
        if not (np.isfinite(tolerance) and tolerance > 0):
            raise ValueError(f"tolerance must be finite and > 0, got {tolerance!r}")
        max_iterations = int(max_iterations)
        if max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {max_iterations!r}")
        self.tolerance = tolerance
        self.max_iterations = max_iterations
        self.bounds_error = bool(bounds_error)
        self.fill_value = float(fill_value)

    def _finish(self, x, y, ok, a, b, what: str):
        if not np.all(ok):
            if self.bounds_error:
                a, b = np.broadcast_arrays(a, b)
                i = tuple(np.argwhere(~np.asarray(ok))[0]) if np.ndim(ok) else ()
                raise ValueError(
                    f"{int(np.size(ok) - np.count_nonzero(ok))} point(s) have no {what},"
                    f" first ({self.inputs[0]}, {self.inputs[1]}) = ({float(a[i])!r},"
                    f" {float(b[i])!r}) (paper convention). Pass bounds_error=False to get"
                    " fill_value there instead."
                )
            x = np.where(ok, x, self.fill_value)
            y = np.where(ok, y, self.fill_value)
        return x, y


class TableInverse(_StepInverse):
    """Inverse of ``Identity(2) + table``: ``(u, v) -> (x, y)`` with ``(x, y) + T(x, y) =
    (u, v)``, positions in the paper's convention (centre of pixel (1, 1) at (0.5, 0.5)).

    Solved by Newton's method inside each lithographic zone within reach of ``(u, v)``.
    Where the table jumps at a line the forward map is discontinuous: in an *overlap*
    (two preimages) the one in the zone that owns the line is returned (right of an x
    line, below the y line: the forward rule), so positions on a line round-trip exactly;
    in a *gap* (no preimage) the mean of the one-sided solutions, which lies within the
    jump's size of the line. Elsewhere the result is exact to ``tolerance``.

    Parameters
    ----------
    table : LithographicTable
        The forward table (shared, not copied).
    tolerance, max_iterations
        Newton step (pixels) below which a point has converged; steps per zone.
    bounds_error, fill_value
        Points with no preimage on the chip raise ``ValueError`` if ``bounds_error``, else
        give ``fill_value``.
    """

    def __init__(self, table: LithographicTable, **kwargs):
        if not isinstance(table, LithographicTable):
            raise TypeError(f"table must be a LithographicTable, got {type(table).__name__}")
        super().__init__(**kwargs)
        self.table = table
        self.inputs = ("u", "v")
        self.outputs = ("x", "y")

    @property
    def inverse(self) -> Model:
        forward = Identity(2, name="raw") + self.table
        forward.name = "table_correction"
        forward.inverse = self
        return forward

    def evaluate(self, u, v):
        from ..fast.pieces import invert_table

        (x0, x1), (y0, y1) = self.table.grid.domain
        mask, u, v = unmask(u, v, (0.5 * (x0 + x1), 0.5 * (y0 + y1)))
        x, y, ok = invert_table(self.table, u, v, tolerance=self.tolerance,
                                max_iterations=self.max_iterations)
        return remask(mask, *self._finish(x, y, ok, u, v, "preimage on the chip"
                                           " (non-finite or off the detector)"))


class PolynomialInverse(_StepInverse):
    """Inverse of ``Identity(2) + polynomial``: corrected ``(xc, yc)`` -> table-corrected
    ``(u, v)``, paper convention, reading the forward polynomial's current parameters.

    Parameters
    ----------
    polynomial : astropy.modeling.CompoundModel
        The forward :func:`~wfc3gwcs.models.normalised_polynomial` (shared, not copied);
        recognised by its structure.
    tolerance, max_iterations, bounds_error, fill_value
        As for :class:`TableInverse`; non-finite inputs have no solution.
    """

    def __init__(self, polynomial: CompoundModel, **kwargs):
        if polynomial_parts(polynomial) is None:
            raise TypeError("polynomial must have the structure of normalised_polynomial"
                            f" (Shift|Scale & Shift|Scale | Mapping | Polynomial2D &"
                            f" Polynomial2D), got {polynomial!r}")
        super().__init__(**kwargs)
        self.polynomial = polynomial
        self.inputs = ("xc", "yc")
        self.outputs = ("u", "v")

    @property
    def parts(self) -> PolynomialParts:
        """The forward polynomial's leaf models."""
        parts = polynomial_parts(self.polynomial)
        if parts is None:  # its structure was changed after construction
            raise TypeError("the forward polynomial no longer has the structure of"
                            " normalised_polynomial")
        return parts

    @property
    def inverse(self) -> Model:
        forward = Identity(2, name="table_corrected") + self.polynomial
        forward.name = "polynomial_correction"
        forward.inverse = self
        return forward

    def evaluate(self, xc, yc):
        from ..fast.pieces import invert_polynomial

        mask, xc, yc = unmask(xc, yc, (2048.0, 1025.0))
        u, v, ok = invert_polynomial(self.parts, xc, yc, tolerance=self.tolerance,
                                     max_iterations=self.max_iterations)
        return remask(mask, *self._finish(u, v, ok, xc, yc,
                                           "solution (non-finite or not converged)"))

