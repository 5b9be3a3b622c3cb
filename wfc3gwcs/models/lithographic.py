"""The lithographic look-up table of Bellini et al. (2011), Sect. 3, as the released routine
evaluates it.

The table corrects the fine-scale residuals of the polynomial. Its grid is cut at the
CCD's lithographic discontinuities and never interpolated across one:

* x zones: two edge strips and six 675-px segments between the lines
  ``x = 23.5 + 675 k`` (k = 0..6). Each segment has six 112.5-px cells; each strip is a
  single column of cells: the left strip is 23.5 px wide (0 .. 23.5), the right strip
  22.5 px (4073.5 .. 4096; the paper calls both 23.5 px). A point exactly on an x line
  belongs to the segment on its right.
* y zones: split at ``y = 911`` (chip 1) or ``y = 1140`` (chip 2); the 911-px zone has 8
  cells of 113.875 px and the 1140-px zone 10 cells of 114 px. A point exactly on the y
  line belongs to the zone **below** it (released routine).

One node per cell, at the cell centre, moved to the cell edge along an axis where the cell
touches a detector edge or a discontinuity; an edge strip's single node is at the detector
edge (x = 0 or x = 4096), so the strip is linear in y only. Within a zone the value is
bilinear between the four surrounding nodes of that zone. All positions are in the paper's
convention (centre of pixel (1, 1) at (0.5, 0.5)). The numbers are evaluated by the
compiled kernels of :mod:`wfc3gwcs.fast.kernels`, the one implementation every path uses.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Literal

import numpy as np
from astropy.modeling import Model
from astropy.stats import sigma_clip

from .._masks import remask, unmask

__all__ = [
    "TABLE_SHAPE",
    "X_LINES",
    "Y_LINE",
    "LithographicGrid",
    "LithographicTable",
    "TableFit",
    "fit_table",
]

#: Shape (rows in y, columns in x) of each bundled look-up table.
TABLE_SHAPE: tuple[int, int] = (18, 38)

#: x positions (paper convention) of the vertical lithographic lines, Sect. 3.
X_LINES: tuple[float, ...] = tuple(23.5 + 675.0 * k for k in range(7))

#: y position (paper convention) of the horizontal line for chip 1 and chip 2, Sect. 3.
Y_LINE: dict[int, float] = {1: 911.0, 2: 1140.0}

LineZone = Literal["upper", "lower"]
LINE_ZONES: tuple[str, ...] = ("upper", "lower")


def _zone_nodes(edges: np.ndarray, cells: np.ndarray) -> np.ndarray:
    nodes = []
    last = len(cells) - 1
    for k, (a, b, n) in enumerate(zip(edges[:-1], edges[1:], cells, strict=True)):
        if n == 1:
            # A single-cell zone: its node at the detector edge it touches (the released
            # tables' edge columns), else at its centre.
            nodes.append([a if k == 0 else b if k == last else 0.5 * (a + b)])
            continue
        width = (b - a) / n
        inner = a + width * (np.arange(1, n - 1) + 0.5)
        nodes.append(np.concatenate([[a], inner, [b]]))
    return np.concatenate(nodes)


@dataclass(frozen=True, eq=False)
class LithographicGrid:
    """Geometry of a look-up table: zone edges, cells per zone, and which zone owns a line.

    Parameters
    ----------
    x_edges, y_edges : array_like
        Strictly increasing zone edges (paper convention), detector edges included.
    x_cells, y_cells : array_like of int
        Number of cells (and nodes) in each zone, one entry per zone.
    x_line_zone, y_line_zone : {"upper", "lower"}
        Zone that a point exactly on a line belongs to: the one above/right of it
        (``"upper"``) or below/left (``"lower"``). The released routine: x lines
        ``"upper"``, the y line ``"lower"``.
    """

    x_edges: np.ndarray
    x_cells: np.ndarray
    y_edges: np.ndarray
    y_cells: np.ndarray
    x_line_zone: LineZone = "upper"
    y_line_zone: LineZone = "lower"

    def __post_init__(self) -> None:
        for axis in ("x", "y"):
            edges = np.array(getattr(self, f"{axis}_edges"), dtype=float)
            cells = np.array(getattr(self, f"{axis}_cells"))
            if edges.ndim != 1 or edges.size < 2:
                raise ValueError(f"{axis}_edges must be 1-D with at least 2 values")
            if not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
                raise ValueError(f"{axis}_edges must be finite and strictly increasing: {edges}")
            if (cells.shape != (edges.size - 1,) or not np.issubdtype(cells.dtype, np.integer)
                    or np.any(cells < 1)):
                raise ValueError(
                    f"{axis}_cells must hold one positive integer per zone"
                    f" ({edges.size - 1} zones), got {cells.tolist()}"
                )
            side = getattr(self, f"{axis}_line_zone")
            if side not in LINE_ZONES:
                raise ValueError(f"{axis}_line_zone must be one of {LINE_ZONES}, got {side!r}")
            edges.flags.writeable = False
            cells = cells.astype(int)
            cells.flags.writeable = False
            object.__setattr__(self, f"{axis}_edges", edges)
            object.__setattr__(self, f"{axis}_cells", cells)

    @classmethod
    def for_chip(cls, chip: int) -> LithographicGrid:
        """Return the grid of Sect. 3 for chip 1 (chip[1] = UVIS2) or chip 2 (UVIS1)."""
        if chip not in Y_LINE:
            raise ValueError(f"chip must be 1 or 2, got {chip!r}")
        y_line = Y_LINE[chip]
        y_cells = [8, 10] if chip == 1 else [10, 8]
        return cls(
            x_edges=np.array([0.0, *X_LINES, 4096.0]),
            x_cells=np.array([1, 6, 6, 6, 6, 6, 6, 1]),
            y_edges=np.array([0.0, y_line, 2051.0]),
            y_cells=np.array(y_cells),
        )

    @property
    def shape(self) -> tuple[int, int]:
        """Table shape ``(ny, nx)``."""
        return int(self.y_cells.sum()), int(self.x_cells.sum())

    @cached_property
    def x_nodes(self) -> np.ndarray:
        """x positions of the nodes, one per table column (paper convention)."""
        return _zone_nodes(self.x_edges, self.x_cells)

    @cached_property
    def y_nodes(self) -> np.ndarray:
        """y positions of the nodes, one per table row (paper convention)."""
        return _zone_nodes(self.y_edges, self.y_cells)

    @cached_property
    def kernel_arrays(self) -> tuple:
        """The grid as the kernels take it (:func:`wfc3gwcs.fast.kernels.grid_arrays`)."""
        from ..fast.grid import grid_arrays

        return grid_arrays(self)

    @property
    def domain(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((x_min, x_max), (y_min, y_max))`` covered by the grid (paper convention)."""
        return ((self.x_edges[0], self.x_edges[-1]), (self.y_edges[0], self.y_edges[-1]))

    def zone(self, axis: str, v: np.ndarray) -> np.ndarray:
        """Zone index of each ``v`` (paper convention) along ``axis`` ('x' or 'y'), with
        this grid's rule for points on a line."""
        edges = self.x_edges if axis == "x" else self.y_edges
        upper = (self.x_line_zone if axis == "x" else self.y_line_zone) == "upper"
        return np.searchsorted(edges[1:-1], v, side="right" if upper else "left")

    def cell(self, axis: str, v: np.ndarray) -> np.ndarray:
        """Table column ('x') or row ('y') of the cell that contains each ``v``."""
        edges = self.x_edges if axis == "x" else self.y_edges
        cells = self.x_cells if axis == "x" else self.y_cells
        z = self.zone(axis, v)
        start = np.concatenate([[0], np.cumsum(cells)[:-1]])
        width = (edges[1:] - edges[:-1]) / cells
        local = np.floor((v - edges[z]) / width[z]).astype(int)
        return start[z] + np.clip(local, 0, cells[z] - 1)

    def interpolate(self, table_x, table_y, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Table values ``(dxt, dyt)`` at ``(x, y)`` (paper convention, inside the grid's
        domain), each point bilinear inside its own zone.

        Evaluated by the compiled forward kernel; points outside the domain give NaN.
        """
        from ..fast.pieces import table_values

        return table_values(self, table_x, table_y, x, y)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, LithographicGrid):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, n), getattr(other, n))
            for n in ("x_edges", "x_cells", "y_edges", "y_cells")
        ) and (self.x_line_zone, self.y_line_zone) == (other.x_line_zone, other.y_line_zone)

    __hash__ = None  # type: ignore[assignment]


class LithographicTable(Model):
    """Look-up-table correction with lithographic discontinuities (Sect. 3).

    Inputs are raw positions ``(x, y)`` in the paper's convention (centre of pixel (1, 1)
    at (0.5, 0.5)); outputs are the corrections ``(dx, dy)`` in pixels, to be *added* to the
    position: the released routine's first step is ``Identity(2) + table``, and the
    polynomial is evaluated at the corrected position.

    Parameters
    ----------
    table_x, table_y : array_like, optional
        Corrections at the nodes, shape ``grid.shape`` (``(18, 38)`` for the bundled
        grids). Default: zeros.
    chip : int, optional
        1 or 2, selects :meth:`LithographicGrid.for_chip` when ``grid`` is not given.
    grid : LithographicGrid, optional
        Explicit geometry.
    bounds_error : bool, optional
        If True (default), a point outside the grid's domain or non-finite raises
        ``ValueError``; if False, its output is ``fill_value``.
    fill_value : float, optional
        Output for points outside the domain when ``bounds_error`` is False (default NaN).
    """

    n_inputs = 2
    n_outputs = 2
    _separable = False
    standard_broadcasting = True

    def __init__(self, table_x=None, table_y=None, *, chip: int = 1, grid=None,
                 bounds_error: bool = True, fill_value: float = np.nan, **kwargs):
        super().__init__(**kwargs)
        self.grid = LithographicGrid.for_chip(chip) if grid is None else grid
        self.table_x = self._check_table(table_x, "table_x")
        self.table_y = self._check_table(table_y, "table_y")
        self.bounds_error = bool(bounds_error)
        self.fill_value = float(fill_value)
        self.inputs = ("x", "y")
        self.outputs = ("dx", "dy")

    def _check_table(self, table, name: str) -> np.ndarray:
        shape = self.grid.shape
        if table is None:
            table = np.zeros(shape)
        table = np.array(table, dtype=float, order="C")
        if table.shape != shape:
            raise ValueError(f"{name} must have shape {shape} for this grid, got {table.shape}")
        if not np.all(np.isfinite(table)):
            raise ValueError(f"{name} holds non-finite values")
        table.flags.writeable = False
        return table

    @property
    def is_zero(self) -> bool:
        """True if both tables are zero everywhere."""
        return not (self.table_x.any() or self.table_y.any())

    @property
    def reach(self) -> float:
        """Largest correction of the table, pixels: how far it can move a point."""
        return float(max(np.abs(self.table_x).max(), np.abs(self.table_y).max()))

    def outside(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Mask of points that are non-finite or outside the grid's domain."""
        (x0, x1), (y0, y1) = self.grid.domain
        with np.errstate(invalid="ignore"):
            return ~((x >= x0) & (x <= x1) & (y >= y0) & (y <= y1))

    def evaluate(self, x, y):
        (x0, _), (y0, _) = self.grid.domain
        mask, x, y = unmask(x, y, (x0, y0))  # masked in -> masked out, never evaluated
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        bad = self.outside(x, y)
        if bad.any() and self.bounds_error:
            i = tuple(np.argwhere(bad)[0]) if bad.ndim else ()
            (x0, x1), (y0, y1) = self.grid.domain
            raise ValueError(
                f"{int(bad.sum())} point(s) outside the look-up table's domain, first"
                f" (x, y) = ({float(x[i])!r}, {float(y[i])!r}) (paper convention); valid:"
                f" {x0} <= x <= {x1}, {y0} <= y <= {y1}, finite."
                " Pass bounds_error=False to get fill_value there instead."
            )
        vx, vy = self.grid.interpolate(self.table_x, self.table_y, x, y)
        if bad.any():
            vx = np.where(bad, self.fill_value, vx)
            vy = np.where(bad, self.fill_value, vy)
        return remask(mask, vx, vy)

    def __repr__(self) -> str:
        kind = "zero" if self.is_zero else "non-zero"
        return f"<LithographicTable({kind} tables, shape={self.grid.shape}, name={self.name!r})>"


