"""The published "image format" of the solution (Bellini et al. 2011, Sect. 6).

One 4096 x 2051 float32 FITS image per coordinate, chip and filter, e.g.
``gc_wfc3uvis_f606w_chip1x.fits``: the value of pixel ``[j, i]`` (numpy order) is the
meta-frame coordinate X (or Y) of the *centre* of that pixel, which in the paper's convention
is ``(i + 0.5, j + 0.5)`` (centre of pixel (1, 1) at (0.5, 0.5)); the values are in the
paper's convention too. Interpolating the images bilinearly corrects decimal positions.

:func:`export_gc_images` writes such images from a :class:`~wfc3gwcs.solution.Solution`;
:func:`import_gc_images` fits a solution (polynomial, look-up table, linear terms) to a pair of
them by linear least squares. Both work in row blocks, so at most a block of rows and the
small normal matrix are in memory (the images are read through a memory map).

What the images determine. A pair of images fixes the map raw -> meta of one chip, not its
split into pieces: the linear terms that put the chip into the meta frame (``SCALE, DX, DY``
and, for chip[2], ``dx, dy, A, B, C, D``) trade off against the polynomial's linear terms.
The import therefore takes the linear terms as given (``linear``: by default those the
export wrote in the header, else the bundled ones), maps the images back into the chip's
corrected frame with them, and fits the released form ``xc = u + P(u)``, ``u = x + T(x)``
(table at the raw position, polynomial at the table-corrected position) by linear least
squares, iterated: the polynomial's basis is evaluated at ``u`` of the previous table (the
first pass at ``u = x``), which converges by a factor ~1e-2 (the polynomial's gradient) a
pass. In this form only a constant table is exactly interchangeable with the polynomial
(``T - c`` with ``P'(w) = P(w + c) + c``, a translation apart), and, to ~1e-7 px, a table
linear in y (the only other pattern both a zoned bilinear table with x-constant edge strips
and a cubic can carry): the fit holds the table orthogonal to 1 and y~ over its nodes and
absorbs the translation into ``DX, DY`` (chip[1]) or ``dx, dy`` (chip[2]). Everything else a
table can share with a cubic is told apart by the images (a bilinear table is not a cubic),
so the map of any solution is recovered, and a solution whose tables are orthogonal to 1
and y~ (e.g. one in the canonical gauge of :mod:`~wfc3gwcs.calibration.gauge`) term by
term. The cache of the first pass (the table-table normal block, the targets and weights
of every block) is ~4 MB plus ~100 bytes per pixel... see :func:`import_gc_images`.

Float32 precision: values of 2000-4400 px are stored with a spacing of 2.4e-4 to 4.9e-4 px,
so a single pixel is only good to ~1e-4 px rms; each table value is fitted from the ~13 000
pixels of its cell, so it is recovered to ~1e-5 px.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from astropy.io import fits

from ..conventions import CHIP_SHAPE_XY
from ..distortion import chip_to_meta_model, meta_to_chip_model
from ..models.lithographic import LithographicGrid
from ..models.polynomial import poly_basis
from ..solution import LinearTerms, Solution, bundled_solution, normalize_chip, normalize_filter
from .correction import Correction, affine_from_linear_terms

__all__ = ["ImportedSolution", "export_gc_images", "gc_image_name", "import_gc_images"]

_LINEAR_KEYS = {"dx": "LIN_DX", "dy": "LIN_DY", "A": "LIN_A", "B": "LIN_B", "C": "LIN_C",
                "D": "LIN_D", "scale": "SCALE", "DX": "META_DX", "DY": "META_DY"}


def gc_image_name(filter: str, chip: int, coordinate: str) -> str:
    """Return the paper's file name, e.g. ``gc_wfc3uvis_f606w_chip1x.fits``."""
    coordinate = coordinate.lower()
    if coordinate not in ("x", "y"):
        raise ValueError(f"coordinate must be 'x' or 'y', got {coordinate!r}")
    return f"gc_wfc3uvis_{normalize_filter(filter).lower()}_chip{normalize_chip(chip)}" \
           f"{coordinate}.fits"


