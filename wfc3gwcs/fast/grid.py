"""The look-up-table grid packed as the kernels take it: :class:`KernelGrid`.

:func:`grid_arrays` turns a :class:`~wfc3gwcs.models.LithographicGrid` into the kernels'
``g`` argument (two arrays), :func:`unbounded_grid` is the ``g`` of pieces without a
table, and :func:`table_curvature` bounds the table inverse's Newton error. Python and
numpy only: nothing here is compiled (the kernels read ``g`` through ``_grid`` in
:mod:`wfc3gwcs.fast.kernels`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["GRID_FIELDS", "KernelGrid", "grid_arrays", "table_curvature", "unbounded_grid"]


# -- look-up table ---------------------------------------------------------------------
# ``g`` (:func:`grid_arrays`), per axis (x: 0-6, y: 7-13): the zone edges (detector edges
# included), the first table column/row and the number of nodes of each zone, the node
# positions, the cells per pixel of each zone (``count / width``), 1 / the span of each
# node interval (0 across zones) and the lines between zones padded with -inf, +inf; then
# 14: ``upper`` per axis (1 if a point on a line belongs to the zone above/right of it, 0
# if to the zone below/left); 15, 16: per axis the zone of each slice of a bucket table
# (slices narrower than half the narrowest zone, so a point's zone is its slice's or a
# neighbour); 17: ``(origin, 1 / slice width)`` of both axes; 18-21: each zone as a
# half-open range ``[lo, hi)`` (the rule at lines applied; +-1e300 at the detector edges),
# x then y; 22-29: per axis the cell bucket table of :func:`_own_cell` (node interval
# below and above each bucket's threshold, the threshold, the zone of each interval); 30:
# its frame (origin, 1 / bucket width, last bucket) per axis. Zones, node intervals and
# cells are found by index arithmetic and comparisons, not by scans.


#: The fields of a kernel grid, in order, and whether each holds floats or integers.
GRID_FIELDS: tuple[tuple[str, type], ...] = (
    ("x_edges", float), ("x_start", int), ("x_count", int), ("x_nodes", float),
    ("x_per_px", float), ("x_inv_span", float), ("x_lines", float),
    ("y_edges", float), ("y_start", int), ("y_count", int), ("y_nodes", float),
    ("y_per_px", float), ("y_inv_span", float), ("y_lines", float),
    ("upper", int), ("x_bucket", int), ("y_bucket", int), ("bucket_frame", float),
    ("x_zone_lo", float), ("x_zone_hi", float), ("y_zone_lo", float), ("y_zone_hi", float),
    ("x_cell_lo", int), ("x_cell_hi", int), ("x_cell_thr", float), ("x_zone_of", int),
    ("y_cell_lo", int), ("y_cell_hi", int), ("y_cell_thr", float), ("y_zone_of", int),
    ("cell_frame", float))
_N_FLOAT = sum(kind is float for _, kind in GRID_FIELDS)  # 18
_N_INT = len(GRID_FIELDS) - _N_FLOAT  # 13


class KernelGrid(NamedTuple):
    """The kernels' form ``g`` of a look-up-table grid (paper convention), per axis:
    zone edges, first node and node count of each zone, node positions, cells per pixel,
    1/(node spacing), the lines (with +-inf ends); then which zone owns a point on a line
    (``upper``: 1 right of/above), the bucket index of zones for direct lookup and its
    frame (origin, 1/width per axis), each zone as a half-open range, and per axis the
    cell bucket table of a point's node interval (:func:`_cell_buckets`; :data:`GRID_FIELDS`).

    Packed into two arrays, so that a kernel call unpacks two arrays, not 31 (~3 us a
    call): ``floats`` holds the float fields one after the other, ``ints`` their offsets
    (``_N_FLOAT + 1`` values), the offsets of the integer fields within ``ints``
    (``_N_INT + 1``), then the integer fields. :meth:`field` reads one field back.
    """

    floats: np.ndarray
    ints: np.ndarray

    @classmethod
    def pack(cls, arrays) -> KernelGrid:
        """The grid of the field arrays, in the order of :data:`GRID_FIELDS`."""
        floats = [np.asarray(a, dtype=float) for a, (_, kind) in zip(arrays, GRID_FIELDS,
                                                                      strict=True)
                  if kind is float]
        ints = [np.asarray(a, dtype=np.int64) for a, (_, kind) in zip(arrays, GRID_FIELDS,
                                                                       strict=True)
                if kind is int]
        f_off = np.concatenate([[0], np.cumsum([a.size for a in floats])])
        i_off = (_N_FLOAT + 1 + _N_INT + 1
                 + np.concatenate([[0], np.cumsum([a.size for a in ints])]))
        return cls(np.concatenate(floats),
                   np.concatenate([f_off, i_off, *ints]).astype(np.int64))

    def field(self, name: str) -> np.ndarray:
        """One field of the grid (a view), by its name in :data:`GRID_FIELDS`."""
        kinds = [kind for _, kind in GRID_FIELDS]
        k = [n for n, _ in GRID_FIELDS].index(name)
        j = kinds[:k].count(kinds[k])
        if kinds[k] is float:
            return self.floats[self.ints[j]:self.ints[j + 1]]
        o = _N_FLOAT + 1 + j
        return self.ints[self.ints[o]:self.ints[o + 1]]


def grid_arrays(grid) -> KernelGrid:
    """Return the kernel form ``g`` of a :class:`~wfc3gwcs.models.LithographicGrid`."""
    def axis(edges, cells, nodes, upper):
        edges = np.array(edges, dtype=float)
        cells = np.array(cells, dtype=np.int64)
        nodes = np.array(nodes, dtype=float)
        start = np.concatenate([[0], np.cumsum(cells)[:-1]]).astype(np.int64)
        per_px = np.where(cells > 1, cells / np.diff(edges), 0.0)
        inv_span = np.zeros(nodes.size)  # 0 past a zone's last node
        for s0, n in zip(start, cells, strict=True):
            for i in range(s0, s0 + n - 1):
                inv_span[i] = 1.0 / (nodes[i + 1] - nodes[i])
        lines = np.concatenate([[-np.inf], edges[1:-1], [np.inf]])
        cell_buckets = _cell_buckets(edges, start, cells, nodes, upper)  # checks spacing
        width = 0.5 * np.diff(edges).min()
        count = int(np.ceil((edges[-1] - edges[0]) / width)) + 1
        lows = edges[0] + width * np.arange(count)
        bucket = np.searchsorted(edges[1:-1], lows, side="right" if upper else "left")
        # each zone as a half-open range [lo, hi) with the rule at lines applied
        lo = edges[:-1].copy() if upper else np.nextafter(edges[:-1], np.inf)
        hi = edges[1:].copy() if upper else np.nextafter(edges[1:], np.inf)
        lo[0], hi[-1] = -1e300, 1e300
        return ((edges, start, cells, nodes, per_px, inv_span, lines),
                bucket.astype(np.int64), (edges[0], 1.0 / width), (lo, hi), cell_buckets)

    upper = (grid.x_line_zone == "upper", grid.y_line_zone == "upper")
    ax, bx, fx, zx, cx = axis(grid.x_edges, grid.x_cells, grid.x_nodes, upper[0])
    ay, by, fy, zy, cy = axis(grid.y_edges, grid.y_cells, grid.y_nodes, upper[1])
    return KernelGrid.pack((*ax, *ay, np.array(upper, dtype=np.int64), bx, by,
                            np.array([*fx, *fy]), *zx, *zy, *cx[:4], *cy[:4],
                            np.array([*cx[4], *cy[4]])))


#: Most buckets an axis's cell bucket table may have (:func:`_cell_buckets`).
_MAX_BUCKETS = 1 << 20


def _cell_buckets(edges, start, cells, nodes, upper) -> tuple:
    """One axis's bucket table of :func:`_own_cell`: ``(lo, hi, thr, zone_of, frame)``.

    A point's node interval in its own zone changes only at breakpoints: the inner nodes
    of each zone and the lines (at ``v >= line`` if a line belongs to the zone above it,
    at ``v > line`` otherwise). The buckets are narrower than half the closest two
    breakpoints, so each holds at most one: a point's interval is its bucket's ``lo``, or
    ``hi`` if it is at or beyond the bucket's threshold ``thr``. A bucket is found by the
    kernels' own arithmetic, so the table and the lookup agree to the last bit.
    """
    zone_of = np.repeat(np.arange(cells.size), cells).astype(np.int64)
    marks: list[float] = []  # breakpoints
    nexts: list[int] = []  # the interval from each on
    for z, (s0, n) in enumerate(zip(start, cells, strict=True)):
        if z > 0:
            line = edges[z]
            marks.append(line if upper else np.nextafter(line, np.inf))
            nexts.append(s0)
        for j in range(1, n - 1):  # inner nodes
            marks.append(nodes[s0 + j])
            nexts.append(s0 + j)
    points, after = np.array(marks, dtype=float), np.array(nexts, dtype=np.int64)
    span = edges[-1] - edges[0]
    gaps = np.diff(points)
    gap = gaps.min() if points.size > 1 else span
    if not gap > 0 or span / gap > _MAX_BUCKETS / 2:
        k = int(np.argmin(gaps))
        raise ValueError(
            f"grid nodes and lines {points[k]!r} and {points[k + 1]!r} (paper pixels) are"
            f" {gap!r} px apart; the kernels need them more than {2 * span / _MAX_BUCKETS:g}"
            " px apart, increasing")
    origin, inv_w = float(edges[0]), 1.0 / (0.5 * min(gap, span))
    count = int(np.ceil(span * inv_w)) + 1
    last = float(count - 1)
    bucket = [int(min(max((t - origin) * inv_w, 0.0), last)) for t in points]
    if len(set(bucket)) != len(bucket):
        raise ValueError("two grid breakpoints fall in one bucket")  # cannot happen
    lo = np.zeros(count, dtype=np.int64)
    thr = np.full(count, np.inf)
    cur = 0
    for b in range(count):
        lo[b] = cur
        if b in bucket:
            k = bucket.index(b)
            thr[b], cur = points[k], after[k]
    hi = np.concatenate([lo[1:], [cur]])
    hi = np.where(np.isfinite(thr), hi, lo)
    return lo, hi, thr, zone_of, (origin, inv_w, last)


def unbounded_grid() -> KernelGrid:
    """A ``g`` without zones and without edges: the chip check of the kernels always
    passes (for pieces without a table)."""
    def axis():
        return (np.array([-np.inf, np.inf]), np.zeros(1, np.int64), np.ones(1, np.int64),
                np.zeros(1), np.zeros(1), np.zeros(1), np.array([-np.inf, np.inf]))
    cells = (np.zeros(1, np.int64), np.zeros(1, np.int64), np.array([np.inf]),
             np.zeros(1, np.int64))
    return KernelGrid.pack((*axis(), *axis(), np.ones(2, np.int64), np.zeros(1, np.int64),
                            np.zeros(1, np.int64), np.zeros(4),
                            *[np.array([-1e300]), np.array([1e300])] * 2, *cells, *cells,
                            np.zeros(6)))


def table_curvature(g, table_x, table_y) -> float:
    """Bound (1/px) on the error left by a Newton step ``s`` of the table inverse, per
    ``|s|**2``, when the step stays inside one bilinear cell.

    Inside a cell the table is bilinear, so after a Newton step ``(sx, sy)`` the residual
    is exactly ``c sx sy`` with ``c`` the cell's cross term ``(a11 - a10 - a01 + a00) /
    (hx hy)``: the error is below ``|c| |s|**2 / 2`` times ``|J**-1|`` (< 1.01 for tables
    of < 1 px). Returned: twice the largest ``|c|`` of both tables over all cells.
    """
    kx, ky = g.field("x_inv_span")[:-1], g.field("y_inv_span")[:-1]
    worst = 0.0
    for t in (np.asarray(table_x, dtype=float), np.asarray(table_y, dtype=float)):
        if t.shape[0] < 2 or t.shape[1] < 2:
            continue
        cross = t[1:, 1:] - t[1:, :-1] - t[:-1, 1:] + t[:-1, :-1]
        worst = max(worst, float(np.max(np.abs(cross) * ky[:, None] * kx[None, :])))
    return 2.0 * worst