@dataclass(frozen=True)
class TableFit:
    """Result of :func:`fit_table`.

    Attributes
    ----------
    table : LithographicTable
        The fitted model (refused cells hold 0).
    counts : numpy.ndarray
        Stars used per cell after clipping (kept by the clipping of both ``dx`` and
        ``dy``), shape ``grid.shape``; in a refused cell, the stars it holds.
    refused : numpy.ndarray
        Boolean mask of cells with fewer than ``min_stars`` stars (before clipping).
    n_stars : numpy.ndarray or None
        Stars per cell before clipping.
    """

    table: LithographicTable
    counts: np.ndarray
    refused: np.ndarray
    n_stars: np.ndarray | None = None


def fit_table(x, y, dx, dy, *, chip: int = 1, grid: LithographicGrid | None = None,
              min_stars: int = 30, sigma: float = 3.0, allow_refused: bool = False) -> TableFit:
    """Fit a look-up table from residuals, as in Sect. 3: clipped median per cell.

    Parameters
    ----------
    x, y : array_like
        Raw star positions, paper convention (centre of pixel (1, 1) at (0.5, 0.5)).
    dx, dy : array_like
        Correction still needed at each star (true minus currently corrected position),
        pixels.
    chip, grid
        Geometry, as for :class:`LithographicTable`.
    min_stars : int
        Cells with fewer stars (before clipping) are refused.
    sigma : float
        Clipping threshold of the median (3 in the paper).
    allow_refused : bool
        If False (default), any refused cell raises ``ValueError``; if True, refused cells
        get 0 and are flagged in :attr:`TableFit.refused`.
    """
    grid = LithographicGrid.for_chip(chip) if grid is None else grid
    x, y, dx, dy = (np.ravel(np.asarray(a, dtype=float)) for a in (x, y, dx, dy))
    if not (x.size == y.size == dx.size == dy.size):
        raise ValueError("x, y, dx and dy must have the same length")
    probe = LithographicTable(grid=grid)
    bad = probe.outside(x, y) | ~np.isfinite(dx) | ~np.isfinite(dy)
    if bad.any():
        raise ValueError(f"{int(bad.sum())} star(s) are non-finite or outside the chip")
    ny, nx = grid.shape
    flat = grid.cell("y", y) * nx + grid.cell("x", x)
    order = np.argsort(flat, kind="stable")
    bounds = np.searchsorted(flat[order], np.arange(ny * nx + 1))
    tx, ty = np.zeros(ny * nx), np.zeros(ny * nx)
    n_stars = np.diff(bounds)
    counts = n_stars.copy()
    for k in np.nonzero(n_stars >= min_stars)[0]:
        sel = order[bounds[k]:bounds[k + 1]]
        kx = sigma_clip(dx[sel], sigma=sigma, maxiters=5, cenfunc="median", stdfunc="std")
        ky = sigma_clip(dy[sel], sigma=sigma, maxiters=5, cenfunc="median", stdfunc="std")
        tx[k] = float(np.ma.median(kx))
        ty[k] = float(np.ma.median(ky))
        counts[k] = int(np.sum(~(np.ma.getmaskarray(kx) | np.ma.getmaskarray(ky))))
    refused = (n_stars < min_stars).reshape(ny, nx)
    if refused.any() and not allow_refused:
        rows, cols = np.nonzero(refused)
        raise ValueError(
            f"{int(refused.sum())} cell(s) hold fewer than min_stars={min_stars} stars,"
            f" first (row, column) = ({rows[0]}, {cols[0]}) with"
            f" {n_stars.reshape(ny, nx)[rows[0], cols[0]]}; pass allow_refused=True to keep"
            " them at 0"
        )
    table = LithographicTable(tx.reshape(ny, nx), ty.reshape(ny, nx), grid=grid)
    return TableFit(table, counts.reshape(ny, nx), refused, n_stars.reshape(ny, nx))