def _header(solution: Solution, coordinate: str) -> fits.Header:
    hdr = fits.Header()
    hdr["SIMPLE"] = True
    hdr["BITPIX"] = -32
    hdr["NAXIS"] = 2
    hdr["NAXIS1"] = CHIP_SHAPE_XY[0]
    hdr["NAXIS2"] = CHIP_SHAPE_XY[1]
    hdr["EXTEND"] = True
    hdr["ORIGIN"] = ("wfc3gwcs", "wfc3gwcs.calibration.export_gc_images")
    hdr["GCFORMAT"] = ("Bellini2011 image format", "Sect. 6 of 2011PASP..123..622B")
    hdr["FILTER"] = (solution.filter, "WFC3/UVIS filter")
    hdr["CHIP"] = (solution.chip, "paper chip: 1 = UVIS2 (1st SCI ext), 2 = UVIS1")
    hdr["CCDCHIP"] = (3 - solution.chip, "FITS CCDCHIP of this chip")
    hdr["COORD"] = (coordinate.upper(), "meta-frame coordinate held by the pixels")
    hdr["BUNIT"] = ("pixel", "meta-frame pixels")
    hdr["CONVENT"] = ("paper", "centre of pixel (1,1) at (0.5,0.5), in and out")
    hdr["PIXPOS"] = ("centre", "value is for the centre of each pixel")
    hdr["TABORIG"] = (solution.table_origin, "origin of the look-up table")
    for name, key in _LINEAR_KEYS.items():
        hdr[key] = (float(getattr(solution.linear, name)), f"Table 3 term {name}")
    for k, (ca, cb) in enumerate(zip(solution.a, solution.b, strict=True), start=1):
        hdr[f"POLY_A{k}"] = (float(ca), f"Table A a_{k}")
        hdr[f"POLY_B{k}"] = (float(cb), f"Table A b_{k}")
    for key, value in solution.provenance.items():
        hdr.add_history(f"provenance {key}: {value}"[:72])
    return hdr


def export_gc_images(solution: Solution | list[Solution], directory: str | os.PathLike, *,
                     overwrite: bool = False, block_rows: int = 32) -> list[Path]:
    """Write the image format of ``solution`` (one or several chips) into ``directory``.

    Parameters
    ----------
    solution : Solution or list of Solution
        The solution(s) to write; positions in the paper's convention.
    directory : path
        Created if needed.
    overwrite : bool
        Replace existing files.
    block_rows : int
        Rows evaluated and written at a time (peak memory ~ 300 bytes x 4096 x
        ``block_rows``, i.e. ~40 MB by default, well under one full-chip float64 array).

    Returns
    -------
    list of pathlib.Path
        The files written, ``gc_wfc3uvis_<filter>_chip<n>x.fits`` then ``...y.fits`` per
        solution. Pixel ``[j, i]`` holds the meta-frame X (or Y) of the pixel centre
        ``(i + 0.5, j + 0.5)``, both in the paper's convention.
    """
    solutions = [solution] if isinstance(solution, Solution) else list(solution)
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    nx, ny = CHIP_SHAPE_XY
    xs = np.arange(nx) + 0.5
    for sol in solutions:
        paths = [directory / gc_image_name(sol.filter, sol.chip, c) for c in ("x", "y")]
        for p in paths:
            if p.exists():
                if not overwrite:
                    raise FileExistsError(f"{p} exists; pass overwrite=True to replace it")
                p.unlink()
        meta = chip_to_meta_model(sol)
        correction = Correction(sol)
        streams = [fits.StreamingHDU(p, _header(sol, c)) for p, c in zip(paths, "xy",
                                                                            strict=True)]
        try:
            for j0 in range(0, ny, block_rows):
                rows = np.arange(j0, min(j0 + block_rows, ny)) + 0.5
                gx, gy = np.meshgrid(xs, rows)
                X, Y = meta(*correction.corrected(gx, gy))
                streams[0].write(np.asarray(X, dtype=">f4"))
                streams[1].write(np.asarray(Y, dtype=">f4"))
        finally:
            for s in streams:
                s.close()
        written.extend(paths)
    return written


