"""Exact inverse of the raw-position correction ``x + polynomial + look-up table``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from astropy.modeling import Model

from ..conventions import POLY_CENTRE, POLY_NORM
from .lithographic import LithographicTable

__all__ = ["EDGE_SLACK", "CorrectionInverse"]

#: Preimages this far (pixels) outside the chip's edge are taken as on the edge.
EDGE_SLACK: float = 1e-7

# Powers (i, j) of x~^i y~^j for the Table A terms w = 1..9.
_POWERS = ((1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3))


def _poly_and_gradient(coeffs: np.ndarray, u: np.ndarray, v: np.ndarray):
    """Value and gradient w.r.t. (u, v) of sum c_w u^i v^j."""
    value = np.zeros_like(u)
    du = np.zeros_like(u)
    dv = np.zeros_like(u)
    for c, (i, j) in zip(coeffs, _POWERS, strict=True):
        if c == 0.0:
            continue
        value += c * u**i * v**j
        if i:
            du += c * i * u ** (i - 1) * v**j
        if j:
            dv += c * j * u**i * v ** (j - 1)
    return value, du, dv


class CorrectionInverse(Model):
    """Inverse of ``(x, y) -> (x, y) + polynomial(x, y) + table(x, y)``.

    Inputs are corrected positions ``(xc, yc)``, outputs raw positions ``(x, y)``, both in
    the paper's convention (centre of pixel (1, 1) at (0.5, 0.5)). Solved by Newton's
    method on the analytic Jacobian, seeded by one fixed-point step, at most
    ``max_iterations`` steps, to ``tolerance`` pixels.

    Where the table jumps at a lithographic line, the forward map is discontinuous.
    In an *overlap* (two preimages) the one in the zone of the seed is returned; in a
    *gap* (no preimage) the midpoint of the two one-sided solutions is returned, which
    lies within the jump's size of the line. Elsewhere the result is exact to
    ``tolerance``.

    Parameters
    ----------
    a, b : sequence of 9 float
        Table A coefficients of the forward polynomial (pixels).
    table : LithographicTable
        The forward look-up table.
    tolerance : float
        Newton step below which a point has converged, pixels.
    max_iterations : int
        Upper bound on Newton steps per pass.
    bounds_error : bool
        If True (default), non-finite inputs and points whose preimage is off the chip (or
        that do not converge) raise ``ValueError``; if False they give ``fill_value``.
    fill_value : float
        Output for such points when ``bounds_error`` is False (default NaN).
    """

    n_inputs = 2
    n_outputs = 2
    _separable = False
    standard_broadcasting = True

    def __init__(self, a: Sequence[float], b: Sequence[float], table: LithographicTable, *,
                 tolerance: float = 1e-10, max_iterations: int = 30,
                 bounds_error: bool = True, fill_value: float = np.nan, **kwargs):
        super().__init__(**kwargs)
        self.a = np.array(a, dtype=float)
        self.b = np.array(b, dtype=float)
        if self.a.shape != (9,) or self.b.shape != (9,):
            raise ValueError("a and b must hold 9 coefficients each")
        if not isinstance(table, LithographicTable):
            raise TypeError(f"table must be a LithographicTable, got {type(table).__name__}")
        self.table = table
        self.tolerance = float(tolerance)
        self.max_iterations = int(max_iterations)
        self.bounds_error = bool(bounds_error)
        self.fill_value = float(fill_value)
        self.inputs = ("xc", "yc")
        self.outputs = ("x", "y")

    def _residual(self, x, y, xc, yc, zx, zy):
        (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
        u, v = (x - cx) / nx, (y - cy) / ny
        px, pxu, pxv = _poly_and_gradient(self.a, u, v)
        py, pyu, pyv = _poly_and_gradient(self.b, u, v)
        grid = self.table.grid
        lx, ly, lxx, lxy, lyx, lyy = grid.interpolate(
            self.table.table_x, self.table.table_y, x, y, zx, zy, jacobian=True)
        fx = x + px + lx - xc
        fy = y + py + ly - yc
        j11 = 1.0 + pxu / nx + lxx
        j12 = pxv / ny + lxy
        j21 = pyu / nx + lyx
        j22 = 1.0 + pyv / ny + lyy
        return fx, fy, j11, j12, j21, j22

    def _newton(self, x, y, xc, yc, zx, zy):
        converged = np.zeros(x.shape, dtype=bool)
        for _ in range(self.max_iterations):
            fx, fy, j11, j12, j21, j22 = self._residual(x, y, xc, yc, zx, zy)
            det = j11 * j22 - j12 * j21
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                sx = (j22 * fx - j12 * fy) / det
                sy = (j11 * fy - j21 * fx) / det
                x = x - sx
                y = y - sy
                converged = (np.abs(sx) < self.tolerance) & (np.abs(sy) < self.tolerance)
            if converged.all():
                break
        return x, y, converged

    def solve(self, xc, yc):
        """Return ``(x, y, ok)``: raw positions and a mask of points solved on the chip."""
        xc, yc = np.broadcast_arrays(np.asarray(xc, dtype=float), np.asarray(yc, dtype=float))
        xc, yc = xc.ravel(), yc.ravel()
        finite = np.isfinite(xc) & np.isfinite(yc)
        xc0, yc0 = np.where(finite, xc, POLY_CENTRE[0]), np.where(finite, yc, POLY_CENTRE[1])
        grid = self.table.grid
        (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
        # Seed: one fixed-point step on the polynomial.
        u, v = (xc0 - cx) / nx, (yc0 - cy) / ny
        x = xc0 - _poly_and_gradient(self.a, u, v)[0]
        y = yc0 - _poly_and_gradient(self.b, u, v)[0]
        zx, zy = grid.zone("x", x), grid.zone("y", y)
        x1, y1, ok1 = self._newton(x, y, xc0, yc0, zx, zy)
        with np.errstate(invalid="ignore"):
            zx1, zy1 = grid.zone("x", x1), grid.zone("y", y1)
        moved = ok1 & ((zx1 != zx) | (zy1 != zy))
        x_out, y_out, ok = x1, y1, ok1
        if self.table.is_zero:
            moved[:] = False
        if moved.any():
            x2, y2, ok2 = self._newton(x1[moved], y1[moved], xc0[moved], yc0[moved],
                                       zx1[moved], zy1[moved])
            consistent = (grid.zone("x", x2) == zx1[moved]) & (grid.zone("y", y2) == zy1[moved])
            xm = np.where(consistent, x2, 0.5 * (x1[moved] + x2))
            ym = np.where(consistent, y2, 0.5 * (y1[moved] + y2))
            x_out, y_out = x1.copy(), y1.copy()
            x_out[moved], y_out[moved] = xm, ym
            ok = ok1.copy()
            ok[moved] = ok2
        # A preimage on the chip's edge may come out a rounding error outside it: accept
        # and clip points within EDGE_SLACK px, so the forward map takes them back.
        (x0, x1), (y0, y1) = grid.domain
        with np.errstate(invalid="ignore"):
            on_chip = ((x_out >= x0 - EDGE_SLACK) & (x_out <= x1 + EDGE_SLACK)
                       & (y_out >= y0 - EDGE_SLACK) & (y_out <= y1 + EDGE_SLACK))
        x_out, y_out = np.clip(x_out, x0, x1), np.clip(y_out, y0, y1)
        return x_out, y_out, finite & ok & on_chip

    def evaluate(self, xc, yc):
        shape = np.broadcast_shapes(np.shape(xc), np.shape(yc))
        x, y, ok = self.solve(xc, yc)
        if not ok.all():
            if self.bounds_error:
                xcf = np.broadcast_to(xc, shape).ravel()
                ycf = np.broadcast_to(yc, shape).ravel()
                i = int(np.argmin(ok))
                raise ValueError(
                    f"{int((~ok).sum())} point(s) have no preimage on the chip (non-finite,"
                    f" off the detector or not converged), first (xc, yc) = ({float(xcf[i])!r},"
                    f" {float(ycf[i])!r}) (paper convention). Pass bounds_error=False to get"
                    " fill_value there instead."
                )
            x = np.where(ok, x, self.fill_value)
            y = np.where(ok, y, self.fill_value)
        return x.reshape(shape), y.reshape(shape)
