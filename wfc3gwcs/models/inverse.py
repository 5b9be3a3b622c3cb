"""Exact inverse of the raw-position correction ``x + polynomial + look-up table``."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from astropy.modeling import Model

from ..conventions import POLY_CENTRE, POLY_NORM
from .lithographic import LithographicTable

__all__ = ["CHUNK", "EDGE_SLACK", "CorrectionInverse"]

#: Points solved per block (keeps the temporaries in cache).
CHUNK: int = 1 << 16

#: Solutions this far (pixels) outside the zone they were solved in count as inside it
#: (and are snapped into it). Larger than the ~1e-8 px rounding of a sky round trip, so a
#: pixel on a line or chip edge sent to the sky and back still finds its own zone.
ZONE_SLACK: float = 1e-7

#: Preimages this far (pixels) outside the chip's edge are taken as on the edge.
EDGE_SLACK: float = 1e-7

def _poly_and_gradient(c: np.ndarray, u: np.ndarray, v: np.ndarray, uu, uv, vv):
    """Value and gradient w.r.t. (u, v) of the Table A cubic with coefficients ``c``.

    Terms c_1 u + c_2 v + c_3 u^2 + c_4 uv + c_5 v^2 + c_6 u^3 + c_7 u^2 v + c_8 u v^2 + c_9 v^3,
    with the shared monomials ``uu, uv, vv`` precomputed.
    """
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = c
    value = u * (c1 + c3 * u + c6 * uu + c4 * v + c7 * uv) + v * (c2 + c5 * v + c9 * vv
                                                                  + c8 * uv)
    du = c1 + 2.0 * c3 * u + c4 * v + 3.0 * c6 * uu + 2.0 * c7 * uv + c8 * vv
    dv = c2 + c4 * u + 2.0 * c5 * v + c7 * uu + 2.0 * c8 * uv + 3.0 * c9 * vv
    return value, du, dv


def _snap_into_zone(v: np.ndarray, edges: np.ndarray, zone: np.ndarray):
    """Return ``v`` moved into ``zone`` if within ZONE_SLACK px of it, and a mask of those.

    A solution on a line comes out a rounding error to either side; snapping it onto the
    zone's own side keeps forward(inverse(X)) in the zone it was solved in.
    """
    lo, hi = edges[zone], edges[zone + 1]
    last = zone == edges.size - 2
    top = np.where(last, hi, np.nextafter(hi, -np.inf))
    with np.errstate(invalid="ignore"):
        inside = (v >= lo - ZONE_SLACK) & (v <= top + ZONE_SLACK)
    return np.where(inside, np.clip(v, lo, top), v), inside


class CorrectionInverse(Model):
    """Inverse of ``(x, y) -> (x, y) + polynomial(x, y) + table(x, y)``.

    Inputs are corrected positions ``(xc, yc)``, outputs raw positions ``(x, y)``, both in
    the paper's convention (centre of pixel (1, 1) at (0.5, 0.5)). Solved by Newton's
    method on the analytic Jacobian, seeded by one fixed-point step, at most
    ``max_iterations`` steps, to ``tolerance`` pixels.

    Where the table jumps at a lithographic line, the forward map is discontinuous.
    In an *overlap* (two preimages) the one right of the line (for x lines) or above it
    (for the y line) is returned, as the forward map assigns a point on a line to that
    side, so pixels centred on a line round-trip exactly; in a *gap* (no preimage) the
    mean of the one-sided solutions is returned, which lies within the jump's size of the
    line. Elsewhere the result is exact to ``tolerance``.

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
        uu, uv, vv = u * u, u * v, v * v
        px, pxu, pxv = _poly_and_gradient(self.a, u, v, uu, uv, vv)
        py, pyu, pyv = _poly_and_gradient(self.b, u, v, uu, uv, vv)
        fx = x + px - xc
        fy = y + py - yc
        j11 = 1.0 + pxu / nx
        j12 = pxv / ny
        j21 = pyu / nx
        j22 = 1.0 + pyv / ny
        if zx is not None:
            lx, ly, lxx, lxy, lyx, lyy = self.table.grid.interpolate(
                self.table.table_x, self.table.table_y, x, y, zx, zy, jacobian=True)
            fx, fy = fx + lx, fy + ly
            j11, j12, j21, j22 = j11 + lxx, j12 + lxy, j21 + lyx, j22 + lyy
        return fx, fy, j11, j12, j21, j22

    def _newton(self, x, y, xc, yc, zx=None, zy=None):
        """Newton from (x, y); the table is used in zones (zx, zy) unless they are None."""
        x, y = x.copy(), y.copy()
        converged = np.zeros(x.shape, dtype=bool)
        active = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
        for _ in range(self.max_iterations):
            if active.size == 0:
                break
            xa, ya = x[active], y[active]
            zones = (None, None) if zx is None else (zx[active], zy[active])
            fx, fy, j11, j12, j21, j22 = self._residual(xa, ya, xc[active], yc[active], *zones)
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                det = j11 * j22 - j12 * j21
                sx = (j22 * fx - j12 * fy) / det
                sy = (j11 * fy - j21 * fx) / det
                x[active], y[active] = xa - sx, ya - sy
                done = (np.abs(sx) < self.tolerance) & (np.abs(sy) < self.tolerance)
            converged[active[done]] = True
            keep = ~done & np.isfinite(sx) & np.isfinite(sy)
            active = active[keep]
        return x, y, converged

    def _solve_with_table(self, x0, y0, xc, yc, ok0):
        """Re-solve the polynomial-only preimages (x0, y0) with the look-up table.

        The table moves a preimage by at most ``reach``; each point is solved in every zone
        within ``reach`` of it and the solution lying in its own zone is kept, preferring the
        zone right of a line, then above it (the forward map's rule for points on a line).
        Where no solution lies in its own zone (a gap), the mean of the candidates is kept.
        """
        grid = self.table.grid
        reach = 1.5 * max(np.abs(self.table.table_x).max(), np.abs(self.table.table_y).max())
        reach += 1e-9
        with np.errstate(invalid="ignore"):
            zx_lo, zx_hi = grid.zone("x", x0 - reach), grid.zone("x", x0 + reach)
            zy_lo, zy_hi = grid.zone("y", y0 - reach), grid.zone("y", y0 + reach)
        x_out, y_out = np.full_like(x0, np.nan), np.full_like(y0, np.nan)
        ok = np.zeros(x0.shape, dtype=bool)
        sum_x, sum_y = np.zeros_like(x0), np.zeros_like(y0)
        count = np.zeros(x0.shape, dtype=int)
        dx, dy = zx_lo != zx_hi, zy_lo != zy_hi
        combos = ((zx_hi, zy_hi, None), (zx_hi, zy_lo, dy), (zx_lo, zy_hi, dx),
                  (zx_lo, zy_lo, dx & dy))
        for zx, zy, distinct in combos:
            sel = ok0 if distinct is None else ok0 & distinct
            idx = np.flatnonzero(sel)
            if idx.size == 0:
                continue
            xs, ys, conv = self._newton(x0[idx], y0[idx], xc[idx], yc[idx], zx[idx], zy[idx])
            xs, in_x = _snap_into_zone(xs, grid.x_edges, zx[idx])
            ys, in_y = _snap_into_zone(ys, grid.y_edges, zy[idx])
            inside = conv & in_x & in_y
            take = inside & ~ok[idx]
            x_out[idx[take]], y_out[idx[take]] = xs[take], ys[take]
            ok[idx[take]] = True
            sum_x[idx[conv]] += xs[conv]
            sum_y[idx[conv]] += ys[conv]
            count[idx[conv]] += 1
        gap = ok0 & ~ok & (count > 0)
        x_out[gap], y_out[gap] = sum_x[gap] / count[gap], sum_y[gap] / count[gap]
        return x_out, y_out, ok | gap

    def solve(self, xc, yc):
        """Return ``(x, y, ok)``: raw positions and a mask of points solved on the chip.

        Inputs are flattened; positions in the paper's convention.
        """
        xc, yc = np.broadcast_arrays(np.asarray(xc, dtype=float), np.asarray(yc, dtype=float))
        xc, yc = xc.ravel(), yc.ravel()
        x, y = np.empty_like(xc), np.empty_like(yc)
        ok = np.empty(xc.shape, dtype=bool)
        for start in range(0, xc.size, CHUNK):
            part = slice(start, start + CHUNK)
            x[part], y[part], ok[part] = self._solve_chunk(xc[part], yc[part])
        return x, y, ok

    def _solve_chunk(self, xc, yc):
        finite = np.isfinite(xc) & np.isfinite(yc)
        xc, yc = np.where(finite, xc, POLY_CENTRE[0]), np.where(finite, yc, POLY_CENTRE[1])
        (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
        # Seed: one fixed-point step; then Newton on the (smooth) polynomial alone.
        u, v = (xc - cx) / nx, (yc - cy) / ny
        uu, uv, vv = u * u, u * v, v * v
        x = xc - _poly_and_gradient(self.a, u, v, uu, uv, vv)[0]
        y = yc - _poly_and_gradient(self.b, u, v, uu, uv, vv)[0]
        x, y, ok = self._newton(x, y, xc, yc)
        if not self.table.is_zero:
            x, y, ok = self._solve_with_table(x, y, xc, yc, ok)
        # A preimage on the chip's edge may come out a rounding error outside it: accept
        # and clip points within EDGE_SLACK px, so the forward map takes them back.
        (x0, x1), (y0, y1) = self.table.grid.domain
        with np.errstate(invalid="ignore"):
            on_chip = ((x >= x0 - EDGE_SLACK) & (x <= x1 + EDGE_SLACK)
                       & (y >= y0 - EDGE_SLACK) & (y <= y1 + EDGE_SLACK))
        x, y = np.clip(x, x0, x1), np.clip(y, y0, y1)
        return x, y, finite & ok & on_chip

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