@dataclass(frozen=True)
class ImportedSolution:
    """Result of :func:`import_gc_images`.

    Attributes
    ----------
    solution : Solution
        The fitted solution (``table_origin="imported"``).
    rms_x, rms_y, max_x, max_y : float
        Rms and largest absolute residual (image value minus the fitted solution's value)
        over all pixels, meta-frame pixels.
    n_pixels : int
        Pixels used.
    """

    solution: Solution
    rms_x: float
    rms_y: float
    max_x: float
    max_y: float
    n_pixels: int


def _open_image(image: Any, coordinate: str, chip: int, filter: str):
    """Return (array-like (2051, 4096), header or None); checks header keywords."""
    header = None
    if isinstance(image, (str, os.PathLike)):
        hdul = fits.open(image, memmap=True)
        data, header = hdul[0].data, hdul[0].header
    elif isinstance(image, fits.HDUList):
        data, header = image[0].data, image[0].header
    elif isinstance(image, (fits.PrimaryHDU, fits.ImageHDU)):
        data, header = image.data, image.header
    else:
        data = np.asarray(image)
    if data is None or tuple(data.shape) != (CHIP_SHAPE_XY[1], CHIP_SHAPE_XY[0]):
        shape = None if data is None else data.shape
        raise ValueError(f"{coordinate} image must be {CHIP_SHAPE_XY[0]} x {CHIP_SHAPE_XY[1]} "
                         f"(numpy shape {(CHIP_SHAPE_XY[1], CHIP_SHAPE_XY[0])}), got {shape}")
    if header is not None:
        if "FILTER" in header and normalize_filter(str(header["FILTER"])) != filter:
            raise ValueError(f"{coordinate} image is for filter {header['FILTER']}, not "
                             f"{filter}")
        if "CHIP" in header and int(header["CHIP"]) != chip:
            raise ValueError(f"{coordinate} image is for chip {header['CHIP']}, not {chip}")
        if "COORD" in header and str(header["COORD"]).upper() != coordinate.upper():
            raise ValueError(f"image passed as the {coordinate} image holds coordinate "
                             f"{header['COORD']}")
    return data, header


def _table_weights(grid: LithographicGrid, x: np.ndarray, y: np.ndarray):
    """Node indices (n, 4) and bilinear weights (n, 4) of each point (zone of the point).

    Read off the table kernel itself: interpolating the tables ``i`` (column index) and
    ``j`` (row index) gives ``i0 + t`` and ``j0 + s`` exactly, since the two nodes of an
    interval are consecutive columns (rows) of one zone. ``i0 = ceil(.) - 1``, weight
    ``t`` in (0, 1]: a point on a node is given weight 1 there (and 0 on the node before,
    clipped into the table).
    """
    ny, nx = grid.shape
    cols, rows = np.meshgrid(np.arange(nx, dtype=float), np.arange(ny, dtype=float))
    fi, fj = grid.interpolate(cols, rows, x, y)
    i0 = np.ceil(fi).astype(int) - 1
    j0 = np.ceil(fj).astype(int) - 1
    tx, ty = fi - i0, fj - j0
    i1, j1 = i0 + 1, j0 + 1
    i0, j0 = np.maximum(i0, 0), np.maximum(j0, 0)
    idx = np.stack([j0 * nx + i0, j0 * nx + i1, j1 * nx + i0, j1 * nx + i1], axis=1)
    wts = np.stack([(1 - ty) * (1 - tx), (1 - ty) * tx, ty * (1 - tx), ty * tx], axis=1)
    return idx, wts


def _accumulate(normal, rhs, basis, idx, wts, target, *, table_block: bool):
    """Add one block's normal equations (dense polynomial part, bilinear table part).

    The table-table block and the table's right-hand side do not depend on the polynomial's
    basis; they are added only if ``table_block``.
    """
    n_poly = basis.shape[1]
    n_nodes = normal.shape[0] - n_poly
    normal[:n_poly, :n_poly] += basis.T @ basis
    rhs[:n_poly] += basis.T @ target
    cross = np.zeros((n_poly, n_nodes))
    tt = np.zeros(n_nodes * n_nodes) if table_block else None
    for a in range(4):
        ia, wa = idx[:, a], wts[:, a]
        for k in range(n_poly):
            cross[k] += np.bincount(ia, basis[:, k] * wa, minlength=n_nodes)
        if not table_block:
            continue
        for c in range(2):
            rhs[n_poly:, c] += np.bincount(ia, wa * target[:, c], minlength=n_nodes)
        for b in range(4):
            tt += np.bincount(ia * n_nodes + idx[:, b], wa * wts[:, b],
                              minlength=n_nodes * n_nodes)
    normal[:n_poly, n_poly:] += cross
    normal[n_poly:, :n_poly] += cross.T
    if table_block:
        normal[n_poly:, n_poly:] += tt.reshape(n_nodes, n_nodes)


