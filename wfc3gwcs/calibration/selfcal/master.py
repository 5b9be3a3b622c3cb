"""The master frame: exact conformal transformations of every exposure and the master
positions, solved together (Sect. 2 of the paper, after Anderson & King 2003).

Alternating transformations and means converges very slowly; instead one linear
least-squares problem is solved in which the master positions are eliminated analytically
(:func:`solve_frames`). Positions in the paper's convention.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..correction import Correction
from .conformal import apply, apply_inverse
from .inputs import Measurements

__all__ = ["FrameFit", "MasterFrame", "correct_exposure", "solve_frames"]


def correct_exposure(x, y, chip, solutions, joint_linear):
    """Per-exposure task: corrected positions of its stars (paper convention).

    Returns ``(xc, yc, f1x, f1y)``: each chip's corrected frame, and the same with chip[2]
    mapped into chip[1]'s frame by ``joint_linear`` (2x3 affine) when given.
    """
    xc = np.empty_like(x)
    yc = np.empty_like(y)
    for c, sol in solutions.items():
        sel = chip == c
        if sel.any():
            xc[sel], yc[sel] = Correction(sol).corrected(x[sel], y[sel])
    if joint_linear is None:
        return xc, yc, xc, yc
    f1x, f1y = xc.copy(), yc.copy()
    s2 = chip == 2
    m = joint_linear
    f1x[s2] = m[0, 0] * xc[s2] + m[0, 1] * yc[s2] + m[0, 2]
    f1y[s2] = m[1, 0] * xc[s2] + m[1, 1] * yc[s2] + m[1, 2]
    return xc, yc, f1x, f1y


def solve_frames(fx, fy, group, star, w, n_groups, n_stars, g0s, min_measurements):
    """Exact least-squares conformal transformations and master positions.

    Minimises ``sum_i w_i |T_g(i)(f_i) - M_s(i)|^2`` over the 4 parameters of every group's
    conformal map ``T_g`` and the master positions ``M_s``, with ``T_g`` the identity for
    each reference group in ``g0s`` (one per independent sub-problem: the master frame is
    that group's frame). The master positions are eliminated analytically (they are
    weighted means), leaving a dense ``4 (G - 1)`` normal system. Returns
    ``(params (G, 4), MX, MY)``; stars with fewer than ``min_measurements`` weighted
    measurements get NaN.
    """
    from scipy import sparse

    n_star_w = np.bincount(star, weights=(w > 0).astype(float), minlength=n_stars)
    w = np.where(n_star_w[star] >= min_measurements, w, 0.0)
    W = np.bincount(star, weights=w, minlength=n_stars)
    n = fx.size
    ones = np.ones(n)
    shape = (n, 4 * n_groups)
    rows = np.repeat(np.arange(n), 3)
    jx = sparse.csr_matrix((np.stack([ones, fx, -fy], axis=1).ravel(),
                            (rows, np.stack([4 * group, 4 * group + 2, 4 * group + 3],
                                            axis=1).ravel())), shape=shape)
    jy = sparse.csr_matrix((np.stack([ones, fy, fx], axis=1).ravel(),
                            (rows, np.stack([4 * group + 1, 4 * group + 2, 4 * group + 3],
                                            axis=1).ravel())), shape=shape)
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
    X, Y = apply(params[group].T, fx, fy)
    with np.errstate(invalid="ignore", divide="ignore"):
        MX = np.bincount(star, weights=w * np.nan_to_num(X), minlength=n_stars) / W
        MY = np.bincount(star, weights=w * np.nan_to_num(Y), minlength=n_stars) / W
    nu = np.bincount(star, weights=(w > 0).astype(float), minlength=n_stars)
    bad = nu < min_measurements
    MX[bad] = np.nan
    MY[bad] = np.nan
    return params, MX, MY


@dataclass(frozen=True)
class FrameFit:
    """One solve of the master frame.

    ``xc, yc``: each chip's corrected positions; ``fx, fy``: the positions that were
    registered (``xc, yc``, or chip[2] mapped into chip[1] in the joint frame); ``X, Y``:
    transformed into the master frame; ``master_x, master_y`` per key and ``MX, MY`` per
    measurement; ``px, py``: the master positions brought back into each exposure's frame;
    ``key``: the master entry of each measurement; ``transforms``: per exposure
    ``{chip (0 in the joint frame): params or None}``.
    """

    xc: np.ndarray
    yc: np.ndarray
    fx: np.ndarray
    fy: np.ndarray
    X: np.ndarray
    Y: np.ndarray
    px: np.ndarray
    py: np.ndarray
    key: np.ndarray
    master_x: np.ndarray
    master_y: np.ndarray
    transforms: list[dict]
    joint: bool

    @property
    def MX(self) -> np.ndarray:
        return self.master_x[self.key]

    @property
    def MY(self) -> np.ndarray:
        return self.master_y[self.key]

    @property
    def residuals(self) -> tuple[np.ndarray, np.ndarray]:
        """``predicted - registered`` in each exposure's frame, pixels: the correction
        still needed at each measurement."""
        return self.px - self.fx, self.py - self.fy


class MasterFrame:
    """Master frame of the measurements, with its outlier mask carried between solves.

    Parameters
    ----------
    data : Measurements
    chips : list of int
    min_measurements : int
        Stars measured fewer times (after clipping) get no master position.
    clip_floor : float
        Lowest outlier threshold, pixels.
    mapper : callable
        Where the per-exposure corrections run (:mod:`~wfc3gwcs.calibration.executor`).
    """

    def __init__(self, data: Measurements, chips, min_measurements: int, clip_floor: float,
                 mapper):
        self.data = data
        self.chips = list(chips)
        self.min_measurements = min_measurements
        self.clip_floor = clip_floor
        self.mapper = mapper
        self.use = np.ones(data.x.size, dtype=bool)
        self.threshold: np.ndarray | float | None = None

    def fit(self, solutions, joint: np.ndarray | None = None) -> FrameFit:
        """Correct every exposure with ``solutions`` and solve the frame: each chip on its
        own (``joint=None``, Sect. 2), or both chips in one frame, chip[2] through the
        2x3 affine ``joint``."""
        d = self.data
        args = [(d.x[s], d.y[s], d.chip[s], solutions, joint) for s in d.slices]
        results = self.mapper(correct_exposure, args)
        xc, yc, f1x, f1y = (np.concatenate([r[k] for r in results]) for k in range(4))
        if joint is None:
            fx, fy, group, n_groups = xc, yc, d.exp * 2 + (d.chip - 1), 2 * d.n_exp
            key, n_keys = d.star * 2 + (d.chip - 1), 2 * d.n_stars
            g0s = sorted({int(group[np.argmax(d.chip == c)]) for c in self.chips})
        else:
            fx, fy, group, n_groups = f1x, f1y, d.exp.astype(np.int64), d.n_exp
            key, n_keys = d.star, d.n_stars
            g0s = [int(d.exp[0])]
        w = np.ones(fx.size)
        threshold = self.threshold
        for _ in range(2 if threshold is None else 1):
            if threshold is not None:
                w = self.use.astype(float)
            params, master_x, master_y = solve_frames(
                fx, fy, group, key, w, n_groups, n_keys, g0s, self.min_measurements)
            X, Y = apply(params[group].T, fx, fy)
            r = np.maximum(np.abs(X - master_x[key]), np.abs(Y - master_y[key]))
            thr = 5 * 1.4826 * np.nanmedian(r) if threshold is None else threshold
            with np.errstate(invalid="ignore"):
                self.use = r < np.maximum(thr, self.clip_floor)
            threshold = thr
        self.threshold = threshold
        px, py = apply_inverse(params[group].T, master_x[key], master_y[key])
        per_exp = []
        for e in range(d.n_exp):
            if joint is None:
                per_exp.append({c: (None if np.isnan(params[2 * e + c - 1]).any()
                                    else params[2 * e + c - 1]) for c in self.chips})
            else:
                per_exp.append({0: None if np.isnan(params[e]).any() else params[e]})
        return FrameFit(xc, yc, fx, fy, X, Y, px, py, key, master_x, master_y, per_exp,
                        joint is not None)
