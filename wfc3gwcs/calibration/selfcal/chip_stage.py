"""The chip stage: polynomial and look-up table of each chip (Sects. 2 and 3).

Each iteration solves the master frame for the current solution, clips, and updates each
chip in the released form (table at the raw position ``x``, polynomial at the
table-corrected position ``u = x + T(x)``, paper convention):

* the master-frame residual ``r`` (``predicted - corrected``, corrected-frame pixels) is
  the change of ``xc = u + P(u)`` still needed at the star;
* polynomial: ``dP`` by weighted least squares on the basis at ``u``
  (:func:`~wfc3gwcs.models.polynomial.poly_basis`); a change of ``P`` at fixed ``T``
  changes ``xc`` by exactly ``dP(u)``;
* table: what remains, ``r - dP(u)``, is brought back through the polynomial step,
  ``dT = (I + dP/du)^-1 (r - dP(u))`` (``dP/du ~ 1e-2``), and each node is **improved** by
  the 3-sigma-clipped median of ``dT`` in its cell (:func:`~wfc3gwcs.models.fit_table`),
  as the paper improves the table values in its iterations. At a solution that fits the
  data the residuals vanish and nothing moves: the truth is a fixed point, whatever the
  table's shape inside a cell (assigning each cell's median of the *total* table-like
  residual to its node, the other reading of Sect. 3, is biased by the table's kinks and
  edge gradients: 0.004-0.007 px rms on the released tables). ``deconvolve=True`` divides
  the increments by the cell averaging of the bilinear table (a separable 1-D inversion per
  zone): the same fixed point, reached in fewer iterations, with checkerboard noise
  amplified (x2.4 per node);
* the exact conformal gauge (:func:`~wfc3gwcs.calibration.gauge.conformal_gauge`:
  ``a_1 = a_2 = 0``; the table is not touched), then Anderson acceleration of the whole
  parameter vector.

The table/polynomial split is not re-projected each iteration: in the released form that
move is not exact (it changes the map by up to ~3e-3 px, see
:mod:`~wfc3gwcs.calibration.gauge`), and the update already gives the polynomial every
smooth part of the residual first.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np

from ...conventions import CHIP_SHAPE_XY
from ...models.lithographic import LithographicGrid, fit_table
from ...models.polynomial import poly_basis
from ...solution import Solution
from ..correction import Correction, evaluate_correction
from ..gauge import conformal_gauge, remove_table_mean, table_projection
from .accelerate import Anderson
from .clipping import clip_residuals
from .master import MasterFrame
from .result import IterationDiagnostics

__all__ = ["ChipStage", "ChipStageResult", "cell_mean_matrix", "correction_change",
           "grid_points"]

log = logging.getLogger(__name__)


def grid_points(step: int = 64):
    """Pixel centres on a ``step``-px grid over the chip (paper convention)."""
    gy, gx = np.mgrid[0.5:CHIP_SHAPE_XY[1]:step, 0.5:CHIP_SHAPE_XY[0]:step]
    return gx.ravel(), gy.ravel()


def correction_change(old: Solution, new: Solution) -> tuple[float, float]:
    """(max, rms) over a 64-px grid of the change of the correction, pixels."""
    gx, gy = grid_points()
    ox, oy = evaluate_correction(old, gx, gy)
    nx_, ny_ = evaluate_correction(new, gx, gy)
    d = np.concatenate([nx_ - ox, ny_ - oy])
    return float(np.abs(d).max()), float(np.sqrt(np.mean(d * d)))


def cell_mean_matrix(grid: LithographicGrid, axis: str, samples: int = 64) -> np.ndarray:
    """Matrix (cells x nodes) of the cell averages of each node's interpolation weight."""
    edges = grid.x_edges if axis == "x" else grid.y_edges
    cells = grid.x_cells if axis == "x" else grid.y_cells
    n_nodes = int(cells.sum())
    ny, nx = grid.shape
    rows = []
    for z in range(edges.size - 1):
        width = (edges[z + 1] - edges[z]) / cells[z]
        for c in range(cells[z]):
            lo = edges[z] + c * width
            rows.append(lo + (np.arange(samples) + 0.5) / samples * width)
    pts = np.concatenate(rows)
    other = np.full(pts.shape, 0.5 * (grid.y_edges[0] + grid.y_edges[1]) if axis == "x"
                    else 0.5 * (grid.x_edges[1] + grid.x_edges[2]))
    mat = np.zeros((n_nodes, n_nodes))
    for k in range(n_nodes):
        unit = np.zeros((ny, nx))
        if axis == "x":
            unit[:, k] = 1.0
            v, _ = grid.interpolate(unit, unit, pts, other)
        else:
            unit[k, :] = 1.0
            v, _ = grid.interpolate(unit, unit, other, pts)
        mat[:, k] = v.reshape(n_nodes, samples).mean(axis=1)
    return mat


