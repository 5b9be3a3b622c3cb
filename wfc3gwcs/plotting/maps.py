"""Implementation of :mod:`wfc3gwcs.plotting` (see there for the conventions)."""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..conventions import CHIP_SHAPE_XY, PAPER_MINUS_ASTROPY
from ..models.lithographic import LithographicGrid, LithographicTable
from ..models.polynomial import normalised_polynomial
from ..solution import Solution, bundled_solution, normalize_chip, normalize_filter

if TYPE_CHECKING:  # matplotlib is an optional dependency, imported when drawing
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = [
    "COMPONENTS",
    "component_vectors",
    "draw_lithographic_lines",
    "plot_alignment_residuals",
    "plot_distortion",
    "plot_pixel_area",
    "plot_pointing_residuals",
    "plot_table",
    "pointing_residuals",
]

#: Components :func:`plot_distortion` can draw.
COMPONENTS: dict[str, str] = {
    "correction": "look-up table + polynomial (corrected minus raw position)",
    "polynomial": "3rd-order polynomial (Sect. 2) at the table-corrected position",
    "nonlinear": "polynomial + table minus its best-fitting linear part",
    "table": "lithographic look-up table (Sect. 3)",
}

_NX, _NY = CHIP_SHAPE_XY
_CHIP_NAMES = {1: "chip[1] = UVIS2 = SCI,1", 2: "chip[2] = UVIS1 = SCI,2"}


def _chips(chip) -> list[int]:
    chips = [chip] if isinstance(chip, int | np.integer) else list(chip)
    chips = [normalize_chip(c) for c in chips]
    if not chips:
        raise ValueError("give at least one chip")
    return sorted(set(chips), reverse=True)  # chip 2 on top


def _solution(filter: str, chip: int, solutions: dict[int, Solution] | None) -> Solution:
    if solutions and chip in solutions:
        sol = solutions[chip]
        if sol.filter != normalize_filter(filter) or sol.chip != chip:
            raise ValueError(f"solution for chip {chip} is {sol.filter} chip {sol.chip}")
        return sol
    return bundled_solution(filter, chip)


def _nice(value: float) -> float:
    """Largest 1-2-5 number not above ``value``."""
    if not np.isfinite(value) or value <= 0:
        return 1.0
    exp = math.floor(math.log10(value))
    for m in (5, 2, 1):
        if m * 10**exp <= value:
            return float(m * 10**exp)
    return float(10**exp)


def _figure(n_rows: int, width: float = 9.0, row_height: float = 4.3, **kw):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(n_rows, 1, figsize=(width, row_height * n_rows + 0.6),
                             squeeze=False, layout="constrained", **kw)
    return fig, list(axes[:, 0])


def _cell_centres(edges: np.ndarray, cells: np.ndarray) -> np.ndarray:
    out = []
    for a, b, n in zip(edges[:-1], edges[1:], cells, strict=True):
        e = np.linspace(a, b, n + 1)
        out.append(0.5 * (e[:-1] + e[1:]))
    return np.concatenate(out)


