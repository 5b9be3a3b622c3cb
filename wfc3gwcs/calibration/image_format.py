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
and, for chip[2], ``dx, dy, A, B, C, D``) trade off against the polynomial's linear terms,
and the table against the polynomial. The import therefore takes the linear terms as given
(``linear``: by default those the export wrote in the header, else the bundled Table 3
values), fits the table orthogonal to the 10 polynomial functions (the canonical gauge of
:mod:`~wfc3gwcs.calibration.gauge`), fits all 9 polynomial coefficients per coordinate
(``a_1, a_2`` come out 0 when the linear terms match the images'), and absorbs a constant
offset into ``DX, DY`` (chip[1]) or ``dx, dy`` (chip[2]). A solution in the canonical gauge
is recovered term by term; any other is recovered as the same map with its table's polynomial
part moved into the polynomial.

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

from ..conventions import CHIP_SHAPE_XY, POLY_CENTRE
from ..distortion import chip_to_meta_model
from ..models.linear import PHI_NORM
from ..models.lithographic import LithographicGrid
from ..solution import LinearTerms, Solution, bundled_solution, normalize_chip, normalize_filter
from .gauge import evaluate_correction, poly_basis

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
        streams = [fits.StreamingHDU(p, _header(sol, c)) for p, c in zip(paths, "xy",
                                                                            strict=True)]
        try:
            for j0 in range(0, ny, block_rows):
                rows = np.arange(j0, min(j0 + block_rows, ny)) + 0.5
                gx, gy = np.meshgrid(xs, rows)
                dx, dy = evaluate_correction(sol, gx, gy)
                X, Y = meta(gx + dx, gy + dy)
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
    """Node indices (n, 4) and bilinear weights (n, 4) of each point (zone of the point)."""
    i0, i1, tx, _ = grid._interval("x", x, grid.zone("x", x))
    j0, j1, ty, _ = grid._interval("y", y, grid.zone("y", y))
    nx = grid.shape[1]
    idx = np.stack([j0 * nx + i0, j0 * nx + i1, j1 * nx + i0, j1 * nx + i1], axis=1)
    wts = np.stack([(1 - ty) * (1 - tx), (1 - ty) * tx, ty * (1 - tx), ty * tx], axis=1)
    return idx, wts


def _accumulate(normal, rhs, basis, idx, wts, target):
    """Add one block's normal equations (dense polynomial part, bilinear table part)."""
    n_poly = basis.shape[1]
    n_nodes = normal.shape[0] - n_poly
    normal[:n_poly, :n_poly] += basis.T @ basis
    rhs[:n_poly] += basis.T @ target
    cross = np.zeros((n_poly, n_nodes))
    tt = np.zeros(n_nodes * n_nodes)
    for a in range(4):
        ia, wa = idx[:, a], wts[:, a]
        for k in range(n_poly):
            cross[k] += np.bincount(ia, basis[:, k] * wa, minlength=n_nodes)
        for c in range(2):
            rhs[n_poly:, c] += np.bincount(ia, wa * target[:, c], minlength=n_nodes)
        for b in range(4):
            tt += np.bincount(ia * n_nodes + idx[:, b], wa * wts[:, b],
                              minlength=n_nodes * n_nodes)
    normal[:n_poly, n_poly:] += cross
    normal[n_poly:, :n_poly] += cross.T
    normal[n_poly:, n_poly:] += tt.reshape(n_nodes, n_nodes)


def _block(grid, xdata, ydata, j0, j1, xs):
    gx, gy = np.meshgrid(xs, np.arange(j0, j1) + 0.5)
    basis = poly_basis(gx, gy)
    idx, wts = _table_weights(grid, gx.ravel(), gy.ravel())
    target = np.stack([np.asarray(xdata[j0:j1], dtype=float).ravel() - gx.ravel(),
                       np.asarray(ydata[j0:j1], dtype=float).ravel() - gy.ravel()], axis=1)
    if not np.all(np.isfinite(target)):
        raise ValueError(f"images hold non-finite values in rows {j0}..{j1 - 1}")
    return basis, idx, wts, target


def import_gc_images(x_image: Any, y_image: Any, chip: int, filter: str, *,
                     linear: LinearTerms | None = None, block_rows: int = 32
                     ) -> ImportedSolution:
    """Fit a solution to a pair of image-format files (Sect. 6) by linear least squares.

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
        header (written by :func:`export_gc_images`), else the bundled Table 3 values. The
        fitted constant offset replaces ``DX, DY`` (chip 1) or ``dx, dy`` (chip 2).
    block_rows : int
        Rows processed at a time.

    Returns
    -------
    ImportedSolution
        The solution and the residual rms and max over all pixels.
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
    n_nodes = grid.shape[0] * grid.shape[1]
    n_poly = 10
    n_cols = n_poly + n_nodes
    normal = np.zeros((n_cols, n_cols))
    rhs = np.zeros((n_cols, 2))
    nx, ny = CHIP_SHAPE_XY
    xs = np.arange(nx) + 0.5
    for j0 in range(0, ny, block_rows):
        basis, idx, wts, target = _block(grid, xdata, ydata, j0, min(j0 + block_rows, ny), xs)
        _accumulate(normal, rhs, basis, idx, wts, target)
    # Table orthogonal to the 10 polynomial functions over the grid points.
    gyn, gxn = np.meshgrid(grid.y_nodes, grid.x_nodes, indexing="ij")
    constraint = np.zeros((n_poly, n_cols))
    constraint[:, n_poly:] = poly_basis(gxn, gyn).T
    kkt = np.block([[normal, constraint.T], [constraint, np.zeros((n_poly, n_poly))]])
    scale = np.sqrt(np.diag(normal)).max()
    kkt[:n_cols, n_cols:] *= scale
    kkt[n_cols:, :n_cols] *= scale
    sol = np.linalg.solve(kkt, np.vstack([rhs, np.zeros((n_poly, 2))]))[:n_cols]
    # Residuals, second pass.
    sum2 = np.zeros(2)
    peak = np.zeros(2)
    for j0 in range(0, ny, block_rows):
        basis, idx, wts, target = _block(grid, xdata, ydata, j0, min(j0 + block_rows, ny), xs)
        model = basis @ sol[:n_poly] + np.einsum("na,nac->nc", wts, sol[n_poly:][idx])
        res = target - model
        sum2 += np.sum(res * res, axis=0)
        peak = np.maximum(peak, np.abs(res).max(axis=0))
    n_pix = nx * ny
    # F(x) - x = beta . phi + U, with F = G(x + P + T), G affine from the linear terms.
    base = bundled_solution(filter, chip).replace(linear=linear, a=(0.0,) * 9, b=(0.0,) * 9)
    meta = chip_to_meta_model(base)
    g_lin = np.array(meta.matrix.value) if hasattr(meta, "matrix") else None
    if g_lin is None:  # compound chip2_to_chip1 | to_meta
        m1, m2 = meta[0], meta[1]
        g_lin = np.array(m2.matrix.value) @ np.array(m1.matrix.value)
        g_t = np.array(m2.matrix.value) @ np.array(m1.translation.value) + np.array(
            m2.translation.value)
    else:
        g_t = np.array(meta.translation.value)
    g_inv = np.linalg.inv(g_lin)
    beta = sol[:n_poly].T  # (2, 10)
    table = sol[n_poly:].T  # (2, n_nodes)
    # H(x) = G^-1(F(x)) = G^-1 (x + beta.phi + U - g_t); H - x = poly + table.
    (cx, cy), norm = POLY_CENTRE, (2048.0, 1024.0)
    ident = np.zeros((2, n_poly))  # x = cx + 2048 x~, y = cy + 1024 y~ in the basis
    ident[0, 0], ident[0, 1] = cx, norm[0]
    ident[1, 0], ident[1, 2] = cy, norm[1]
    h = g_inv @ (ident + beta)
    h[:, 0] -= g_inv @ g_t
    h -= ident
    tab = g_inv @ table
    a, b = h[0, 1:], h[1, 1:]
    offset = h[:, 0]  # constant correction: absorbed by the linear terms
    if chip == 1:
        s = linear.scale
        linear = LinearTerms(linear.dx, linear.dy, linear.A, linear.B, linear.C, linear.D,
                             linear.scale, float(linear.DX + s * offset[0]),
                             float(linear.DY + s * offset[1]))
    else:
        nx_, ny_ = PHI_NORM
        lam = np.array([[1 + linear.A / nx_, linear.B / ny_],
                        [linear.C / nx_, 1 + linear.D / ny_]])
        shift = lam @ offset
        linear = LinearTerms(float(linear.dx + shift[0]), float(linear.dy + shift[1]),
                             linear.A, linear.B,
                             linear.C, linear.D, linear.scale, linear.DX, linear.DY)
    provenance = {"source": "image format (Bellini et al. 2011, Sect. 6)",
                  "rms": f"{np.sqrt(sum2[0] / n_pix):.2e}, {np.sqrt(sum2[1] / n_pix):.2e} px"}
    if xhdr is not None:
        provenance["header_origin"] = str(xhdr.get("ORIGIN", ""))
    solution = Solution(filter, chip, tuple(a), tuple(b), linear,
                        table_x=tab[0].reshape(grid.shape), table_y=tab[1].reshape(grid.shape),
                        table_origin="imported", provenance=provenance)
    return ImportedSolution(solution, float(np.sqrt(sum2[0] / n_pix)),
                            float(np.sqrt(sum2[1] / n_pix)), float(peak[0]), float(peak[1]),
                            n_pix)