class _Blocks:
    """Row blocks of a pair of images: raw pixel centres and the corrected positions the
    images imply (meta -> chip frame through the held linear terms), paper convention."""

    def __init__(self, xdata, ydata, to_chip, grid, block_rows: int):
        self.xdata, self.ydata, self.to_chip = xdata, ydata, to_chip
        self.grid = grid
        self.block_rows = block_rows
        nx, self.ny = CHIP_SHAPE_XY
        self.xs = np.arange(nx) + 0.5

    def __iter__(self):
        for j0 in range(0, self.ny, self.block_rows):
            j1 = min(j0 + self.block_rows, self.ny)
            gx, gy = np.meshgrid(self.xs, np.arange(j0, j1) + 0.5)
            gx, gy = gx.ravel(), gy.ravel()
            X = np.asarray(self.xdata[j0:j1], dtype=float).ravel()
            Y = np.asarray(self.ydata[j0:j1], dtype=float).ravel()
            if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
                raise ValueError(f"images hold non-finite values in rows {j0}..{j1 - 1}")
            yield gx, gy, X, Y


#: Table patterns a cubic carries exactly too (see the module docstring): 1 and y~.
_GAUGE_TERMS = (0, 2)


def _fit_pass(blocks: _Blocks, table: Correction | None, cache: dict):
    """One linear least-squares pass: ``H - x = T(x) + P(u)`` with the basis at ``u`` of
    ``table`` (``u = x`` if None); the table held orthogonal to 1 and y~ over its nodes.
    Returns (poly (10, 2), nodes (n_nodes, 2)); ``cache`` keeps the table-table block
    (3.7 MB) from the first pass."""
    grid = blocks.grid
    n_nodes = grid.shape[0] * grid.shape[1]
    n_poly = 10
    n_cols = n_poly + n_nodes
    normal = np.zeros((n_cols, n_cols))
    rhs = np.zeros((n_cols, 2))
    first = "table" not in cache
    for gx, gy, X, Y in blocks:
        hx, hy = blocks.to_chip(X, Y)
        idx, wts = _table_weights(grid, gx, gy)
        target = np.stack([hx - gx, hy - gy], axis=1)
        u, v = (gx, gy) if table is None else table.table_corrected(gx, gy)
        _accumulate(normal, rhs, poly_basis(u, v), idx, wts, target, table_block=first)
    if first:
        cache["table"] = (normal[n_poly:, n_poly:].copy(), rhs[n_poly:].copy())
    else:
        normal[n_poly:, n_poly:], rhs[n_poly:] = cache["table"]
    gyn, gxn = np.meshgrid(grid.y_nodes, grid.x_nodes, indexing="ij")
    constraint = np.zeros((len(_GAUGE_TERMS), n_cols))
    constraint[:, n_poly:] = poly_basis(gxn, gyn)[:, _GAUGE_TERMS].T
    m = len(_GAUGE_TERMS)
    kkt = np.block([[normal, constraint.T], [constraint, np.zeros((m, m))]])
    scale = np.sqrt(np.diag(normal)).max()
    kkt[:n_cols, n_cols:] *= scale
    kkt[n_cols:, :n_cols] *= scale
    sol = np.linalg.solve(kkt, np.vstack([rhs, np.zeros((m, 2))]))[:n_cols]
    return sol[:n_poly], sol[n_poly:]