def component_vectors(filter: str, chip: int, component: str = "correction", *,
                      step: float | None = 128.0, solution: Solution | None = None
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(x, y, dx, dy)`` of a component of the correction on a grid.

    ``x, y`` are the centres of square cells of ``step`` pixels or, with ``step=None``, the
    centres of the look-up-table cells of the chip (one arrow per cell, as in Fig. 1 of the
    paper); **paper convention**. ``dx, dy`` are the component there, pixels (see
    :data:`COMPONENTS`). All 2-D arrays.
    """
    if component not in COMPONENTS:
        raise ValueError(f"component must be one of {tuple(COMPONENTS)}, got {component!r}")
    chip = normalize_chip(chip)
    sol = solution if solution is not None else bundled_solution(filter, chip)
    if step is None:
        grid = LithographicGrid.for_chip(chip)
        xs = _cell_centres(grid.x_edges, grid.x_cells)
        ys = _cell_centres(grid.y_edges, grid.y_cells)
    else:
        xs = np.arange(step / 2, _NX, step)
        ys = np.arange(step / 2, _NY, step)
    x, y = np.meshgrid(xs, ys)
    poly = normalised_polynomial(sol.a, sol.b)
    table = LithographicTable(sol.table_x, sol.table_y, chip=sol.chip)
    # The released routine's order: the table at the raw position, then the polynomial at
    # the table-corrected position, so the two components sum to the correction.
    tx, ty = table(x, y)
    px, py = poly(x + tx, y + ty)
    if component == "polynomial":
        dx, dy = px, py
    elif component == "table":
        dx, dy = tx, ty
    else:
        dx, dy = px + tx, py + ty
        if component == "nonlinear":
            design = np.column_stack([np.ones(x.size), x.ravel(), y.ravel()])
            for comp in (dx, dy):
                coef, *_ = np.linalg.lstsq(design, comp.ravel(), rcond=None)
                comp -= (design @ coef).reshape(comp.shape)
    return x, y, np.asarray(dx, float), np.asarray(dy, float)


def draw_lithographic_lines(ax: Axes, chip: int, *, cells: bool = False, color: str = "red",
                            **kwargs) -> None:
    """Draw the lithographic lines of ``chip`` (Sect. 3) on ``ax`` (paper convention).

    Solid lines at ``x = 23.5 + 675 k`` and at ``y = 911`` (chip 1) or ``1140`` (chip 2);
    with ``cells`` also the look-up-table cell boundaries, dotted.
    """
    grid = LithographicGrid.for_chip(normalize_chip(chip))
    style = {"color": color, "lw": 1.0, **kwargs}
    if cells:
        for edges, n_cells, line in ((grid.x_edges, grid.x_cells, ax.axvline),
                                     (grid.y_edges, grid.y_cells, ax.axhline)):
            for a, b, n in zip(edges[:-1], edges[1:], n_cells, strict=True):
                for v in np.linspace(a, b, n + 1)[1:-1]:
                    line(v, color="0.6", lw=0.5, ls=":")
    for v in grid.x_edges[1:-1]:
        ax.axvline(v, **style)
    for v in grid.y_edges[1:-1]:
        ax.axhline(v, **style)


def _chip_axes(ax, chip: int, label: bool = True) -> None:
    ax.set_xlim(0, _NX)
    ax.set_ylim(0, _NY)
    ax.set_aspect("equal")
    if label:
        ax.set_ylabel(f"chip[{chip}] y (paper px)")
    ax.set_xlabel("x (paper px: centre of pixel (1,1) at 0.5)")


def plot_distortion(filter: str = "F606W", chip: int | Sequence[int] = (1, 2),
                    component: str = "correction", *, step: float | None = 128.0,
                    magnification: float | None = None,
                    solutions: dict[int, Solution] | None = None, cells: bool = False
                    ) -> Figure:
    """Vector map of one component of the correction, lithographic lines in red.

    Axes are raw detector pixels in the paper's convention (centre of pixel (1, 1) at
    (0.5, 0.5)); arrows point from the raw to the corrected position (magnified).

    Parameters
    ----------
    filter : str
        One of :data:`wfc3gwcs.FILTERS`.
    chip : int or sequence of int
        1, 2 or both (default); chip[2] is drawn above chip[1].
    component : str
        One of :data:`COMPONENTS`: ``"correction"`` (default), ``"polynomial"``,
        ``"nonlinear"`` (the correction minus its best linear fit: what a linear WCS
        cannot absorb) or ``"table"``.
    step : float or None
        Grid step of the arrows, pixels; ``None``: one arrow at the centre of each
        look-up-table cell (~113 px).
    magnification : float, optional
        Arrow magnification (default: the 95th-percentile arrow is about one grid step
        long, rounded down to a 1-2-5 number); written in the title.
    solutions : dict, optional
        ``{chip: Solution}`` to draw instead of the bundled solution (e.g. fitted tables).
    cells : bool
        Also draw the look-up-table cell boundaries (dotted).

    Returns
    -------
    matplotlib.figure.Figure
    """
    chips = _chips(chip)
    filter = normalize_filter(filter)
    data = {c: component_vectors(filter, c, component, step=step,
                                 solution=_solution(filter, c, solutions)) for c in chips}
    lengths = np.concatenate([np.hypot(d[2], d[3]).ravel() for d in data.values()])
    vmax = float(lengths.max())
    if magnification is None:  # the 95th-percentile arrow about one grid step long
        typical = float(np.percentile(lengths, 95))
        magnification = _nice((step or 112.5) / typical) if typical > 0 else 1.0
    fig, axes = _figure(len(chips))
    for ax, c in zip(axes, chips, strict=True):
        x, y, dx, dy = data[c]
        ax.quiver(x, y, dx * magnification, dy * magnification, angles="xy",
                  scale_units="xy", scale=1.0, width=0.0022, color="k")
        draw_lithographic_lines(ax, c, cells=cells)
        _chip_axes(ax, c)
        ax.set_title(f"{_CHIP_NAMES[c]}: largest {float(np.max(np.hypot(dx, dy))):.3g} px",
                     fontsize=9, loc="right")
    note = ""
    if component == "table" and vmax == 0:
        note = " (zero tables: e.g. the paper's printed numbers)"
    fig.suptitle(f"{filter} {COMPONENTS[component]}, arrows x {magnification:g}{note}",
                 fontsize=10)
    return fig


def _cell_edges(edges: np.ndarray, cells: np.ndarray) -> np.ndarray:
    out = [np.linspace(a, b, n + 1)[:-1] for a, b, n in zip(edges[:-1], edges[1:], cells,
                                                            strict=True)]
    return np.append(np.concatenate(out), edges[-1])


def plot_table(filter: str = "F606W", chip: int | Sequence[int] = (1, 2), *,
               solutions: dict[int, Solution] | None = None, vmax: float | None = None
               ) -> Figure:
    """Look-up-table values per cell (left: x, right: y), lithographic lines in red.

    Axes are raw detector pixels in the paper's convention; each cell is coloured with the
    value of its grid point (dots), in pixels.

    ``solutions`` (``{chip: Solution}``) replaces the bundled (released) tables. The colour
    scale is symmetric, ``+/- vmax`` pixels (default: the largest absolute value).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    chips = _chips(chip)
    filter = normalize_filter(filter)
    sols = {c: _solution(filter, c, solutions) for c in chips}
    if vmax is None:
        vmax = max(float(np.max(np.abs(np.r_[s.table_x.ravel(), s.table_y.ravel()])))
                   for s in sols.values())
    vmax = vmax if vmax > 0 else 0.01
    fig, axes = plt.subplots(len(chips), 2, figsize=(12, 2.9 * len(chips) + 0.4),
                             squeeze=False, layout="constrained")
    mesh = None
    for row, c in zip(axes, chips, strict=True):
        grid = LithographicGrid.for_chip(c)
        xe = _cell_edges(grid.x_edges, grid.x_cells)
        ye = _cell_edges(grid.y_edges, grid.y_cells)
        for ax, table, name in ((row[0], sols[c].table_x, "x"), (row[1], sols[c].table_y, "y")):
            mesh = ax.pcolormesh(xe, ye, table, cmap="RdBu_r", vmin=-vmax, vmax=vmax)
            ax.plot(grid.x_nodes[None, :].repeat(grid.y_nodes.size, 0),
                    grid.y_nodes[:, None].repeat(grid.x_nodes.size, 1), ",", color="0.3")
            draw_lithographic_lines(ax, c)
            _chip_axes(ax, c, label=name == "x")
            origin = sols[c].table_origin
            if origin == "zero":
                origin = "zero: the paper does not print the values"
            elif origin == "released":
                origin = "released routine"
            ax.set_title(f"{filter} chip[{c}] table {name} ({origin})", fontsize=9)
    fig.colorbar(mesh, ax=axes, shrink=0.8, label="correction (pixels)")
    return fig


