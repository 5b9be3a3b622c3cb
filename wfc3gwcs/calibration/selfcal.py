"""Self-calibration of the distortion from dithered star catalogs (Sects. 2, 3 and 5.1).

The iteration of Bellini, Anderson & Bedin (2011), after Anderson & King (2003):

1. correct every raw position with the current solution (polynomial + look-up table; one
   task per exposure, on dask threads, a dask.distributed client, or in process);
2. fit a 4-parameter conformal transformation (offset, rotation, scale) of each exposure's
   chip into the master frame, and
3. the master positions (means of the transformed positions of each star measured in at
   least ``min_measurements`` images, outliers clipped), both at once: one exact linear
   least-squares problem in which the master positions are eliminated analytically
   (:func:`_solve_frames`), instead of alternating transformations and means, which
   converges very slowly;
4. transform each master position back into the exposure's corrected frame; the residual
   ``predicted - corrected`` is the correction still needed *at that star's raw position*
   (in corrected-frame pixels, so no Jacobian factor enters the update);
5. update the polynomial by weighted least squares, then the look-up table from the
   3-sigma-clipped median of the remaining residuals in each cell
   (:func:`~wfc3gwcs.models.fit_table`), and put the result in the canonical gauge
   (:mod:`wfc3gwcs.calibration.gauge`: ``a_1 = a_2 = 0``, no polynomial content or offset in
   the table) -- the terms the conformal transformations make unconstrainable;
6. repeat (Anderson-accelerated) until the rms change of the correction over each chip is
   below ``tolerance``.

Each chip is calibrated on its own (Sect. 2): its own master frame, built from that chip's
measurements only, so that the chips' solutions do not leak into each other before they are
tied together.

Then (both chips present) the chip[2]-to-chip[1] linear terms ``dx, dy, A, B, C, D``
(Sect. 5.1): starting from the initial solution's terms, one conformal transformation per
exposure is fitted to *both* chips (chip[2] through the current linear terms) into a common
master frame, and the 6 affine terms are solved by least squares from the chip[2] stars, a few
times. Every exposure overlaps others on both chips, which is what ties chip[2] to chip[1].
Optionally ``SCALE`` relative to a reference filter's master frame (Sect. 5.2);
:func:`filter_offset` gives ``DX, DY`` from undithered exposure pairs (Sect. 5.3).

Table node values. The paper (default, ``deconvolve=False``) assigns each cell's clipped
median of the residuals from the polynomial to the cell's grid point. A median is a cell
*average*, so this is biased where the table curves inside a cell, and where the grid point
is moved to a cell edge (lithographic lines, detector edges) by the table's gradient times
half a cell. With ``deconvolve=True`` the medians are treated as cell averages of the
bilinear table and node *increments* solved from them (a separable 1-D inversion per zone):
the fixed point is then the true table, at the price of amplifying the noise of
checkerboard-like patterns (x2.4 per node). On tables that are smooth inside a segment (as
the simulator's) the paper's rule is the more accurate of the two.

Catalog positions are in the astropy convention (centre of the first pixel at 0) by default
(``origin="0"``); everything inside the solution and the master frame is in the paper's
convention (centre of pixel (1, 1) at (0.5, 0.5)).
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from astropy.table import Table

from ..conventions import CHIP_SHAPE_XY, POLY_CENTRE, to_paper_offset
from ..models.linear import PHI_NORM
from ..models.lithographic import LithographicGrid, fit_table
from ..solution import LinearTerms, Solution, bundled_solution, normalize_filter
from .executor import make_mapper
from .gauge import evaluate_correction, normalise_gauge, poly_basis

__all__ = [
    "CalibrationResult",
    "ConvergenceWarning",
    "DegeneracyError",
    "IterationDiagnostics",
    "SparseCellWarning",
    "filter_offset",
    "self_calibrate",
]

log = logging.getLogger("wfc3gwcs.calibration")


class ConvergenceWarning(UserWarning):
    """The iteration stopped at ``max_iterations`` before the update became negligible."""


class SparseCellWarning(UserWarning):
    """Some look-up-table cells hold fewer than ``min_stars`` stars and were not updated."""


class DegeneracyError(ValueError):
    """The exposures cannot constrain the solution (too few, no roll or dither spread)."""


@dataclass(frozen=True)
class IterationDiagnostics:
    """What one iteration did.

    Attributes
    ----------
    iteration : int
        1-based iteration number within its stage.
    stage : str
        ``"chip"`` (polynomial + table) or ``"linear"`` (chip[2]-to-chip[1] terms).
    rms_x, rms_y : float
        1-D rms (68.27th percentile of the absolute value) of the master-frame residuals of
        the measurements used, pixels, before this iteration's update.
    n_used, n_rejected : int
        Measurements used, and rejected as outliers.
    max_change : float
        Largest change of the correction over the chip(s) made by this iteration, pixels
        (for ``"linear"``: of chip[2]'s position in chip[1]'s frame).
    cells_refused : dict
        ``{chip: number of cells with fewer than min_stars stars}``.
    seconds : float
        Wall time of the iteration.
    rms_change : float
        Rms of that change over the chip(s), pixels (the convergence test).
    """

    iteration: int
    stage: str
    rms_x: float
    rms_y: float
    n_used: int
    n_rejected: int
    max_change: float
    cells_refused: dict[int, int]
    seconds: float
    rms_change: float = 0.0


@dataclass
class CalibrationResult:
    """Result of :func:`self_calibrate`.

    Attributes
    ----------
    solutions : dict
        ``{chip: Solution}`` with ``table_origin="fitted"``; usable as
        ``distortion_model(filter, chip, solution=result.solutions[chip])``.
    diagnostics : list of IterationDiagnostics
        One entry per iteration, both stages.
    converged : bool
        Whether the chip stage's last update was below ``tolerance``.
    counts, refused : dict
        ``{chip: array (18, 38)}``: stars per table cell in the last table fit, and cells
        refused (fewer than ``min_stars``).
    transforms : astropy.table.Table
        Final per-exposure conformal transformations into the master frame: ``exposure,
        chip, tx, ty, p, q, rotation`` (degrees), ``scale``.
    master : astropy.table.Table
        ``star, X, Y, n``: master positions (paper convention, arbitrary conformal frame
        based on the first exposure's chip[1]) and number of measurements used.
    residuals : astropy.table.Table
        Per measurement: ``exposure, star, chip, x, y`` (raw, paper convention), ``mag``,
        ``rx, ry`` (transformed minus master position, pixels), ``n`` (measurements of that
        star in the master), ``used``.
    sigma_by_mag : astropy.table.Table
        Robust 1-D residual rms per magnitude bin: ``mag_lo, mag_hi, sigma, n``.
    """

    solutions: dict[int, Solution]
    diagnostics: list[IterationDiagnostics]
    converged: bool
    counts: dict[int, np.ndarray]
    refused: dict[int, np.ndarray]
    transforms: Table
    master: Table
    residuals: Table
    sigma_by_mag: Table
    meta: dict[str, Any] = field(default_factory=dict)

    def solution(self, chip: int) -> Solution:
        """Return the solution of ``chip``."""
        return self.solutions[chip]

    def bright_rms(self, mag_max: float) -> tuple[float, float]:
        """1-D positional rms ``(x, y)`` of measurements brighter than ``mag_max``, pixels.

        68.27th percentile of the absolute master-frame residual, each scaled by
        ``sqrt(n / (n - 1))`` because the master position contains the measurement itself;
        this estimates the per-measurement noise (including any distortion error).
        """
        r = self.residuals
        sel = np.asarray(r["used"]) & (np.asarray(r["mag"]) < mag_max) & (np.asarray(r["n"]) > 1)
        n = np.asarray(r["n"])[sel].astype(float)
        k = np.sqrt(n / (n - 1))
        return (float(np.percentile(np.abs(np.asarray(r["rx"])[sel]) * k, 68.27)),
                float(np.percentile(np.abs(np.asarray(r["ry"])[sel]) * k, 68.27)))


# --------------------------------------------------------------------------------------
# Input handling


@dataclass
class _Data:
    x: np.ndarray  # raw, paper convention
    y: np.ndarray
    chip: np.ndarray
    mag: np.ndarray
    star: np.ndarray  # 0..n_stars-1
    exp: np.ndarray  # 0..n_exp-1
    star_ids: np.ndarray
    names: list[str]
    metas: list[dict]
    slices: list[slice]  # rows of each exposure (data sorted by exposure)

    @property
    def n_stars(self) -> int:
        return int(self.star_ids.size)

    @property
    def n_exp(self) -> int:
        return len(self.names)


def _split_catalogs(catalogs) -> list[Table]:
    if isinstance(catalogs, Table):
        if "exposure" not in catalogs.colnames:
            raise ValueError("a single catalog table needs an 'exposure' column; or pass one "
                             "table per exposure")
        keys = np.asarray(catalogs["exposure"])
        out = []
        for key in dict.fromkeys(keys.tolist()):
            t = catalogs[keys == key]
            t.meta = {**catalogs.meta, "exposure": key}
            out.append(t)
        return out
    return [c if isinstance(c, Table) else Table(c) for c in catalogs]


def _prepare(catalogs, origin: str | int, filter: str | None) -> tuple[_Data, str]:
    tables = _split_catalogs(catalogs)
    filters = {normalize_filter(t.meta["filter"]) for t in tables if "filter" in t.meta}
    if filter is not None:
        filters.add(normalize_filter(filter))
    if len(filters) > 1:
        raise ValueError(f"catalogs (and initial solution) mix filters {sorted(filters)}; "
                         "self-calibrate one filter at a time")
    if not filters:
        raise ValueError("no filter given: set table.meta['filter'] or pass an initial "
                         "solution")
    filt = filters.pop()
    offset = to_paper_offset(origin)
    xs, ys, chips, mags, stars, exps, names, metas, slices = [], [], [], [], [], [], [], [], []
    start = 0
    for i, t in enumerate(tables):
        missing = [c for c in ("x", "y", "chip", "star") if c not in t.colnames]
        if missing:
            raise ValueError(f"catalog {i} lacks column(s) {missing}; need x, y, chip, star "
                             "(and optionally mag)")
        x = np.asarray(t["x"], dtype=float) + offset
        y = np.asarray(t["y"], dtype=float) + offset
        chip = np.asarray(t["chip"]).astype(np.int8)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise ValueError(f"catalog {i} holds non-finite positions")
        if not np.all(np.isin(chip, (1, 2))):
            raise ValueError(f"catalog {i}: chip must be 1 or 2")
        inside = (x >= 0) & (x <= CHIP_SHAPE_XY[0]) & (y >= 0) & (y <= CHIP_SHAPE_XY[1])
        if not inside.all():
            raise ValueError(f"catalog {i}: {int((~inside).sum())} position(s) off the chip "
                             f"(origin={origin!r}: is the pixel convention right?)")
        mag = (np.asarray(t["mag"], dtype=float) if "mag" in t.colnames
               else np.zeros(len(t)))
        xs.append(x)
        ys.append(y)
        chips.append(chip)
        mags.append(mag)
        stars.append(np.asarray(t["star"]))
        exps.append(np.full(len(t), i, dtype=np.int32))
        names.append(str(t.meta.get("exposure", f"exposure{i}")))
        metas.append(dict(t.meta))
        slices.append(slice(start, start + len(t)))
        start += len(t)
    star_ids, star = np.unique(np.concatenate(stars), return_inverse=True)
    data = _Data(np.concatenate(xs), np.concatenate(ys), np.concatenate(chips),
                 np.concatenate(mags), star.astype(np.int64), np.concatenate(exps),
                 star_ids, names, metas, slices)
    return data, filt


def _initial_solutions(initial, filt: str, chips: Sequence[int]) -> dict[int, Solution]:
    if initial is None:
        return {c: bundled_solution(filt, c) for c in chips}
    if isinstance(initial, Solution):
        initial = [initial]
    if isinstance(initial, Mapping):
        sols = {int(c): s for c, s in initial.items()}
    else:
        sols = {s.chip: s for s in initial}
    for c, s in sols.items():
        if s.filter != filt:
            raise ValueError(f"initial solution is for {s.filter}, catalogs are {filt}")
        if s.chip != c:
            raise ValueError(f"initial solution for chip {c} says chip {s.chip}")
    missing = [c for c in chips if c not in sols]
    if missing:
        raise ValueError(f"catalogs hold chip(s) {missing} but no initial solution for them")
    return {c: sols[c] for c in chips}


# --------------------------------------------------------------------------------------
# Small numerical helpers


def _similarity(x, y, X, Y, w):
    """Weighted conformal fit (x, y) -> (X, Y): returns (tx, ty, p, q); X = tx + p x - q y."""
    sw = w.sum()
    mx, my, mX, mY = (np.sum(w * v) / sw for v in (x, y, X, Y))
    u, v, U, V = x - mx, y - my, X - mX, Y - mY
    den = np.sum(w * (u * u + v * v))
    p = np.sum(w * (u * U + v * V)) / den
    q = np.sum(w * (u * V - v * U)) / den
    return np.array([mX - (p * mx - q * my), mY - (q * mx + p * my), p, q])


def _apply(params, x, y):
    tx, ty, p, q = params
    return tx + p * x - q * y, ty + q * x + p * y


def _apply_inverse(params, X, Y):
    tx, ty, p, q = params
    det = p * p + q * q
    u, v = X - tx, Y - ty
    return (p * u + q * v) / det, (-q * u + p * v) / det


def _robust_fit(x, y, X, Y, use, min_stars: int, floor: float = 0.01):
    """Conformal fit with 3 rounds of clipping at max(4 robust sigma, 4 floor)."""
    ok = use & np.isfinite(X) & np.isfinite(Y)
    if ok.sum() < min_stars:
        return None
    for _ in range(3):
        params = _similarity(x[ok], y[ok], X[ok], Y[ok], np.ones(int(ok.sum())))
        mx, my = _apply(params, x, y)
        r = np.hypot(mx - X, my - Y)
        sig = np.median(r[ok]) / 1.1774  # median of a 2-D Rayleigh = 1.1774 sigma
        keep = ok & (r < 4 * max(sig, floor))
        if keep.sum() < min_stars:
            break
        ok = keep
    return params


def _mag_bins(mag, n_bins=8):
    edges = np.unique(np.quantile(mag, np.linspace(0, 1, n_bins + 1)))
    if edges.size < 2:
        edges = np.array([mag.min() - 1, mag.max() + 1])
    edges[0], edges[-1] = -np.inf, np.inf
    return edges


def _sigma_by_bin(rx, ry, mag, mask, edges, floor=1e-4):
    """Robust 1-D sigma of (rx, ry) in each magnitude bin (1.4826 MAD about 0)."""
    b = np.clip(np.searchsorted(edges, mag, side="right") - 1, 0, edges.size - 2)
    sig = np.zeros(edges.size - 1)
    n = np.zeros(edges.size - 1, dtype=int)
    for k in range(edges.size - 1):
        sel = mask & (b == k)
        n[k] = int(sel.sum())
        if n[k] >= 5:
            sig[k] = 1.4826 * np.median(np.abs(np.concatenate([rx[sel], ry[sel]])))
    good = n >= 5
    if not good.any():
        sig[:] = 0.01
    else:
        sig[~good] = np.interp(np.nonzero(~good)[0], np.nonzero(good)[0], sig[good])
    return np.maximum(sig, floor), b, n


def _cell_mean_matrix(grid: LithographicGrid, axis: str, samples: int = 64) -> np.ndarray:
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


# --------------------------------------------------------------------------------------
# Per-exposure task


def _correct_task(x, y, chip, solutions, joint_linear):
    """Per-exposure work: corrected positions of its stars (paper convention).

    Returns ``(xc, yc, f1x, f1y)``: each chip's corrected frame, and the same with chip[2]
    mapped into chip[1]'s frame by ``joint_linear`` (2x3 affine) when given.
    """
    xc = np.empty_like(x)
    yc = np.empty_like(y)
    for c, sol in solutions.items():
        sel = chip == c
        if sel.any():
            dx, dy = evaluate_correction(sol, x[sel], y[sel])
            xc[sel], yc[sel] = x[sel] + dx, y[sel] + dy
    if joint_linear is None:
        return xc, yc, xc, yc
    f1x, f1y = xc.copy(), yc.copy()
    s2 = chip == 2
    m = joint_linear
    f1x[s2] = m[0, 0] * xc[s2] + m[0, 1] * yc[s2] + m[0, 2]
    f1y[s2] = m[1, 0] * xc[s2] + m[1, 1] * yc[s2] + m[1, 2]
    return xc, yc, f1x, f1y


def _solve_frames(fx, fy, group, star, w, n_groups, n_stars, g0s, min_measurements):
    """Exact least-squares conformal transformations and master positions.

    Minimises ``sum_i w_i |T_g(i)(f_i) - M_s(i)|^2`` over the 4 parameters of every group's
    conformal map ``T_g`` and the master positions ``M_s``, with ``T_g`` the identity for
    each reference group in ``g0s`` (one per independent sub-problem: the master frame is
    that group's frame). The master positions are eliminated analytically
    (they are weighted means), leaving a dense ``4 (G - 1)`` normal system. Returns
    ``(params (G, 4), MX, MY, n_used_per_star)``; stars with fewer than
    ``min_measurements`` weighted measurements get NaN.
    """
    from scipy import sparse

    n_star_w = np.bincount(star, weights=(w > 0).astype(float), minlength=n_stars)
    w = np.where(n_star_w[star] >= min_measurements, w, 0.0)
    W = np.bincount(star, weights=w, minlength=n_stars)
    n = fx.size
    ones, zeros = np.ones(n), np.zeros(n)
    cols_x = np.stack([4 * group, 4 * group + 2, 4 * group + 3], axis=1)
    vals_x = np.stack([ones, fx, -fy], axis=1)
    cols_y = np.stack([4 * group + 1, 4 * group + 2, 4 * group + 3], axis=1)
    vals_y = np.stack([ones, fy, fx], axis=1)
    del zeros
    shape = (n, 4 * n_groups)
    rows = np.repeat(np.arange(n), 3)
    jx = sparse.csr_matrix((vals_x.ravel(), (rows, cols_x.ravel())), shape=shape)
    jy = sparse.csr_matrix((vals_y.ravel(), (rows, cols_y.ravel())), shape=shape)
    wd = sparse.diags(w)
    agg = sparse.csr_matrix((w, (star, np.arange(n))), shape=(n_stars, n))
    inv_w = sparse.diags(np.divide(1.0, W, out=np.zeros_like(W), where=W > 0))
    normal = np.zeros((4 * n_groups, 4 * n_groups))
    for j in (jx, jy):
        sj = agg @ j
        normal += (j.T @ wd @ j).toarray() - (sj.T @ inv_w @ sj).toarray()
    keep = np.ones(4 * n_groups, dtype=bool)
    for g0 in g0s:
        keep[4 * g0:4 * g0 + 4] = False
    theta0 = np.tile([0.0, 0.0, 1.0, 0.0], len(g0s))
    rhs = -normal[np.ix_(keep, ~keep)] @ theta0
    sub = normal[np.ix_(keep, keep)]
    # Groups without usable stars have zero rows: pin them (they get NaN below).
    empty = np.abs(sub).sum(axis=1) == 0
    sub[empty, empty] = 1.0
    theta = np.empty(4 * n_groups)
    theta[~keep] = theta0
    theta[keep] = np.linalg.solve(sub, rhs)
    params = theta.reshape(n_groups, 4)
    gw = np.bincount(group, weights=w, minlength=n_groups)
    params[gw == 0] = np.nan
    X, Y = _apply(params[group].T, fx, fy)
    with np.errstate(invalid="ignore", divide="ignore"):
        MX = np.bincount(star, weights=w * np.nan_to_num(X), minlength=n_stars) / W
        MY = np.bincount(star, weights=w * np.nan_to_num(Y), minlength=n_stars) / W
    nu = np.bincount(star, weights=(w > 0).astype(float), minlength=n_stars)
    bad = nu < min_measurements
    MX[bad] = np.nan
    MY[bad] = np.nan
    return params, MX, MY, nu


# --------------------------------------------------------------------------------------
# The driver


class _Anderson:
    """Anderson acceleration (type II) of the fixed-point map solution -> updated solution."""

    def __init__(self, chips, memory: int = 5, keep_skew=None):
        self.chips = list(chips)
        self.memory = int(memory)
        self.keep_skew = keep_skew
        self.f_hist: list[np.ndarray] = []
        self.g_hist: list[np.ndarray] = []

    def _pack(self, sols):
        return np.concatenate([np.concatenate([sols[c].a, sols[c].b, sols[c].table_x.ravel(),
                                               sols[c].table_y.ravel()]) for c in self.chips])

    def _unpack(self, vec, like):
        out, k = {}, 0
        for c in self.chips:
            s = like[c]
            n = s.table_x.size
            a, b = vec[k:k + 9], vec[k + 9:k + 18]
            tx = vec[k + 18:k + 18 + n].reshape(s.table_x.shape)
            ty = vec[k + 18 + n:k + 18 + 2 * n].reshape(s.table_y.shape)
            k += 18 + 2 * n
            out[c] = normalise_gauge(
                s.replace(a=tuple(a), b=tuple(b), table_x=tx, table_y=ty),
                keep_skew=None if self.keep_skew is None else self.keep_skew[c])
        return out

    def step(self, current, updated):
        if self.memory < 1:
            return updated
        x, f = self._pack(current), self._pack(updated)
        g = f - x
        self.f_hist.append(f)
        self.g_hist.append(g)
        if len(self.g_hist) > self.memory + 1:
            self.f_hist.pop(0)
            self.g_hist.pop(0)
        if len(self.g_hist) < 2:
            return updated
        dg = np.diff(np.array(self.g_hist), axis=0).T
        df = np.diff(np.array(self.f_hist), axis=0).T
        gamma, *_ = np.linalg.lstsq(dg, g, rcond=1e-10)
        if not np.all(np.isfinite(gamma)) or np.abs(gamma).max() > 50:
            self.f_hist, self.g_hist = [f], [g]
            return updated
        return self._unpack(f - df @ gamma, updated)


def _grid_points(step: int = 64):
    gy, gx = np.mgrid[0.5:CHIP_SHAPE_XY[1]:step, 0.5:CHIP_SHAPE_XY[0]:step]
    return gx.ravel(), gy.ravel()


def _correction_change(old: Solution, new: Solution) -> tuple[float, float]:
    """(max, rms) over a 64-px grid of the change of the correction, pixels."""
    gx, gy = _grid_points()
    ox, oy = evaluate_correction(old, gx, gy)
    nx_, ny_ = evaluate_correction(new, gx, gy)
    d = np.concatenate([nx_ - ox, ny_ - oy])
    return float(np.abs(d).max()), float(np.sqrt(np.mean(d * d)))


def _linear_terms_from_affine(m: np.ndarray, scale: float, DX: float, DY: float
                              ) -> LinearTerms:
    """(dx, dy, A, B, C, D) of the affine chip[2]->chip[1] map ``m`` (2x3)."""
    (cx, cy), (nx, ny) = POLY_CENTRE, PHI_NORM
    X0 = m[0, 0] * cx + m[0, 1] * cy + m[0, 2]
    Y0 = m[1, 0] * cx + m[1, 1] * cy + m[1, 2]
    return LinearTerms(dx=float(X0 - cx), dy=float(Y0 - cy), A=float((m[0, 0] - 1) * nx),
                       B=float(m[0, 1] * ny), C=float(m[1, 0] * nx),
                       D=float((m[1, 1] - 1) * ny), scale=scale, DX=DX, DY=DY)


def _affine_from_linear_terms(lin: LinearTerms) -> np.ndarray:
    (cx, cy), (nx, ny) = POLY_CENTRE, PHI_NORM
    m = np.array([[1 + lin.A / nx, lin.B / ny, 0.0], [lin.C / nx, 1 + lin.D / ny, 0.0]])
    m[0, 2] = lin.dx + cx - m[0, 0] * cx - m[0, 1] * cy
    m[1, 2] = lin.dy + cy - m[1, 0] * cx - m[1, 1] * cy
    return m


def self_calibrate(
    catalogs: Sequence[Table] | Table,
    initial: Solution | Sequence[Solution] | Mapping[int, Solution] | None = None,
    *,
    origin: str | int = "0",
    fit_tables: bool = True,
    deconvolve: bool = False,
    max_iterations: int = 20,
    tolerance: float = 2e-4,
    linear_iterations: int = 10,
    min_stars: int = 30,
    min_measurements: int = 3,
    min_exposures: int = 3,
    min_roll_difference: float = 10.0,
    min_dither: float = 100.0,
    fix_skew: bool = False,
    clip: float = 4.0,
    clip_floor: float = 0.02,
    accelerate: bool = True,
    accelerate_memory: int = 5,
    reference: Table | None = None,
    scheduler: Any = "threads",
    progress: Callable[[IterationDiagnostics], None] | None = None,
) -> CalibrationResult:
    """Derive a distortion solution from dithered star catalogs (the paper's self-calibration).

    Parameters
    ----------
    catalogs : sequence of astropy.table.Table, or one Table with an ``exposure`` column
        One table per exposure with columns ``x, y`` (raw positions, pixel convention given by
        ``origin``), ``chip`` (1 or 2, the paper's chip[1]/chip[2]), ``star`` (an identifier
        common to all measurements of a star: cross-identification is the caller's job) and
        optionally ``mag`` (instrumental magnitude, used for weights). ``meta`` may hold
        ``exposure`` (name), ``filter`` and ``vafactor`` (for ``reference``).
    initial : Solution, sequence or dict {chip: Solution}, optional
        Starting solution(s); default the bundled solution of the catalogs' filter. Its
        ``scale, DX, DY`` are kept unless ``reference`` is given.
    origin : {"0", "1", "paper"}
        Pixel convention of the catalog positions: ``"0"`` astropy (default), ``"1"`` FITS,
        ``"paper"`` (centre of pixel (1, 1) at (0.5, 0.5)).
    fit_tables : bool
        Fit the look-up tables (default); if False only the polynomial is iterated and the
        initial tables are kept.
    deconvolve : bool
        False (default): each cell's median is its grid point's value, as in the paper;
        True: node values from inverting the cell averaging (unbiased, noisier; see the
        module docstring).
    max_iterations, tolerance : int, float
        The chip stage stops when the rms change of the correction over either chip is
        below ``tolerance`` pixels; a :class:`ConvergenceWarning` if ``max_iterations`` is
        reached first.
    linear_iterations : int
        Maximum iterations of the chip[2]-to-chip[1] stage (both chips present; it stops
        when the terms move chip[2] by less than ``tolerance`` anywhere).
    min_stars : int
        Cells with fewer measurements are not updated (:class:`SparseCellWarning`).
    min_measurements : int
        Stars measured fewer times are not used (the paper uses 3).
    min_exposures, min_roll_difference, min_dither : int, float, float
        Degeneracy checks (:class:`DegeneracyError`): at least ``min_exposures`` exposures,
        two of them differing in roll by at least ``min_roll_difference`` degrees (modulo
        180; else the skew terms ``b_1, b_2`` are unconstrained -- pass ``fix_skew=True`` to
        hold them at the initial values instead), and pointings spread over at least
        ``min_dither`` pixels.
    fix_skew : bool
        Hold ``b_1, b_2`` at the initial values.
    clip, clip_floor : float
        A measurement is an outlier (left out of the master position, the transformations
        and the fits) when its residual exceeds ``max(clip * sigma, clip_floor)`` pixels in
        either coordinate, ``sigma`` the robust rms at its magnitude. The floor keeps
        systematic residuals of a still-poor solution from being clipped.
    accelerate, accelerate_memory : bool, int
        Anderson-accelerate the iteration (default; memory of that many iterations). The
        plain iteration converges geometrically but slowly (the master frame re-absorbs
        most of the error each time); the convergence test always uses the plain update.
    reference : astropy.table.Table, optional
        Master frame of a reference filter (``star, X, Y``, paper convention, built with
        offset and rotation but no scale freedom, Sect. 5.2): ``SCALE`` is then the mean
        scale of this filter's exposures relative to it, each divided by its ``vafactor``.
    scheduler : {"threads", "sync"} or dask.distributed.Client
        Where the per-exposure tasks run (see :func:`~wfc3gwcs.calibration.executor.make_mapper`).
    progress : callable, optional
        Called with each :class:`IterationDiagnostics` (they are also logged at INFO level on
        the ``wfc3gwcs.calibration`` logger).

    Returns
    -------
    CalibrationResult
    """
    t_start = time.perf_counter()
    filt_hint = None
    if isinstance(initial, Solution):
        filt_hint = initial.filter
    elif isinstance(initial, Mapping) and initial:
        filt_hint = next(iter(initial.values())).filter
    elif initial is not None and len(initial):
        filt_hint = next(iter(initial)).filter
    data, filt = _prepare(catalogs, origin, filt_hint)
    chips = sorted(int(c) for c in np.unique(data.chip))
    solutions = _initial_solutions(initial, filt, chips)
    if data.n_exp < min_exposures:
        raise DegeneracyError(
            f"{data.n_exp} exposure(s): self-calibration needs at least {min_exposures} "
            "dithered exposures at two or more roll angles")
    mapper = make_mapper(scheduler)
    skew = {c: (solutions[c].b[0], solutions[c].b[1]) for c in chips}
    solutions = {c: normalise_gauge(s, keep_skew=skew[c] if fix_skew else None)
                 for c, s in solutions.items()}
    grids = {c: LithographicGrid.for_chip(c) for c in chips}
    deconv = {}
    if fit_tables and deconvolve:
        for c in chips:
            deconv[c] = (np.linalg.inv(_cell_mean_matrix(grids[c], "y")),
                         np.linalg.inv(_cell_mean_matrix(grids[c], "x")))

    # ---- initial registration: chain exposures into the frame of the first chip[1] ----
    master_x, master_y, transforms = _register(data, solutions, min_stars)
    _check_geometry(data, transforms, chips, min_roll_difference, min_dither, fix_skew)

    use = np.ones(data.x.size, dtype=bool)
    accelerator = _Anderson(chips, memory=accelerate_memory,
                            keep_skew=skew if fix_skew else None)
    edges = _mag_bins(data.mag)
    sigma_bins = np.full(edges.size - 1, 0.05)
    diagnostics: list[IterationDiagnostics] = []
    counts = {c: np.zeros(grids[c].shape, dtype=int) for c in chips}
    refused = {c: np.zeros(grids[c].shape, dtype=bool) for c in chips}
    converged = False
    sparse_warned = False

    frame_state = {"threshold": None}

    def run_tasks(joint):
        """Correct (per exposure, mapped), then solve frames and master (global, exact)."""
        nonlocal master_x, master_y, use
        args = [(data.x[s], data.y[s], data.chip[s], solutions, joint) for s in data.slices]
        results = mapper(_correct_task, args)
        xc, yc, f1x, f1y = (np.concatenate([r[k] for r in results]) for k in range(4))
        if joint is None:
            # Each chip on its own (Sect. 2): its own master frame, keyed by (star, chip).
            fx, fy, group, n_groups = xc, yc, data.exp * 2 + (data.chip - 1), 2 * data.n_exp
            key, n_keys = data.star * 2 + (data.chip - 1), 2 * data.n_stars
            g0s = sorted({int(group[np.argmax(data.chip == c)]) for c in chips})
        else:
            fx, fy, group, n_groups = f1x, f1y, data.exp.astype(np.int64), data.n_exp
            key, n_keys = data.star, data.n_stars
            g0s = [int(data.exp[0])]
        w = np.ones(fx.size)
        threshold = frame_state["threshold"]
        for _ in range(2 if threshold is None else 1):
            if threshold is not None:
                w = use.astype(float)
            params, master_x, master_y, _ = _solve_frames(
                fx, fy, group, key, w, n_groups, n_keys, g0s, min_measurements)
            X, Y = _apply(params[group].T, fx, fy)
            r = np.maximum(np.abs(X - master_x[key]), np.abs(Y - master_y[key]))
            thr = 5 * 1.4826 * np.nanmedian(r) if threshold is None else threshold
            with np.errstate(invalid="ignore"):
                use = r < np.maximum(thr, clip_floor)
            threshold = thr
        with np.errstate(invalid="ignore"):
            r = np.maximum(np.abs(X - master_x[key]), np.abs(Y - master_y[key]))
            use = r < np.maximum(threshold, clip_floor)
        px, py = _apply_inverse(params[group].T, master_x[key], master_y[key])
        cols = {"xc": xc, "yc": yc, "f1x": f1x, "f1y": f1y, "Xt": X, "Yt": Y,
                "px": px, "py": py, "MX": master_x[key], "MY": master_y[key],
                "key": key, "n_keys": n_keys}
        per_exp = []
        for e in range(data.n_exp):
            if joint is None:
                per_exp.append({c: (None if np.isnan(params[2 * e + c - 1]).any()
                                    else params[2 * e + c - 1]) for c in chips})
            else:
                per_exp.append({0: None if np.isnan(params[e]).any() else params[e]})
        return cols, per_exp

    for it in range(1, max_iterations + 1):
        t0 = time.perf_counter()
        # Exact transformations and master frame for the current solution.
        cols, params = run_tasks(None)
        rx, ry = cols["px"] - cols["xc"], cols["py"] - cols["yc"]
        finite = np.isfinite(rx) & np.isfinite(ry)
        sigma_bins, bin_index, _ = _sigma_by_bin(rx, ry, data.mag, finite & use, edges)
        sig = sigma_bins[bin_index]
        clip_sigma = np.maximum(clip * sig, clip_floor)
        good = finite & (np.abs(rx) < clip_sigma) & (np.abs(ry) < clip_sigma)
        frame_state["threshold"] = clip_sigma
        new = {}
        n_refused = {}
        for c in chips:
            sel = good & (data.chip == c)
            sol = solutions[c]
            basis = poly_basis(data.x[sel], data.y[sel])
            w = 1.0 / sig[sel]
            coef_x, *_ = np.linalg.lstsq(basis * w[:, None], rx[sel] * w, rcond=None)
            coef_y, *_ = np.linalg.lstsq(basis * w[:, None], ry[sel] * w, rcond=None)
            a = np.asarray(sol.a) + coef_x[1:]
            b = np.asarray(sol.b) + coef_y[1:]
            tx, ty = sol.table_x, sol.table_y
            if fit_tables:
                dx = rx[sel] - basis @ coef_x
                dy = ry[sel] - basis @ coef_y
                if not deconvolve:
                    # Paper: the table is the clipped median of the residuals from the
                    # polynomial alone, each assigned to its cell's grid point.
                    ox, oy = grids[c].interpolate(tx, ty, data.x[sel], data.y[sel])
                    dx, dy = dx + ox, dy + oy
                fit = fit_table(data.x[sel], data.y[sel], dx, dy, chip=c,
                                min_stars=min_stars, allow_refused=True)
                mx_, my_ = fit.table.table_x, fit.table.table_y
                if deconvolve:
                    ainv_y, ainv_x = deconv[c]
                    tx = tx + ainv_y @ mx_ @ ainv_x.T
                    ty = ty + ainv_y @ my_ @ ainv_x.T
                else:
                    tx = np.where(fit.refused, tx, mx_)
                    ty = np.where(fit.refused, ty, my_)
                counts[c], refused[c] = fit.counts, fit.refused
            n_refused[c] = int(refused[c].sum())
            cand = sol.replace(a=tuple(a), b=tuple(b), table_x=tx, table_y=ty,
                               table_origin="fitted" if fit_tables else sol.table_origin)
            new[c] = normalise_gauge(cand, keep_skew=skew[c] if fix_skew else None)
        changes = [_correction_change(solutions[c], new[c]) for c in chips]
        change = max(ch[0] for ch in changes)
        rms_change = max(ch[1] for ch in changes)
        solutions = accelerator.step(solutions, new) if accelerate else new
        diag = IterationDiagnostics(
            it, "chip", float(np.percentile(np.abs(rx[good]), 68.27)),
            float(np.percentile(np.abs(ry[good]), 68.27)), int(good.sum()),
            int((finite & ~good).sum()), change, n_refused, time.perf_counter() - t0,
            rms_change)
        diagnostics.append(diag)
        log.info("self-calibration %s iteration %d: rms %.4f/%.4f px, %d used, change "
                 "%.2e px (rms %.2e), %s cells refused, %.1f s", filt, it, diag.rms_x,
                 diag.rms_y, diag.n_used, change, rms_change, n_refused, diag.seconds)
        if progress is not None:
            progress(diag)
        if fit_tables and any(n_refused.values()) and not sparse_warned:
            warnings.warn(f"{n_refused} cell(s) per chip hold fewer than min_stars={min_stars} "
                          "measurements and keep their previous table value",
                          SparseCellWarning, stacklevel=2)
            sparse_warned = True
        if rms_change < tolerance:
            converged = True
            break
    if not converged:
        warnings.warn(f"self-calibration did not converge in {max_iterations} iterations: "
                      f"last rms change {diagnostics[-1].rms_change:.2e} px > tolerance "
                      f"{tolerance:.1e} px", ConvergenceWarning, stacklevel=2)

    # ---- chip[2] -> chip[1] linear terms (Sect. 5.1) ----
    lin0 = solutions[chips[0]].linear
    scale, DX, DY = lin0.scale, lin0.DX, lin0.DY
    joint = None
    if chips == [1, 2]:
        # Start from the initial chip[2]-to-chip[1] terms; each iteration fits one conformal
        # map per exposure to both chips and the 6 affine terms by least squares.
        joint = _affine_from_linear_terms(solutions[2].linear)
        lin_x: list[np.ndarray] = []
        lin_f: list[np.ndarray] = []
        for it in range(1, linear_iterations + 1):
            t0 = time.perf_counter()
            cols, params = run_tasks(joint)
            rx, ry = cols["px"] - cols["f1x"], cols["py"] - cols["f1y"]
            finite = np.isfinite(rx) & np.isfinite(ry)
            sigma_bins, bin_index, _ = _sigma_by_bin(rx, ry, data.mag, finite, edges)
            sig = sigma_bins[bin_index]
            clip_sigma = np.maximum(clip * sig, clip_floor)
            good = finite & (np.abs(rx) < clip_sigma) & (np.abs(ry) < clip_sigma)
            s2 = good & (data.chip == 2)
            w = 1.0 / sig[s2]
            design = np.stack([cols["xc"][s2], cols["yc"][s2], np.ones(int(s2.sum()))], axis=1)
            new_joint = np.empty((2, 3))
            new_joint[0], *_ = np.linalg.lstsq(design * w[:, None], cols["px"][s2] * w,
                                               rcond=None)
            new_joint[1], *_ = np.linalg.lstsq(design * w[:, None], cols["py"][s2] * w,
                                               rcond=None)
            gx, gy = _grid_points(256)
            change = float(np.abs(
                (new_joint - joint) @ np.stack([gx, gy, np.ones_like(gx)])).max())
            # Anderson acceleration of the 6 terms (the alternation with the frames is slow).
            lin_x.append(joint.ravel())
            lin_f.append(new_joint.ravel())
            if accelerate and len(lin_x) >= 2:
                g = np.array(lin_f[-accelerate_memory - 1:]) - np.array(
                    lin_x[-accelerate_memory - 1:])
                f = np.array(lin_f[-accelerate_memory - 1:])
                gamma, *_ = np.linalg.lstsq(np.diff(g, axis=0).T, g[-1], rcond=1e-12)
                joint = (f[-1] - np.diff(f, axis=0).T @ gamma).reshape(2, 3)
            else:
                joint = new_joint
            frame_state["threshold"] = clip_sigma
            diag = IterationDiagnostics(
                it, "linear", float(np.percentile(np.abs(rx[good]), 68.27)),
                float(np.percentile(np.abs(ry[good]), 68.27)), int(good.sum()),
                int((finite & ~good).sum()), change, {c: int(refused[c].sum()) for c in chips},
                time.perf_counter() - t0, change)
            diagnostics.append(diag)
            log.info("self-calibration %s chip[2]->chip[1] iteration %d: rms %.4f/%.4f px, "
                     "change %.2e px", filt, it, diag.rms_x, diag.rms_y, change)
            if progress is not None:
                progress(diag)
            if change < tolerance:
                break
        lin = _linear_terms_from_affine(joint, scale, DX, DY)
    else:
        lin = lin0

    # ---- final pass: residuals, transforms, master ----
    cols, params = run_tasks(joint)
    key_x, key_y = ("f1x", "f1y") if joint is not None else ("xc", "yc")
    rx, ry = cols["px"] - cols[key_x], cols["py"] - cols[key_y]
    finite = np.isfinite(rx) & np.isfinite(ry)
    sigma_bins, bin_index, bin_n = _sigma_by_bin(rx, ry, data.mag, finite, edges)
    kept = use & finite & np.isfinite(cols["MX"])
    n_master = np.bincount(cols["key"][kept], minlength=cols["n_keys"])

    if reference is not None:
        scale = _reference_scale(data, cols, key_x, key_y, reference, lin, chips, min_stars)
        lin = LinearTerms(lin.dx, lin.dy, lin.A, lin.B, lin.C, lin.D, scale, DX, DY)

    prov_note = (f"self_calibrate: {data.n_exp} exposures, {data.x.size} measurements, "
                 f"{int(np.sum(n_master >= min_measurements))} stars")
    final = {}
    for c in chips:
        s = solutions[c]
        final[c] = s.replace(linear=lin, table_origin="fitted" if fit_tables else
                             s.table_origin,
                             provenance={"method": "self-calibration (Bellini et al. 2011, "
                                                   "Sects. 2-3, 5.1)",
                                         "initial": dict(s.provenance), "note": prov_note,
                                         "gauge": "a_1 = a_2 = 0; tables orthogonal to the "
                                                  "polynomial terms"})
    rows = []
    for e, p in enumerate(params):
        for key, prm in p.items():
            if prm is None:
                continue
            rot = float(np.rad2deg(np.arctan2(prm[3], prm[2])))
            rows.append((data.names[e], int(key) if key else 0, *map(float, prm), rot,
                         float(np.hypot(prm[2], prm[3]))))
    transforms = Table(rows=rows, names=("exposure", "chip", "tx", "ty", "p", "q",
                                         "rotation", "scale"))
    good_key = np.nonzero(n_master >= min_measurements)[0]
    key_star = good_key if joint is not None else good_key // 2
    master = Table({"star": data.star_ids[key_star], "X": master_x[good_key],
                    "Y": master_y[good_key], "n": n_master[good_key]})
    if joint is None:
        master["chip"] = (good_key % 2 + 1).astype(np.int8)
    residuals = Table({
        "exposure": np.asarray(data.names)[data.exp], "star": data.star_ids[data.star],
        "chip": data.chip, "x": data.x, "y": data.y, "mag": data.mag,
        "rx": cols["Xt"] - cols["MX"], "ry": cols["Yt"] - cols["MY"],
        "n": n_master[cols["key"]], "used": kept})
    sbm = Table({"mag_lo": edges[:-1], "mag_hi": edges[1:], "sigma": sigma_bins,
                 "n": bin_n})
    log.info("self-calibration %s done in %.1f s (%s)", filt, time.perf_counter() - t_start,
             "converged" if converged else "NOT converged")
    return CalibrationResult(final, diagnostics, converged, counts, refused, transforms,
                             master, residuals, sbm,
                             meta={"filter": filt, "seconds": time.perf_counter() - t_start})


def _register(data: _Data, solutions: dict[int, Solution], min_stars: int):
    """Chain each chip's exposures into the corrected frame of its first exposure.

    Checks that every exposure shares enough stars with the others (on the same chip) and
    gives first transformations for the geometry checks.
    """
    xc = np.empty_like(data.x)
    yc = np.empty_like(data.y)
    for c, sol in solutions.items():
        sel = data.chip == c
        dx, dy = evaluate_correction(sol, data.x[sel], data.y[sel])
        xc[sel], yc[sel] = data.x[sel] + dx, data.y[sel] + dy
    groups = [(e, c) for e in range(data.n_exp) for c in sorted(solutions)]
    rows = {}
    for e, c in groups:
        s = data.slices[e]
        idx = np.arange(s.start, s.stop)[data.chip[s] == c]
        if idx.size:
            rows[(e, c)] = idx
    if not rows:
        raise ValueError("no measurements")
    key = data.star * 2 + (data.chip - 1)  # each chip on its own
    mx = np.full(2 * data.n_stars, np.nan)
    my = np.full(2 * data.n_stars, np.nan)
    transforms = {}
    for chip in sorted(solutions):
        first = next((g for g in rows if g[1] == chip), None)
        if first is None:
            continue
        idx = rows[first]
        mx[key[idx]], my[key[idx]] = xc[idx], yc[idx]
        transforms[first] = np.array([0.0, 0.0, 1.0, 0.0])
    pending = [g for g in rows if g not in transforms]
    while pending:
        progress = False
        for g in list(pending):
            idx = rows[g]
            st = key[idx]
            have = np.isfinite(mx[st])
            if have.sum() < min_stars:
                continue
            p = _robust_fit(xc[idx], yc[idx], mx[st], my[st], have, min_stars, floor=0.05)
            if p is None:
                continue
            transforms[g] = p
            X, Y = _apply(p, xc[idx], yc[idx])
            new = ~have
            mx[st[new]], my[st[new]] = X[new], Y[new]
            pending.remove(g)
            progress = True
        if not progress:
            names = [f"{data.names[e]} chip {c}" for e, c in pending]
            raise DegeneracyError(f"{len(pending)} exposure chip(s) share fewer than "
                                  f"min_stars={min_stars} stars with the others: {names[:5]}")
    return mx, my, transforms


def _check_geometry(data, transforms, chips, min_roll, min_dither, fix_skew):
    roll_spread, spread = 0.0, 0.0
    for chip in chips:
        prm = np.array([p for (e, c), p in sorted(transforms.items()) if c == chip])
        if len(prm) < 2:
            continue
        ang = np.rad2deg(np.arctan2(prm[:, 3], prm[:, 2]))
        diff = np.abs((ang[:, None] - ang[None, :] + 90.0) % 180.0 - 90.0)
        roll_spread = max(roll_spread, float(diff.max()))
        cen = np.stack(_apply(prm.T, *POLY_CENTRE), axis=1)
        spread = max(spread, float(np.sqrt(((cen[:, None] - cen[None]) ** 2).sum(-1)).max()))
    if roll_spread < min_roll and not fix_skew:
        raise DegeneracyError(
            f"all exposures have the same roll angle to within {roll_spread:.2f} deg (modulo "
            f"180; need {min_roll} deg): the skew terms b_1, b_2 are degenerate with the "
            "per-exposure offsets. Add exposures at another roll angle, or pass "
            "fix_skew=True to hold b_1, b_2 at the initial values")
    if spread < min_dither:
        raise DegeneracyError(
            f"the pointings span only {spread:.1f} px (need {min_dither}): without large "
            "dithers the distortion is degenerate with the per-exposure transformations")


def _reference_scale(data, cols, key_x, key_y, reference, lin, chips, min_stars) -> float:
    """Mean scale of the exposures relative to a reference master frame (Sect. 5.2)."""
    ref_ids = np.asarray(reference["star"])
    order = np.argsort(ref_ids)
    ids = data.star_ids[data.star]
    pos = np.searchsorted(ref_ids[order], ids)
    pos = np.clip(pos, 0, ref_ids.size - 1)
    match = ref_ids[order][pos] == ids
    RX = np.where(match, np.asarray(reference["X"], dtype=float)[order][pos], np.nan)
    RY = np.where(match, np.asarray(reference["Y"], dtype=float)[order][pos], np.nan)
    scales = []
    for e, s in enumerate(data.slices):
        x, y = cols[key_x][s], cols[key_y][s]
        ok = np.isfinite(RX[s]) & np.isfinite(x)
        p = _robust_fit(x, y, RX[s], RY[s], ok, min_stars)
        if p is None:
            continue
        va = float(data.metas[e].get("vafactor", 1.0))
        scales.append(np.hypot(p[2], p[3]) / va)
    if not scales:
        raise ValueError("no exposure shares enough stars with the reference master frame")
    return float(np.mean(scales))


def filter_offset(pairs: Sequence[tuple[Table, Table]],
                  solutions: Mapping[int, Solution],
                  reference: Mapping[int, Solution], *, origin: str | int = "0",
                  clip: float = 3.0) -> tuple[float, float]:
    """Meta-frame offset ``(DX, DY)`` of a filter relative to a reference filter (Sect. 5.3).

    Parameters
    ----------
    pairs : sequence of (Table, Table)
        Consecutive exposures with no commanded offset between them: the first of each pair
        in this filter, the second in the reference filter; columns ``x, y, chip, star``
        (positions in the ``origin`` convention). Stars are matched by ``star``.
    solutions, reference : dict {chip: Solution}
        This filter's solution (its current ``DX, DY`` are the starting point) and the
        reference filter's.
    origin : {"0", "1", "paper"}
        Pixel convention of the catalogs.
    clip : float
        Differences beyond ``clip`` robust sigma from the median are ignored.

    Returns
    -------
    (float, float)
        ``DX, DY`` for this filter such that a star observed through both filters without a
        dither gets the same meta-frame position (paper convention), i.e. the current values
        plus the clipped mean difference reference - this over all pairs.
    """
    from ..distortion import chip_to_meta_model

    offset = to_paper_offset(origin)
    diffs = []

    def meta(table, sols):
        out = []
        for c in (1, 2):
            t = table[np.asarray(table["chip"]) == c]
            if not len(t) or c not in sols:
                continue
            x = np.asarray(t["x"], dtype=float) + offset
            y = np.asarray(t["y"], dtype=float) + offset
            dx, dy = evaluate_correction(sols[c], x, y)
            X, Y = chip_to_meta_model(sols[c])(x + dx, y + dy)
            out.append((np.asarray(t["star"]), X, Y))
        ids = np.concatenate([o[0] for o in out])
        return ids, np.concatenate([o[1] for o in out]), np.concatenate([o[2] for o in out])

    for this, ref in pairs:
        ia, Xa, Ya = meta(this, solutions)
        ib, Xb, Yb = meta(ref, reference)
        common, ka, kb = np.intersect1d(ia, ib, return_indices=True)
        if common.size:
            diffs.append(np.stack([Xb[kb] - Xa[ka], Yb[kb] - Ya[ka]], axis=1))
    if not diffs:
        raise ValueError("the exposure pairs share no stars")
    d = np.concatenate(diffs)
    med = np.median(d, axis=0)
    sig = 1.4826 * np.median(np.abs(d - med), axis=0)
    keep = np.all(np.abs(d - med) <= clip * np.maximum(sig, 1e-6), axis=1)
    shift = d[keep].mean(axis=0)
    lin = next(iter(solutions.values())).linear
    return float(lin.DX + shift[0]), float(lin.DY + shift[1])