@dataclass
class ChipStageResult:
    """Outcome of :meth:`ChipStage.run`."""

    solutions: dict[int, Solution]
    diagnostics: list[IterationDiagnostics]
    converged: bool
    counts: dict[int, np.ndarray]
    refused: dict[int, np.ndarray]


class ChipStage:
    """The polynomial + table iteration of every chip, each in its own master frame."""

    def __init__(self, chips, *, fit_tables: bool, deconvolve: bool, min_stars: int,
                 clip: float, clip_floor: float, skew: dict | None, accelerate: bool,
                 accelerate_memory: int):
        self.chips = list(chips)
        self.fit_tables = fit_tables
        self.min_stars = min_stars
        self.clip = clip
        self.clip_floor = clip_floor
        self.skew = skew
        self.anderson = Anderson(accelerate_memory if accelerate else 0)
        self.grids = {c: LithographicGrid.for_chip(c) for c in self.chips}
        self.deconv = {}
        if fit_tables and deconvolve:
            self.deconv = {c: (np.linalg.inv(cell_mean_matrix(self.grids[c], "y")),
                               np.linalg.inv(cell_mean_matrix(self.grids[c], "x")))
                           for c in self.chips}
        self.counts = {c: np.zeros(self.grids[c].shape, dtype=int) for c in self.chips}
        self.refused = {c: np.zeros(self.grids[c].shape, dtype=bool) for c in self.chips}

    def gauge(self, solution: Solution) -> Solution:
        """The exact gauge of the iteration: zero-mean tables (the offset the exposures'
        registrations absorb, else free to drift from iteration to iteration), then the
        conformal gauge (holding ``b_1, b_2`` if the skew is fixed)."""
        keep = None if self.skew is None else self.skew[solution.chip]
        return conformal_gauge(remove_table_mean(solution), keep_skew=keep)

    # -- one chip ----------------------------------------------------------------------

    def update(self, sol: Solution, x, y, rx, ry, sigma) -> Solution:
        """The updated solution of one chip from its residuals (see the module docstring)."""
        corr = Correction(sol)
        u, v = corr.table_corrected(x, y)
        basis = poly_basis(u, v)
        w = 1.0 / sigma
        coef, *_ = np.linalg.lstsq(basis * w[:, None], np.stack([rx, ry], axis=1) * w[:, None],
                                   rcond=None)
        a = np.asarray(sol.a) + coef[1:, 0]
        b = np.asarray(sol.b) + coef[1:, 1]
        tx, ty = sol.table_x, sol.table_y
        if self.fit_tables:
            ex, ey = rx - basis @ coef[:, 0], ry - basis @ coef[:, 1]
            j11, j12, j21, j22 = corr.polynomial_jacobian(u, v)
            det = j11 * j22 - j12 * j21
            fit = fit_table(x, y, (j22 * ex - j12 * ey) / det, (j11 * ey - j21 * ex) / det,
                            chip=sol.chip, min_stars=self.min_stars, allow_refused=True)
            inc_x, inc_y = fit.table.table_x, fit.table.table_y
            if sol.chip in self.deconv:
                ainv_y, ainv_x = self.deconv[sol.chip]
                inc_x, inc_y = ainv_y @ inc_x @ ainv_x.T, ainv_y @ inc_y @ ainv_x.T
            # The increment's smooth part (its projection on the cubic basis over the
            # nodes) goes to the polynomial, its constant is dropped (an offset): otherwise
            # table and polynomial trade the weakly constrained linear terms (skew, aspect)
            # back and forth and the iteration creeps instead of converging. Exact to
            # first order in the increment (~1e-3 px); the next iteration corrects the rest.
            grid = self.grids[sol.chip]
            (proj_x, inc_x), (proj_y, inc_y) = (table_projection(inc_x, grid),
                                                table_projection(inc_y, grid))
            a, b = a + proj_x[1:], b + proj_y[1:]
            tx, ty = tx + inc_x, ty + inc_y
            self.counts[sol.chip], self.refused[sol.chip] = fit.counts, fit.refused
        return self.gauge(sol.replace(a=tuple(a), b=tuple(b), table_x=tx, table_y=ty,
                                      table_origin="fitted" if self.fit_tables
                                      else sol.table_origin))

    # -- the accelerated iteration -----------------------------------------------------

    def _pack(self, sols) -> np.ndarray:
        return np.concatenate([np.concatenate([sols[c].a, sols[c].b, sols[c].table_x.ravel(),
                                               sols[c].table_y.ravel()]) for c in self.chips])

    def _unpack(self, vec, like) -> dict[int, Solution]:
        out, k = {}, 0
        for c in self.chips:
            s = like[c]
            n = s.table_x.size
            a, b = vec[k:k + 9], vec[k + 9:k + 18]
            tx = vec[k + 18:k + 18 + n].reshape(s.table_x.shape)
            ty = vec[k + 18 + n:k + 18 + 2 * n].reshape(s.table_y.shape)
            k += 18 + 2 * n
            out[c] = self.gauge(s.replace(a=tuple(a), b=tuple(b), table_x=tx, table_y=ty))
        return out

    def run(self, data, frame: MasterFrame, solutions, edges, *, max_iterations: int,
            tolerance: float, filt: str, progress=None) -> ChipStageResult:
        """Iterate until the rms change of the correction is below ``tolerance``."""
        solutions = {c: self.gauge(s) for c, s in solutions.items()}
        diagnostics: list[IterationDiagnostics] = []
        converged = False
        for it in range(1, max_iterations + 1):
            t0 = time.perf_counter()
            fitted = frame.fit(solutions)
            rx, ry = fitted.residuals
            clipped = clip_residuals(rx, ry, data.mag, frame.use, edges, self.clip,
                                     self.clip_floor)
            frame.threshold = clipped.threshold
            new = {}
            for c in self.chips:
                sel = clipped.good & (data.chip == c)
                new[c] = self.update(solutions[c], data.x[sel], data.y[sel], rx[sel],
                                     ry[sel], clipped.sigma[sel])
            changes = [correction_change(solutions[c], new[c]) for c in self.chips]
            change = max(ch[0] for ch in changes)
            rms_change = max(ch[1] for ch in changes)
            plain = self._pack(new)
            stepped = self.anderson.step(self._pack(solutions), plain)
            solutions = new if stepped is plain else self._unpack(stepped, new)
            diag = IterationDiagnostics(
                it, "chip", *clipped.rms(rx, ry), int(clipped.good.sum()),
                int((clipped.finite & ~clipped.good).sum()), change,
                {c: int(self.refused[c].sum()) for c in self.chips},
                time.perf_counter() - t0, rms_change)
            diagnostics.append(diag)
            log.info("self-calibration %s iteration %d: rms %.4f/%.4f px, %d used, change "
                     "%.2e px (rms %.2e), %s cells refused, %.1f s", filt, it, diag.rms_x,
                     diag.rms_y, diag.n_used, change, rms_change, diag.cells_refused,
                     diag.seconds)
            if progress is not None:
                progress(diag)
            if rms_change < tolerance:
                converged = True
                break
        return ChipStageResult(solutions, diagnostics, converged, self.counts, self.refused)