def plot_pixel_area(filter: str = "F606W", chip: int | Sequence[int] = (1, 2), *,
                    units: str = "relative", step: int = 8,
                    solutions: dict[int, Solution] | None = None, contours: bool = True
                    ) -> Figure:
    """Pixel area map of the chips, one colour scale, with contours.

    Axes are detector pixels in the paper's convention (the map's sample ``[j, i]``, at
    astropy ``(i * step, j * step)``, is drawn at paper ``(i * step + 0.5, j * step + 0.5)``).

    ``units`` and the normalisation are those of
    :func:`wfc3gwcs.astrometry.pixel_area_map` (default ``"relative"``: 1 at FITS
    (2072, 2046) on UVIS2 = chip[1], the STScI convention); ``step`` subsamples the map.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..astrometry.pixel_area import pixel_area_map

    chips = _chips(chip)
    filter = normalize_filter(filter)
    maps = {c: pixel_area_map(filter, c, units=units, step=step,
                              solution=(solutions or {}).get(c)) for c in chips}
    lo = min(float(m.min()) for m in maps.values())
    hi = max(float(m.max()) for m in maps.values())
    fig, axes = _figure(len(chips))
    image = None
    for ax, c in zip(axes, chips, strict=True):
        m = maps[c]
        # sample [j, i] is astropy (i * step, j * step) = paper (i * step + 0.5, ...)
        x0 = PAPER_MINUS_ASTROPY - step / 2
        image = ax.imshow(m, origin="lower", vmin=lo, vmax=hi, cmap="viridis",
                          interpolation="nearest",
                          extent=(x0, x0 + m.shape[1] * step, x0, x0 + m.shape[0] * step))
        if contours:
            ys = np.arange(m.shape[0]) * step + PAPER_MINUS_ASTROPY
            xs = np.arange(m.shape[1]) * step + PAPER_MINUS_ASTROPY
            inc = 0.01 * float(np.median(m))  # one contour per 1% of the area
            levels = np.arange(math.floor(lo / inc) * inc, hi + inc, inc)
            cs = ax.contour(xs, ys, m, levels=levels, colors="w", linewidths=0.6)
            ax.clabel(cs, fmt="%.2f" if units == "relative" else "%.3e", fontsize=7)
        _chip_axes(ax, c)
        ax.set_title(_CHIP_NAMES[c], fontsize=9, loc="right")
    label = "pixel area / area at UVIS2 (2072, 2046)" if units == "relative" \
        else "pixel area (arcsec$^2$)"
    fig.colorbar(image, ax=axes, shrink=0.85, label=label)
    fig.suptitle(f"{filter} pixel area map: max/min - 1 = {hi / lo - 1:.2%} over the"
                 " chip(s) shown", fontsize=10)
    return fig


def pointing_residuals(path_or_hdulist=None, *, step: int = 128, exposure=None) -> dict:
    """Header WCS minus our WCS, in image pixels, over a grid on each chip of an exposure.

    Parameters
    ----------
    path_or_hdulist : str or HDUList, optional
        A WFC3/UVIS ``_flt``/``_flc`` (default the bundled ibc301qrq header).
    step : int
        Grid step, pixels.
    exposure : ExposureWCS, optional
        Our WCSs of that file (default :func:`wfc3gwcs.wcs_from_exposure` of it).

    Returns
    -------
    dict
        ``{label: (x, y, dx, dy, chip)}``: full-chip grid positions in the **paper
        convention** and the position, in image pixels, where the header's WCS puts the
        sky position of each grid pixel, minus that pixel.
    """
    from astropy.coordinates import SkyCoord
    from astropy.io import fits
    from astropy.wcs import WCS as FitsWCS
    from astropy.wcs import FITSFixedWarning

    from ..wcs.fits import bundled_exposure_path, wcs_from_exposure

    source = bundled_exposure_path() if path_or_hdulist is None else path_or_hdulist
    if exposure is None:
        exposure = wcs_from_exposure(source)
    out = {}
    close = not isinstance(source, fits.HDUList)
    hdulist = fits.open(source) if close else source
    try:
        for label, w in exposure.wcs.items():
            c = exposure.chips[label]
            ny, nx = c.shape
            x, y = np.meshgrid(np.arange(step / 2, nx, step), np.arange(step / 2, ny, step))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FITSFixedWarning)
                hw = FitsWCS(hdulist[c.ext].header, hdulist)
            ra, dec = hw.all_pix2world(x, y, 0)
            xo, yo = w.world_to_pixel(SkyCoord(ra, dec, unit="deg"))
            out[label] = (x - c.ltv[0] + PAPER_MINUS_ASTROPY, y - c.ltv[1] + PAPER_MINUS_ASTROPY,
                          np.asarray(xo) - x, np.asarray(yo) - y, c.chip)
    finally:
        if close:
            hdulist.close()
    return out


def plot_pointing_residuals(path_or_hdulist=None, *, step: int = 128,
                            magnification: float | None = None,
                            exposure=None) -> Figure:
    """Vector map of the header WCS minus our WCS over both chips (see
    :func:`pointing_residuals`), with the rms and max in pixels per chip.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from ..wcs.fits import bundled_exposure_path, wcs_from_exposure

    source = bundled_exposure_path() if path_or_hdulist is None else path_or_hdulist
    if exposure is None:
        exposure = wcs_from_exposure(source)
    res = pointing_residuals(source, step=step, exposure=exposure)
    by_chip = sorted(res.items(), key=lambda kv: -kv[1][4])
    name = exposure.source or (Path(source).name if isinstance(source, (str, Path))
                               else "HDUList")
    filters = sorted({c.filter for c in exposure.chips.values()})
    vmax = max(float(np.nanmax(np.hypot(v[2], v[3]))) for v in res.values())
    if magnification is None:
        magnification = _nice(step / vmax) if vmax > 0 else 1.0
    fig, axes = _figure(len(by_chip))
    for ax, (_, (x, y, dx, dy, chip)) in zip(axes, by_chip, strict=True):
        r = np.hypot(dx, dy)
        ax.quiver(x, y, dx * magnification, dy * magnification, angles="xy",
                  scale_units="xy", scale=1.0, width=0.0022, color="C0")
        draw_lithographic_lines(ax, chip, color="0.75", lw=0.6)
        _chip_axes(ax, chip)
        ax.set_title(f"{_CHIP_NAMES[chip]}: rms {np.sqrt(np.nanmean(r**2)):.4f} px, max"
                     f" {np.nanmax(r):.4f} px", fontsize=9, loc="right")
    fig.suptitle(f"{Path(str(name)).name} ({', '.join(filters)}): header WCS minus wfc3gwcs"
                 f" on a {step}-px grid of image pixels, arrows x {magnification:g}",
                 fontsize=10)
    return fig


