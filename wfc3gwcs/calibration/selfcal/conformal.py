"""Conformal (4-parameter) transformations and the first registration of the exposures.

A conformal map ``(tx, ty, p, q)`` sends ``(x, y)`` to ``X = tx + p x - q y``,
``Y = ty + q x + p y`` (offset, rotation and scale; positions in the paper's convention).
"""

from __future__ import annotations

import numpy as np

from ...conventions import POLY_CENTRE
from ..correction import Correction
from .inputs import Measurements
from .result import DegeneracyError

__all__ = ["apply", "apply_inverse", "check_geometry", "fit_conformal", "register",
           "robust_fit"]


def fit_conformal(x, y, X, Y, w) -> np.ndarray:
    """Weighted least-squares conformal map ``(x, y) -> (X, Y)``: ``(tx, ty, p, q)``."""
    sw = w.sum()
    mx, my, mX, mY = (np.sum(w * v) / sw for v in (x, y, X, Y))
    u, v, U, V = x - mx, y - my, X - mX, Y - mY
    den = np.sum(w * (u * u + v * v))
    p = np.sum(w * (u * U + v * V)) / den
    q = np.sum(w * (u * V - v * U)) / den
    return np.array([mX - (p * mx - q * my), mY - (q * mx + p * my), p, q])


def apply(params, x, y):
    """``(X, Y)`` of the conformal map ``params`` (arrays of maps broadcast)."""
    tx, ty, p, q = params
    return tx + p * x - q * y, ty + q * x + p * y


def apply_inverse(params, X, Y):
    """``(x, y)`` with ``apply(params, x, y) = (X, Y)``."""
    tx, ty, p, q = params
    det = p * p + q * q
    u, v = X - tx, Y - ty
    return (p * u + q * v) / det, (-q * u + p * v) / det


def robust_fit(x, y, X, Y, use, min_stars: int, floor: float = 0.01):
    """Conformal fit with 3 rounds of clipping at max(4 robust sigma, 4 floor); None if
    fewer than ``min_stars`` usable pairs."""
    ok = use & np.isfinite(X) & np.isfinite(Y)
    if ok.sum() < min_stars:
        return None
    for _ in range(3):
        params = fit_conformal(x[ok], y[ok], X[ok], Y[ok], np.ones(int(ok.sum())))
        mx, my = apply(params, x, y)
        r = np.hypot(mx - X, my - Y)
        sig = np.median(r[ok]) / 1.1774  # median of a 2-D Rayleigh = 1.1774 sigma
        keep = ok & (r < 4 * max(sig, floor))
        if keep.sum() < min_stars:
            break
        ok = keep
    return params


def register(data: Measurements, solutions, min_stars: int) -> dict[tuple[int, int], np.ndarray]:
    """Chain each chip's exposures into the corrected frame of its first exposure.

    Checks that every exposure shares enough stars with the others (on the same chip) and
    returns first transformations ``{(exposure, chip): params}`` for the geometry checks.
    """
    xc = np.empty_like(data.x)
    yc = np.empty_like(data.y)
    for c, sol in solutions.items():
        sel = data.chip == c
        xc[sel], yc[sel] = Correction(sol).corrected(data.x[sel], data.y[sel])
    rows = {}
    for e in range(data.n_exp):
        s = data.slices[e]
        for c in sorted(solutions):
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
            p = robust_fit(xc[idx], yc[idx], mx[st], my[st], have, min_stars, floor=0.05)
            if p is None:
                continue
            transforms[g] = p
            X, Y = apply(p, xc[idx], yc[idx])
            new = ~have
            mx[st[new]], my[st[new]] = X[new], Y[new]
            pending.remove(g)
            progress = True
        if not progress:
            names = [f"{data.names[e]} chip {c}" for e, c in pending]
            raise DegeneracyError(f"{len(pending)} exposure chip(s) share fewer than "
                                  f"min_stars={min_stars} stars with the others: {names[:5]}")
    return transforms


def check_geometry(transforms, chips, min_roll: float, min_dither: float,
                   fix_skew: bool) -> None:
    """Raise :class:`DegeneracyError` if the rolls or the pointings are too alike."""
    roll_spread, spread = 0.0, 0.0
    for chip in chips:
        prm = np.array([p for (e, c), p in sorted(transforms.items()) if c == chip])
        if len(prm) < 2:
            continue
        ang = np.rad2deg(np.arctan2(prm[:, 3], prm[:, 2]))
        diff = np.abs((ang[:, None] - ang[None, :] + 90.0) % 180.0 - 90.0)
        roll_spread = max(roll_spread, float(diff.max()))
        cen = np.stack(apply(prm.T, *POLY_CENTRE), axis=1)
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