def import_gc_images(x_image: Any, y_image: Any, chip: int, filter: str, *,
                     linear: LinearTerms | None = None, block_rows: int = 32,
                     passes: int = 3) -> ImportedSolution:
    """Fit a released-form solution to a pair of image-format files (Sect. 6).

    Parameters
    ----------
    x_image, y_image : path, HDUList, HDU or array
        The X and Y images of one chip, numpy shape ``(2051, 4096)``; pixel ``[j, i]`` holds
        the meta-frame coordinate of the pixel centre ``(i + 0.5, j + 0.5)``, paper
        convention. Header keywords FILTER, CHIP and COORD, when present, must match.
    chip : int
        1 or 2 (the paper's chip[1]/chip[2]).
    filter : str
        Filter name.
    linear : LinearTerms, optional
        Linear terms to hold (see the module docstring); default those in the x image's
        header (written by :func:`export_gc_images`), else the bundled ones. The fitted
        translation replaces ``DX, DY`` (chip 1) or ``dx, dy`` (chip 2).
    block_rows : int
        Rows processed at a time.
    passes : int
        Least-squares passes (the polynomial's basis at the previous pass's table-corrected
        positions; each pass gains a factor ~100).

    Returns
    -------
    ImportedSolution
        The solution and the residual rms and max over all pixels (meta-frame pixels).
    """
    chip = normalize_chip(chip)
    filter = normalize_filter(filter)
    xdata, xhdr = _open_image(x_image, "x", chip, filter)
    ydata, _ = _open_image(y_image, "y", chip, filter)
    if linear is None:
        if xhdr is not None and all(k in xhdr for k in _LINEAR_KEYS.values()):
            linear = LinearTerms(**{n: float(xhdr[k]) for n, k in _LINEAR_KEYS.items()})
        else:
            linear = bundled_solution(filter, chip).linear
    grid = LithographicGrid.for_chip(chip)
    base = bundled_solution(filter, chip).replace(linear=linear, a=(0.0,) * 9, b=(0.0,) * 9,
                                                  table_origin="imported", provenance={})
    blocks = _Blocks(xdata, ydata, meta_to_chip_model(base), grid, block_rows)
    table, cache = None, {}
    for _ in range(max(1, int(passes))):
        poly, nodes = _fit_pass(blocks, table, cache)
        table = Correction(base.replace(table_x=nodes[:, 0].reshape(grid.shape),
                                        table_y=nodes[:, 1].reshape(grid.shape)))
    offset = poly[0]  # a translation of the corrected frame: into the linear terms
    if chip == 1:
        linear = LinearTerms(linear.dx, linear.dy, linear.A, linear.B, linear.C, linear.D,
                             linear.scale, float(linear.DX + offset[0]),
                             float(linear.DY + offset[1]))
    else:
        shift = affine_from_linear_terms(linear)[:, :2] @ offset
        linear = LinearTerms(float(linear.dx + shift[0]), float(linear.dy + shift[1]),
                             linear.A, linear.B, linear.C, linear.D, linear.scale,
                             linear.DX, linear.DY)
    solution = table.solution.replace(a=tuple(map(float, poly[1:, 0])),
                                      b=tuple(map(float, poly[1:, 1])), linear=linear)
    # Residuals (image minus the fitted solution), meta-frame pixels.
    meta = chip_to_meta_model(solution)
    correction = Correction(solution)
    sum2 = np.zeros(2)
    peak = np.zeros(2)
    for gx, gy, X, Y in blocks:
        MX, MY = meta(*correction.corrected(gx, gy))
        res = np.stack([X - MX, Y - MY], axis=1)
        sum2 += np.sum(res * res, axis=0)
        peak = np.maximum(peak, np.abs(res).max(axis=0))
    n_pix = CHIP_SHAPE_XY[0] * CHIP_SHAPE_XY[1]
    rms = np.sqrt(sum2 / n_pix)
    provenance = {"source": "image format (Bellini et al. 2011, Sect. 6)",
                  "form": "released (table at the raw position, polynomial at the "
                          "table-corrected position)",
                  "rms": f"{rms[0]:.2e}, {rms[1]:.2e} px"}
    if xhdr is not None:
        provenance["header_origin"] = str(xhdr.get("ORIGIN", ""))
    solution = solution.replace(provenance=provenance)
    return ImportedSolution(solution, float(rms[0]), float(rms[1]), float(peak[0]),
                            float(peak[1]), n_pix)
