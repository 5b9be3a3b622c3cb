"""An independent plain-numpy transcription of the authors' released routine (the oracle).

Written from the issue's description of the routine, not from the package's models: it
reads the bundled data file directly and does every step with numpy, point by point
rules included. Positions in the paper's convention (centre of pixel (1, 1) at (0.5, 0.5)).
"""

from __future__ import annotations

import json
from importlib import resources

import numpy as np

DATA = json.loads(resources.files("wfc3gwcs").joinpath(
    "data/bellini2011_released.json").read_text())
X_LINES = np.array([23.5 + 675.0 * k for k in range(7)])
Y_LINE = {1: 911.0, 2: 1140.0}


def _axis_interp(nodes: np.ndarray, v: np.ndarray, lo_index: np.ndarray,
                 hi_index: np.ndarray):
    """Indices (i0, i1) and weight inside the node range [lo_index, hi_index] of each v."""
    i0 = np.empty(v.shape, dtype=int)
    for k in range(v.size):
        seg = nodes[lo_index[k]:hi_index[k] + 1]
        j = int(np.searchsorted(seg, v[k], side="right")) - 1
        i0[k] = lo_index[k] + min(max(j, 0), max(len(seg) - 2, 0))
    i1 = np.minimum(i0 + 1, hi_index)
    span = nodes[i1] - nodes[i0]
    w = np.where(span > 0, (v - nodes[i0]) / np.where(span > 0, span, 1.0), 0.0)
    return i0, i1, w


def released_table(filter: str, chip: int, x: np.ndarray, y: np.ndarray, tables=None):
    """Look-up-table values (dxt, dyt) at raw (x, y) by the released rules."""
    x, y = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(y, float))
    xn = np.array(DATA["x_nodes"])
    yn = np.array(DATA["y_nodes"][str(chip)], dtype=float)
    if tables is None:
        t = DATA["tables"][filter][str(chip)]
        tx, ty = np.array(t["dx"]), np.array(t["dy"])
    else:
        tx, ty = tables
    # x: segments between lines, a point on a line belongs to the segment on its right;
    # strips use the edge column only.
    seg = np.searchsorted(X_LINES, x, side="right")  # 0 = left strip, 7 = right strip
    xlo = np.where(seg == 0, 0, np.where(seg == 7, 37, 1 + 6 * (seg - 1)))
    xhi = np.where(seg == 0, 0, np.where(seg == 7, 37, 6 + 6 * (seg - 1)))
    # y: a point on the line belongs to the zone below
    below = y <= Y_LINE[chip]
    n_lo = 8 if chip == 1 else 10
    ylo = np.where(below, 0, n_lo)
    yhi = np.where(below, n_lo - 1, 17)
    i0, i1, wx = _axis_interp(xn, x, xlo, xhi)
    j0, j1, wy = _axis_interp(yn, y, ylo, yhi)
    out = []
    for t in (tx, ty):
        bottom = t[j0, i0] * (1 - wx) + t[j0, i1] * wx
        top = t[j1, i0] * (1 - wx) + t[j1, i1] * wx
        out.append(bottom * (1 - wy) + top * wy)
    return out[0], out[1]


def released_meta(filter: str, chip: int, x, y, *, poly=None, meta=None, tables=None):
    """Meta (X, Y) of raw (x, y) by the released routine (float64)."""
    x, y = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(y, float))
    dxt, dyt = released_table(filter, chip, x, y, tables)
    p = DATA["poly"][filter][str(chip)] if poly is None else poly
    m = DATA["meta"][filter] if meta is None else meta
    xr, yr = x + dxt, y + dyt
    u, v = (xr - 2048.0) / 2048.0, (yr - 1025.0) / 1025.0
    terms = [u, v, u**2, u * v, v**2, u**3, u**2 * v, u * v**2, v**3]
    xc = xr + sum(a * t for a, t in zip(p["a"], terms, strict=True))
    yc = yr + sum(b * t for b, t in zip(p["b"], terms, strict=True))
    if chip == 2:
        phx, phy = (xc - 2048.0) / 2048.0, (yc - 1024.0) / 2048.0
        xc, yc = (xc + m["dx"] + m["A"] * phx + m["B"] * phy,
                  yc + m["dy"] + m["C"] * phx + m["D"] * phy)
    X = 2048.0 + (xc + m["DX"] - 2048.0) / m["SCALE"]
    Y = 2048.0 + (yc + m["DY"] - 2048.0) / m["SCALE"] + 200.0
    return X, Y


def line_points(chip: int, offsets=(0.0, 1e-3, -1e-3, 0.01, -0.01)):
    """Raw points on and within 0.01 px of every lithographic line (paper convention)."""
    rng = np.random.default_rng(7)
    xs, ys = [], []
    for line in X_LINES:
        for d in offsets:
            ys.append(rng.uniform(0, 2051, 8))
            xs.append(np.full(8, line + d))
    for d in offsets:
        xs.append(rng.uniform(0, 4096, 30))
        ys.append(np.full(30, Y_LINE[chip] + d))
    return np.concatenate(xs), np.concatenate(ys)
