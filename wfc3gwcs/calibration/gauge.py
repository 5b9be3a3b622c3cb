"""The degeneracies of a self-calibrated solution and the gauge that removes them.

The solution has the released routine's form (paper convention, centre of pixel (1, 1) at
(0.5, 0.5)): the look-up table ``T`` at the raw position, then the polynomial ``P`` at the
table-corrected position::

    u = x + T(x),    xc = u + P(u),    u~ = (u - 2048)/2048,  v~ = (v - 1025)/1025.

A self-calibration compares each exposure with a master frame through a 4-parameter
conformal transformation (offset, rotation, scale). Any solution ``f`` and ``C o f``, with
``C`` a conformal map of the corrected frame, fit the data equally well, so four numbers per
chip are not constrained by the data. Because the polynomial is the *last* step,
``C o f`` is again of the released form with the **same table**:
``C(u + P(u)) = u + P'(u)``, ``P' = M P + (M - I)(u - c0)`` for ``C(z) = c0 + M (z - c0)``,
``M = [[1+p, -q], [q, 1+p]]``, ``c0 = (2048, 1025)``; i.e. ``(2048 p, -1025 q)`` is added to
``(a_1, a_2)``, ``(2048 q, 1025 p)`` to ``(b_1, b_2)``, and every coefficient is rotated and
scaled by ``M``. (In the paper-as-printed form ``xc = x + P(x) + T(x)`` the table had to be
rotated too; now the move is exact and the table is untouched.)

* the two **offsets**: the polynomial has no constant term (a constant of the corrected
  frame is dropped: it is a translation);
* **scale** and **rotation**: fixed by ``a_1 = a_2 = 0`` (the paper's choice); the remaining
  linear terms ``b_1`` (skew) and ``b_2`` (y/x aspect) are physical and are constrained only
  by exposures at different roll angles (a non-conformal linear term shifts each dithered
  exposure as a whole, which its offset absorbs; only a rotation between exposures not a
  multiple of 180 degrees exposes it).

The polynomial and the look-up table also overlap: a table can carry most of any smooth
function, including the polynomial's terms. The gauge used by this package ("canonical
gauge") is:

1. each table is orthogonal, over its grid points (unweighted, at the nodes' *raw*
   positions, where the table lives), to the 10 cubic monomials ``1, x~, y~, ..., y~^3``
   (:func:`~wfc3gwcs.models.polynomial.poly_basis`; which tables are orthogonal does not
   depend on the centre and scale of the basis). The projection is removed from the table
   and the polynomial is **refitted** (least squares over a 32-px grid of the chip) to the
   unchanged correction as a function of the *new* table-corrected position
   ``w = x + R(x)``: ``P'(w) ~ f(x) - w``. The table step comes first, so the projection
   cannot simply be added to the coefficients: ``P`` is evaluated at a position the table
   moves, and the cross term ``dP/du . Q`` (~1e-2 x the projection, i.e. up to ~1e-3 px
   for the released tables) has to go into ``P'`` as well -- the refit does that;
2. ``a_1 = a_2 = 0``, reached *exactly* by composing the whole correction with the conformal
   map that zeroes them (see above; the table is not touched).

:func:`normalise_gauge` maps any solution to this gauge. What it moves, for the bundled
released solutions (all 20): the tables' cubic projection, rms 0.005-0.015 px per table (up
to 0.09 px at a node), goes into the polynomial; the map changes only by what a bilinear
table cannot carry of a cubic -- see ``docs/calibration.md`` for the measured size (well
under 1e-3 px). A solution already in the gauge is returned unchanged (to ~1e-12 px).
"""

from __future__ import annotations

import numpy as np

from ..conventions import CHIP_SHAPE_XY, POLY_NORM
from ..models.lithographic import LithographicGrid
from ..models.polynomial import poly_basis
from ..solution import Solution
from .correction import Correction, evaluate_correction