def plot_alignment_residuals(fit, xy: Sequence, *, magnification: float | None = None,
                             labels: Sequence[str] | None = None) -> Figure:
    """Residuals of :func:`wfc3gwcs.astrometry.align`, on the detector of each WCS.

    Parameters
    ----------
    fit : AlignmentFit
        The report.
    xy : sequence of (x, y)
        The pixel positions given to ``align`` (astropy convention), one per WCS.
    magnification : float, optional
        Arrow magnification of the detector-pixel residuals
        (:attr:`~wfc3gwcs.astrometry.AlignmentFit.residuals_px`: where the corrected WCS
        puts each reference star, minus its measured position).
    labels : sequence of str, optional
        Panel titles.

    Returns
    -------
    matplotlib.figure.Figure
        Used stars as black arrows, rejected ones as red crosses.
    """
    if len(xy) != len(fit.used):
        raise ValueError(f"give the {len(fit.used)} xy lists passed to align, got {len(xy)}")
    fig, axes = _figure(len(xy))
    step = 256.0
    lengths = np.concatenate([np.hypot(r[0], r[1])[u] for r, u in zip(fit.residuals_px,
                                                                      fit.used, strict=True)])
    lengths = lengths[np.isfinite(lengths)]
    typical = float(np.percentile(lengths, 95)) if lengths.size else 0.0
    if magnification is None:
        magnification = _nice(step / typical) if typical > 0 else 1.0
    for i, (ax, (x, y), (rx, ry), used) in enumerate(zip(axes, xy, fit.residuals_px,
                                                         fit.used, strict=True)):
        x = np.ravel(np.asarray(x, float)) + PAPER_MINUS_ASTROPY
        y = np.ravel(np.asarray(y, float)) + PAPER_MINUS_ASTROPY
        ax.quiver(x[used], y[used], rx[used] * magnification, ry[used] * magnification,
                  angles="xy", scale_units="xy", scale=1.0, width=0.0022)
        ax.plot(x[~used], y[~used], "x", color="red", ms=5, label="rejected")
        ax.set_xlim(0, _NX)
        ax.set_ylim(0, _NY)
        ax.set_aspect("equal")
        ax.set_xlabel("x (paper px)")
        ax.set_ylabel("y (paper px)")
        ax.set_title(labels[i] if labels else f"WCS {i}", fontsize=9, loc="right")
    fig.suptitle(
        f"alignment '{fit.fit}': rms {fit.rms_mas:.3f} mas over {fit.n_used} stars,"
        f" {fit.n_rejected} rejected (x); detector residual arrows x {magnification:g}",
        fontsize=10)
    return fig
