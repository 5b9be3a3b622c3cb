"""What the portable writer and reader share: the tree key, the format, the off-chip mask
names and the half-open zone grids of a look-up table written as ``Tabular2D`` models.

A leaf of the portable form: :mod:`~wfc3gwcs.asdf.portable_write` builds the standard
models from these definitions, :mod:`~wfc3gwcs.asdf.portable_read` recognises them by the
same definitions; neither imports the other.
"""

from __future__ import annotations

import numpy as np
from astropy.modeling import CompoundModel, Model

from ..models.lithographic import LithographicGrid

__all__ = ["FORMAT", "MASK_NAN", "MASK_RAISES", "PORTABLE_KEY", "axis_zones", "compose"]

PORTABLE_KEY: str = "wfc3gwcs_portable"
#: Version of the portable layout (plain metadata, not a tag).
FORMAT: str = "wfc3gwcs-portable-1.0.0"
#: Distance (pixels) from a lithographic line beyond which the portable inverse is promised.
#: Name of the off-chip term of a table whose exact chain raised off the chip
#: (``bounds_error=True``), and of one that gave NaN.
MASK_RAISES: str = "off_chip_nan_package_raises"
MASK_NAN: str = "off_chip_nan"


def axis_zones(grid: LithographicGrid, axis: str, margin: float) -> list[tuple]:
    """Per zone along ``axis``: ``(points, weights)``, ``weights`` (points x table
    columns/rows) giving each point's value from the node values; the zone is half-open
    with ``grid``'s rule and, where it ends at the detector edge, extended by ``margin``
    (linear extrapolation of its end interval)."""
    edges = getattr(grid, f"{axis}_edges")
    cells = getattr(grid, f"{axis}_cells")
    nodes = getattr(grid, f"{axis}_nodes")
    upper = getattr(grid, f"{axis}_line_zone") == "upper"
    starts = np.concatenate([[0], np.cumsum(cells)[:-1]])
    last = len(cells) - 1
    out = []
    for k, (s, n) in enumerate(zip(starts, cells, strict=True)):
        a, b = edges[k], edges[k + 1]
        lo = a if (k == 0 or upper) else np.nextafter(a, np.inf)
        hi = b if (k == last or not upper) else np.nextafter(b, -np.inf)
        if n == 1:
            points, cols = [lo, hi], [s, s]
        else:
            points = [lo, *nodes[s + 1:s + n - 1], hi]
            cols = list(range(s, s + n))
        weights = np.zeros((len(points), nodes.size))
        weights[np.arange(len(points)), cols] = 1.0
        if margin > 0 and k == 0:
            points, weights = _extend(points, weights, nodes, cols[:2], a - margin, 0)
        if margin > 0 and k == last:
            points, weights = _extend(points, weights, nodes, cols[-2:][::-1], b + margin, -1)
        out.append((np.array(points, dtype=float), weights))
    return out


def _extend(points, weights, nodes, pair, at, end):
    """Add a point ``at`` beyond ``points[end]`` whose value continues the end interval
    (node columns ``pair``: the end node, then its neighbour) linearly."""
    row = np.zeros(nodes.size)
    i0, i1 = pair
    if i0 == i1:  # a single-node (edge-strip) zone: constant
        row[i0] = 1.0
    else:
        r = (at - nodes[i0]) / (nodes[i1] - nodes[i0])
        row[i0], row[i1] = 1.0 - r, r
    if end == 0:
        return [at, *points], np.vstack([row, weights])
    return [*points, at], np.vstack([weights, row])


def compose(parts: list[Model]) -> CompoundModel:
    """``parts[0] | parts[1] | ...``."""
    chain = parts[0]
    for p in parts[1:]:
        chain = chain | p
    return chain
