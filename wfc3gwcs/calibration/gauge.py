"""The degeneracies of a self-calibrated solution and the gauge that removes them.

A self-calibration compares each exposure with a master frame through a 4-parameter
conformal transformation (offset, rotation, scale). Any solution ``f`` and ``C o f``, with
``C`` a conformal map of the corrected frame, fit the data equally well, so four numbers per
chip are not constrained by the data:

* the two **offsets**: the polynomial has no constant term, the table's mean is free;
* **scale** and **rotation**: in normalised coordinates a conformal perturbation
  ``dx = s (x - 2048) - r (y - 1024)``, ``dy = r (x - 2048) + s (y - 1024)`` adds
  ``(2048 s, -1024 r)`` to ``(a_1, a_2)`` and ``(2048 r, 1024 s)`` to ``(b_1, b_2)``.
  Fixing ``a_1 = a_2 = 0`` (the paper's choice) fixes ``s`` and ``r``; the remaining linear
  terms ``b_1`` (skew) and ``b_2`` (y/x aspect) are physical and are constrained only by
  exposures at different roll angles (a non-conformal linear term shifts each dithered
  exposure as a whole, which its offset absorbs; only a rotation between exposures not a
  multiple of 180 degrees exposes it).

The polynomial and the look-up table also overlap: a table can carry any smooth function,
including the polynomial's terms. The gauge used by this package ("canonical gauge") is:

1. each table is orthogonal, over its grid points (unweighted), to the 10 functions
   ``1, x~, y~, x~^2, x~y~, y~^2, x~^3, x~^2y~, x~y~^2, y~^3``; the projection is moved into
   the polynomial and the constant dropped (an offset);
2. ``a_1 = a_2 = 0``, reached *exactly* by composing the whole correction with the conformal
   map that zeroes them (which also rescales and rotates all other coefficients and the
   table values by the same tiny amount).

:func:`normalise_gauge` maps any solution to this gauge without changing its fit to any
self-calibration data set. All positions are in the paper's convention (centre of pixel
(1, 1) at (0.5, 0.5)).
"""

from __future__ import annotations

import numpy as np

from ..conventions import CHIP_SHAPE_XY, POLY_CENTRE, POLY_NORM
from ..models.lithographic import LithographicGrid
from ..solution import Solution

__all__ = [
    "BASIS_POWERS",
    "compare_corrections",
    "evaluate_correction",
    "fit_affine_grid",
    "fit_similarity_grid",
    "normalise_gauge",
    "poly_basis",
    "table_projection",
]

#: Powers (i, j) of x~^i y~^j: index 0 is the constant, 1..9 the Table A terms w = 1..9.
BASIS_POWERS: tuple[tuple[int, int], ...] = (
    (0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3),
)


def poly_basis(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Return the 10 basis functions at raw ``(x, y)`` (paper convention), shape ``(n, 10)``.

    Column 0 is the constant, columns 1..9 the Table A terms w = 1..9 of
    x~ = (x - 2048)/2048, y~ = (y - 1024)/1024.
    """
    (cx, cy), (nx, ny) = POLY_CENTRE, POLY_NORM
    u = (np.ravel(x) - cx) / nx
    v = (np.ravel(y) - cy) / ny
    out = np.empty((u.size, len(BASIS_POWERS)))
    out[:, 0] = 1.0
    out[:, 1] = u
    out[:, 2] = v
    np.multiply(u, u, out=out[:, 3])
    np.multiply(u, v, out=out[:, 4])
    np.multiply(v, v, out=out[:, 5])
    np.multiply(out[:, 3], u, out=out[:, 6])
    np.multiply(out[:, 3], v, out=out[:, 7])
    np.multiply(out[:, 5], u, out=out[:, 8])
    np.multiply(out[:, 5], v, out=out[:, 9])
    return out


def evaluate_correction(solution: Solution, x: np.ndarray, y: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Return the correction ``(dx, dy)`` = polynomial + table at raw ``(x, y)``.

    Fast, array-only evaluation of :func:`wfc3gwcs.distortion.correction_model` minus the
    identity; ``x, y`` and the result in the paper's convention, pixels. No bounds checks.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    basis = poly_basis(x, y)[:, 1:]
    dx = basis @ np.asarray(solution.a) if x.size else np.zeros(0)
    dy = basis @ np.asarray(solution.b) if x.size else np.zeros(0)
    if solution.table_x.any() or solution.table_y.any():
        grid = LithographicGrid.for_chip(solution.chip)
        tx, ty = grid.interpolate(solution.table_x, solution.table_y, x.ravel(), y.ravel())
        dx = dx + tx
        dy = dy + ty
    return dx.reshape(x.shape), dy.reshape(x.shape)


def table_projection(table: np.ndarray, grid: LithographicGrid
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Split ``table`` into its least-squares projection on the 10 basis functions.

    Returns ``(coefficients, remainder)``: ``coefficients`` (10,) in the order of
    :data:`BASIS_POWERS`, and the table minus the projection (orthogonal to all 10 functions
    over the grid points, unweighted).
    """
    gy, gx = np.meshgrid(grid.y_nodes, grid.x_nodes, indexing="ij")
    basis = poly_basis(gx, gy)
    coeffs, *_ = np.linalg.lstsq(basis, np.ravel(table), rcond=None)
    remainder = np.ravel(table) - basis @ coeffs
    return coeffs, remainder.reshape(table.shape)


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
        Same filter, chip, linear terms, origin and provenance; the correction differs from
        the input's by a conformal map (plus the tiny bilinear-interpolation error of the
        polynomial part moved out of the table).
    """
    grid = LithographicGrid.for_chip(solution.chip)
    cx_, tx = table_projection(solution.table_x, grid)
    cy_, ty = table_projection(solution.table_y, grid)
    a = np.asarray(solution.a, dtype=float) + cx_[1:]
    b = np.asarray(solution.b, dtype=float) + cy_[1:]
    # Conformal map z -> c0 + M (z - c0), M = [[1+p, -q], [q, 1+p]], that zeroes a_1, a_2.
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
    tx_new = (1 + p) * tx - q * ty
    ty_new = q * tx + (1 + p) * ty
    if keep_skew is not None:
        b_new[0], b_new[1] = keep_skew
    return solution.replace(a=tuple(a_new), b=tuple(b_new), table_x=tx_new, table_y=ty_new)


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