__all__ = [
    "compare_corrections",
    "conformal_gauge",
    "evaluate_correction",
    "fit_affine_grid",
    "fit_similarity_grid",
    "normalise_gauge",
    "refit_polynomial",
    "remove_table_mean",
    "table_projection",
]

#: Spacing (pixels) of the grid on which :func:`normalise_gauge` refits the polynomial.
REFIT_STEP: int = 32


def table_projection(table: np.ndarray, grid: LithographicGrid
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Split ``table`` into its least-squares projection on the 10 basis functions.

    Returns ``(coefficients, remainder)``: ``coefficients`` (10,) in the order of
    :data:`~wfc3gwcs.models.polynomial.BASIS_POWERS` (nodes at their raw positions), and
    the table minus the projection (orthogonal to all 10 functions over the grid points,
    unweighted).
    """
    gy, gx = np.meshgrid(grid.y_nodes, grid.x_nodes, indexing="ij")
    basis = poly_basis(gx, gy)
    coeffs, *_ = np.linalg.lstsq(basis, np.ravel(table), rcond=None)
    remainder = np.ravel(table) - basis @ coeffs
    return coeffs, remainder.reshape(table.shape)


def refit_polynomial(solution: Solution, table_x: np.ndarray, table_y: np.ndarray, *,
                     step: int = REFIT_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Polynomial coefficients ``(a, b)`` that, with the tables ``table_x, table_y``, best
    reproduce ``solution``'s correction (least squares over a ``step``-px grid).

    The released form puts the polynomial at the table-corrected position, so a new table
    needs a new polynomial: ``P'(w) ~ f(x) - w`` with ``w = x + T'(x)`` and ``f`` the
    current corrected position. The fitted constant (a translation of the corrected frame,
    not constrained by any data) is dropped. Paper convention throughout.
    """
    gy, gx = np.mgrid[0.5:CHIP_SHAPE_XY[1]:step, 0.5:CHIP_SHAPE_XY[0]:step]
    gx, gy = gx.ravel(), gy.ravel()
    xc, yc = Correction(solution).corrected(gx, gy)
    new = Correction(solution.replace(table_x=table_x, table_y=table_y))
    wx, wy = new.table_corrected(gx, gy)
    basis = poly_basis(wx, wy)
    coef, *_ = np.linalg.lstsq(basis, np.stack([xc - wx, yc - wy], axis=1), rcond=None)
    return coef[1:, 0], coef[1:, 1]


def conformal_gauge(solution: Solution, *, keep_skew: tuple[float, float] | None = None
                    ) -> Solution:
    """Return ``C o solution`` with ``C`` the conformal map of the corrected frame that
    zeroes ``a_1, a_2`` (exact in the released form; tables untouched; see the module
    docstring). ``keep_skew``: as for :func:`normalise_gauge`."""
    a = np.asarray(solution.a, dtype=float)
    b = np.asarray(solution.b, dtype=float)
    # z -> c0 + M (z - c0), M = [[1+p, -q], [q, 1+p]], c0 = the polynomial's centre.
    nx, ny = POLY_NORM
    lhs = np.array([[a[0] + nx, -b[0]], [a[1], -(b[1] + ny)]])
    p, q = np.linalg.solve(lhs, [-a[0], -a[1]])
    a_new = (1 + p) * a - q * b
    b_new = q * a + (1 + p) * b
    a_new[0] += nx * p
    a_new[1] += -ny * q
    b_new[0] += nx * q
    b_new[1] += ny * p
    a_new[:2] = 0.0
    if keep_skew is not None:
        b_new[0], b_new[1] = keep_skew
    return solution.replace(a=tuple(map(float, a_new)), b=tuple(map(float, b_new)))


def remove_table_mean(solution: Solution) -> Solution:
    """Return the solution whose tables have zero mean over their nodes, exactly equivalent
    up to a translation of the corrected frame (which every exposure's offset absorbs).

    With ``c`` the tables' node means: ``T' = T - c`` and ``P'(w) = P(w + c) - P(c)`` (a
    shifted cubic is a cubic with the same normalisation), so that the corrected position
    becomes ``x_c - c + P(c)`` at every raw position. Paper convention, pixels.
    """
    cx, cy = float(np.mean(solution.table_x)), float(np.mean(solution.table_y))
    if cx == 0.0 and cy == 0.0:
        return solution
    # P' sampled on a grid and refitted: exact (to rounding), P' is a cubic without constant.
    gx, gy = np.meshgrid(np.linspace(0.0, CHIP_SHAPE_XY[0], 7),
                         np.linspace(0.0, CHIP_SHAPE_XY[1], 7))
    gx, gy = gx.ravel(), gy.ravel()
    shifted = poly_basis(gx + cx, gy + cy)[:, 1:]
    at_c = poly_basis(np.array([2048.0 + cx]), np.array([1025.0 + cy]))[:, 1:]
    design = poly_basis(gx, gy)[:, 1:]
    out = []
    for coeffs in (solution.a, solution.b):
        c = np.asarray(coeffs, dtype=float)
        target = shifted @ c - (at_c @ c)[0]
        fit, *_ = np.linalg.lstsq(design, target, rcond=None)
        out.append(tuple(map(float, fit)))
    return solution.replace(a=out[0], b=out[1], table_x=solution.table_x - cx,
                            table_y=solution.table_y - cy)


def normalise_gauge(solution: Solution, *, keep_skew: tuple[float, float] | None = None
                    ) -> Solution:
    """Return the equivalent solution in the canonical gauge (see the module docstring).

    Parameters
    ----------
    solution : Solution
        Any solution; positions in the paper's convention.
    keep_skew : (float, float), optional
        If given, ``(b_1, b_2)`` are set to these values afterwards (used when the data cannot
        constrain them, e.g. a single roll angle).

    Returns
    -------
    Solution
        Same filter, chip, linear terms, origin and provenance; tables orthogonal to the
        cubics, polynomial refitted to the same correction (see the module docstring for
        what that moves), then :func:`conformal_gauge` (exact; tables untouched).
    """
    grid = LithographicGrid.for_chip(solution.chip)
    _, tx = table_projection(solution.table_x, grid)
    _, ty = table_projection(solution.table_y, grid)
    a, b = refit_polynomial(solution, tx, ty)
    moved = solution.replace(a=tuple(map(float, a)), b=tuple(map(float, b)), table_x=tx,
                             table_y=ty)
    return conformal_gauge(moved, keep_skew=keep_skew)


def fit_similarity_grid(x: np.ndarray, y: np.ndarray, X: np.ndarray, Y: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares conformal map ``(x, y) -> (X, Y)``; return params and residuals.

    Returns ``(params, rx, ry)`` with ``params = (tx, ty, p, q)`` such that
    ``X ~ tx + p x - q y`` and ``Y ~ ty + q x + p y``, and the residuals ``X - model``.
    """
    x, y, X, Y = (np.ravel(v).astype(float) for v in (x, y, X, Y))
    mx, my, mX, mY = x.mean(), y.mean(), X.mean(), Y.mean()
    u, v, U, V = x - mx, y - my, X - mX, Y - mY
    den = np.sum(u * u + v * v)
    p = np.sum(u * U + v * V) / den
    q = np.sum(u * V - v * U) / den
    rx = U - (p * u - q * v)
    ry = V - (q * u + p * v)
    tx = mX - (p * mx - q * my)
    ty = mY - (q * mx + p * my)
    return np.array([tx, ty, p, q]), rx, ry


def fit_affine_grid(x: np.ndarray, y: np.ndarray, X: np.ndarray, Y: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares affine map ``(x, y) -> (X, Y)``; return the 2x3 matrix and residuals."""
    x, y, X, Y = (np.ravel(v).astype(float) for v in (x, y, X, Y))
    design = np.stack([x - x.mean(), y - y.mean(), np.ones_like(x)], axis=1)
    cx, *_ = np.linalg.lstsq(design, X, rcond=None)
    cy, *_ = np.linalg.lstsq(design, Y, rcond=None)
    return np.stack([cx, cy]), X - design @ cx, Y - design @ cy


def compare_corrections(first: Solution | list[Solution], second: Solution | list[Solution],
                        *, step: int = 32, meta: bool = False,
                        remove: str = "conformal") -> dict[str, float]:
    """Compare two solutions over the chip(s) after removing the best-fit conformal map.

    Parameters
    ----------
    first, second : Solution or list of Solution
        Solutions to compare (same chips, in the same order).
    step : int
        Grid spacing in pixels of the comparison grid (pixel centres, paper convention).
    meta : bool
        If False (default), compare each chip's corrected frame ``raw + correction`` and
        remove one conformal map *per chip*; if True, compare the full meta-frame positions
        (with the chip[2]-to-chip[1] and meta linear terms) and remove *one* conformal map
        common to all chips.
    remove : {"conformal", "affine"}
        The map removed before comparing (per chip, or common with ``meta``): the 4-parameter
        conformal map the self-calibration cannot constrain (default), or a general affine
        map (6 parameters; e.g. to ignore skew that a solution keeps in its chip[2]-to-chip[1]
        terms instead of its polynomial).

    Returns
    -------
    dict
        ``rms_x, rms_y, max_x, max_y`` (pixels) of the difference, and per chip
        ``rms_x_chip{n}``, ``rms_y_chip{n}`` when several chips are compared.
    """
    from ..distortion import chip_to_meta_model

    if remove not in ("conformal", "affine"):
        raise ValueError(f"remove must be 'conformal' or 'affine', got {remove!r}")
    fitter = fit_similarity_grid if remove == "conformal" else fit_affine_grid
    firsts = [first] if isinstance(first, Solution) else list(first)
    seconds = [second] if isinstance(second, Solution) else list(second)
    if len(firsts) != len(seconds):
        raise ValueError("first and second must hold the same number of solutions")
    gy, gx = np.mgrid[0.5:CHIP_SHAPE_XY[1]:step, 0.5:CHIP_SHAPE_XY[0]:step]
    gx, gy = gx.ravel(), gy.ravel()
    pos = []
    for s1, s2 in zip(firsts, seconds, strict=True):
        if s1.chip != s2.chip:
            raise ValueError("chips differ")
        pair = []
        for s in (s1, s2):
            dx, dy = evaluate_correction(s, gx, gy)
            xc, yc = gx + dx, gy + dy
            if meta:
                xc, yc = chip_to_meta_model(s)(xc, yc)
            pair.append((xc, yc))
        pos.append((s1.chip, pair))
    out: dict[str, float] = {}
    if meta:
        x1 = np.concatenate([p[1][0][0] for p in pos])
        y1 = np.concatenate([p[1][0][1] for p in pos])
        x2 = np.concatenate([p[1][1][0] for p in pos])
        y2 = np.concatenate([p[1][1][1] for p in pos])
        _, rx, ry = fitter(x2, y2, x1, y1)
        chunks = np.cumsum([0] + [p[1][0][0].size for p in pos])
        per_chip = [(c, rx[chunks[i]:chunks[i + 1]], ry[chunks[i]:chunks[i + 1]])
                    for i, (c, _) in enumerate(pos)]
    else:
        per_chip = []
        for chip, ((x1, y1), (x2, y2)) in pos:
            _, rx, ry = fitter(x2, y2, x1, y1)
            per_chip.append((chip, rx, ry))
    allx = np.concatenate([r[1] for r in per_chip])
    ally = np.concatenate([r[2] for r in per_chip])
    out.update(rms_x=float(np.sqrt(np.mean(allx**2))), rms_y=float(np.sqrt(np.mean(ally**2))),
               max_x=float(np.abs(allx).max()), max_y=float(np.abs(ally).max()))
    for chip, rx, ry in per_chip:
        out[f"rms_x_chip{chip}"] = float(np.sqrt(np.mean(rx**2)))
        out[f"rms_y_chip{chip}"] = float(np.sqrt(np.mean(ry**2)))
    return out
