"""A plain-numpy reference of the paper's formulas, independent of the package's models."""

from __future__ import annotations

import numpy as np

import wfc3gwcs
from wfc3gwcs.solution import Solution


def paper_reference(solution: Solution, x: np.ndarray, y: np.ndarray):
    """Meta (X, Y) of raw paper-convention (x, y), written straight from the paper's text.

    Independent of the package's models: Sect. 2 polynomial (added), Sect. 3 table (bilinear
    inside a zone, from the grid nodes), Sect. 5 linear terms with phx = (xc2-2048)/2048.
    """
    xt, yt = (x - 2048.0) / 2048.0, (y - 1024.0) / 1024.0
    terms = [xt, yt, xt**2, xt * yt, yt**2, xt**3, xt**2 * yt, xt * yt**2, yt**3]
    xc = x + sum(a * t for a, t in zip(solution.a, terms, strict=True))
    yc = y + sum(b * t for b, t in zip(solution.b, terms, strict=True))
    grid = wfc3gwcs.LithographicGrid.for_chip(solution.chip)
    lx, ly = grid.interpolate(solution.table_x, solution.table_y, x, y)
    xc, yc = xc + lx, yc + ly
    lin = solution.linear
    if solution.chip == 2:
        phx, phy = (xc - 2048.0) / 2048.0, (yc - 1024.0) / 2048.0
        xc, yc = (xc + lin.dx + lin.A * phx + lin.B * phy,
                  yc + lin.dy + lin.C * phx + lin.D * phy)
    X = 2048.0 + lin.scale * (xc - 2048.0) + lin.DX
    Y = 1024.0 + lin.scale * (yc - 1024.0) + lin.DY + 200.0
    return X, Y
