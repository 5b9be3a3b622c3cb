"""The correction of one chip, evaluated for the calibration code through the kernels.

The released form (:mod:`wfc3gwcs.fast.kernels`, paper convention: centre of pixel (1, 1)
at (0.5, 0.5)): the table first, at the raw position, then the polynomial at the
table-corrected position::

    u = x + T(x),    xc = u + P(u).

Nothing here is a formula of its own: each function builds the kernels' parameter vector
from the solution's models (:func:`~wfc3gwcs.models.normalised_polynomial`,
:func:`~wfc3gwcs.fast.pieces.polynomial_params`) and runs a kernel, and the chip[2]-to-chip[1]
terms are read off :func:`~wfc3gwcs.models.linear.chip2_to_chip1`. Positions are unchecked
(the calibration code validates its inputs once); off the table's domain gives NaN.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..fast import dispatch, kernels
from ..fast.kernels import NO_BOX, NO_S, NO_T
from ..fast.pieces import chain_jacobian, polynomial_params, readonly, table_values
from ..models.linear import chip2_to_chip1
from ..models.lithographic import LithographicGrid
from ..models.polynomial import normalised_polynomial, polynomial_parts
from ..solution import LinearTerms, Solution

__all__ = [
    "Correction",
    "affine_from_linear_terms",
    "evaluate_correction",
    "linear_terms_from_affine",
]


@dataclass(frozen=True, eq=False)
class Correction:
    """Kernel form of one solution's correction ``raw -> corrected`` (paper convention)."""

    solution: Solution

    @cached_property
    def grid(self) -> LithographicGrid:
        """The table's grid."""
        return LithographicGrid.for_chip(self.solution.chip)

    @cached_property
    def params(self) -> np.ndarray:
        """Forward vector ``p`` of the table + polynomial steps (affines identity, no
        convention shift: inputs and outputs in the paper's convention)."""
        parts = polynomial_parts(normalised_polynomial(self.solution.a, self.solution.b))
        return polynomial_params(parts)

    @cached_property
    def _tables(self) -> tuple[np.ndarray, np.ndarray]:
        return readonly(self.solution.table_x), readonly(self.solution.table_y)

    @property
    def has_table(self) -> bool:
        """Whether the table is non-zero."""
        return bool(self.solution.table_x.any() or self.solution.table_y.any())

    def corrected(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Corrected positions ``(xc, yc)`` at raw ``(x, y)``."""
        from ..fast.pieces import flat_pair

        x, y, shape = flat_pair(x, y)
        out_x, out_y = np.empty_like(x), np.empty_like(y)
        tx, ty = self._tables
        dispatch.run(kernels.forward,
                     (self.params, self.grid.kernel_arrays, tx, ty, self.has_table, NO_T,
                     NO_S, NO_BOX, 0), (x, y), (out_x, out_y), (np.nan,))
        return out_x.reshape(shape), out_y.reshape(shape)

    def table(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Table values ``(dxt, dyt)`` at raw ``(x, y)``."""
        tx, ty = self._tables
        return table_values(self.grid, tx, ty, x, y)

    def table_corrected(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Table-corrected positions ``(u, v) = (x, y) + T(x, y)``: where the polynomial
        is evaluated."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if not self.has_table:
            return x + 0.0, y + 0.0
        dxt, dyt = self.table(x, y)
        return x + dxt, y + dyt

    def polynomial_jacobian(self, u, v) -> tuple[np.ndarray, ...]:
        """``I + dP/du`` at table-corrected ``(u, v)``: ``(j11, j12, j21, j22)``.

        A table-corrected position may lie up to the table's reach (~0.2 px) off the chip;
        it is taken at the chip's edge there (the kernel evaluates on the chip only; the
        polynomial's gradient changes by ~1e-7 over 0.2 px).
        """
        (x0, x1), (y0, y1) = self.grid.domain
        u = np.clip(np.asarray(u, dtype=float), x0, x1)
        v = np.clip(np.asarray(v, dtype=float), y0, y1)
        tx, ty = self._tables
        jac, _ = chain_jacobian(self.params, self.grid, tx, ty, False, u, v)
        return jac


def evaluate_correction(solution: Solution, x: np.ndarray, y: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Return the correction ``(dx, dy) = corrected - raw`` at raw ``(x, y)``.

    The released form, ``T(x) + P(x + T(x))`` (see the module docstring), evaluated by the
    compiled kernels; the same numbers as :func:`wfc3gwcs.distortion.correction_model`
    minus the identity. ``x, y`` and the result in the paper's convention, pixels; NaN off
    the chip.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    xc, yc = Correction(solution).corrected(x, y)
    return xc - x, yc - y


def affine_from_linear_terms(lin: LinearTerms) -> np.ndarray:
    """The chip[2]-to-chip[1] map of ``lin`` as a 2x3 affine matrix ``[M | t]``."""
    model = chip2_to_chip1(lin.dx, lin.dy, lin.A, lin.B, lin.C, lin.D)
    return np.column_stack([np.array(model.matrix.value), np.array(model.translation.value)])


def _affine_of(terms) -> np.ndarray:
    return affine_from_linear_terms(LinearTerms(*terms, 1.0, 0.0, 0.0)).ravel()


_ZERO_TERMS = _affine_of(np.zeros(6))
#: d(affine entries)/d(dx, dy, A, B, C, D): the map is linear in the terms.
_TERMS_TO_AFFINE = np.column_stack([_affine_of(np.eye(6)[k]) - _ZERO_TERMS for k in range(6)])


def linear_terms_from_affine(m: np.ndarray, scale: float, DX: float, DY: float
                             ) -> LinearTerms:
    """``(dx, dy, A, B, C, D)`` of the chip[2]-to-chip[1] affine map ``m`` (2x3), read off
    :func:`~wfc3gwcs.models.linear.chip2_to_chip1` (least squares on its 6 entries)."""
    terms, *_ = np.linalg.lstsq(_TERMS_TO_AFFINE, np.ravel(m) - _ZERO_TERMS, rcond=None)
    return LinearTerms(*(float(t) for t in terms), scale=scale, DX=DX, DY=DY)
