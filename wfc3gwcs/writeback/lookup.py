"""A FITS WCS for one chip: TAN-SIP plus look-up tables that keep the lithographic jumps.

SIP alone is a polynomial and cannot carry the look-up table of Bellini et al. (2011), whose
values jump at the CCD's lithographic lines. This module approximates a pipeline WCS by
the three pieces ``astropy.wcs`` (and so drizzlepac/stwcs) evaluate, in their order::

    p'  = p + D2IM(p)                       # detector -> image, look-up (D2IMARR)
    foc = p' + SIP(p' - CRPIX) + CPDIS(p')   # SIP + "distortion paper" look-up (WCSDVARR)
    sky = TAN(CD (foc - CRPIX)) about CRVAL

* **SIP** is fitted (by ``gwcs.WCS.to_fits_sip``) to the *smooth* part: the same solution
  with zero look-up tables, i.e. polynomial + linear terms + projection.
* **CPDIS** holds what is left (the tables, and the last 1e-7 px of SIP) sampled every
  pixel in x and every ``table_step`` pixels in y; the x nodes are pixel edges, so the
  vertical lines ``x = 23.5 + 675 k`` (paper convention, i.e. integer FITS columns) lie
  in the middle of a cell and a jump is spread over +/- 0.5 px only.
* **D2IM** fixes the one CPDIS cell that straddles the horizontal line (y = 911 or 1140,
  paper convention): a band of rows every pixel, zero on its edge rows (and therefore, as
  the look-up clamps, zero outside it), solved so the whole chain reproduces the pipeline
  there.

Both look-up tables are bilinear on a 1-px grid where the jumps are, so away from a line
(> 1 px) they are exact up to the curvature of the tables between nodes. The error of the
result against the pipeline WCS is measured on a dense grid that is *not* aligned with the
table nodes and recorded in the header.

Pixel conventions: table nodes and header keywords are FITS (1-based); line positions and
check grids are given in image pixels, astropy convention (0-based), unless named ``paper``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from astropy.coordinates import SkyCoord
from astropy.io import fits
from astropy.wcs import WCS as FitsWCS
from astropy.wcs import DistortionLookupTable, FITSFixedWarning
from gwcs import WCS

from ..models.lithographic import LithographicGrid
from ..pointing.pointing import Pointing
from ..solution import Solution, bundled_solution
from ..wcs.pipeline import build_wcs
from .export import meta_scale

__all__ = [
    "CHECK_STEP",
    "LINE_MARGIN",
    "TABLE_STEP",
    "ChipFitsWCS",
    "chip_fits_wcs",
    "fits_approximation",
    "lithographic_lines",
    "wcs_to_fits",
]

#: Default step in y (pixels) of the CPDIS table (it is 1 px in x).
TABLE_STEP: int = 8

#: Default step (pixels) of the dense check grid; not an integer, so the grid does not
#: sit on the table nodes.
CHECK_STEP: float = 3.37

#: Points within this distance (pixels) of a lithographic line are left out of the
#: ``max_px`` figure (a jump cannot be represented closer than one table cell).
LINE_MARGIN: float = 1.0

#: Below this max error (pixels) on the check grid, SIP alone is written (no tables).
SIP_ONLY_TOLERANCE: float = 1e-3

#: Distances (pixels, either side) from each lithographic line at which the error is also
#: checked: the uniform grid alone seldom comes within a pixel of a line, where the FITS
#: tables spread the jump over one cell and the error is largest.
LINE_OFFSETS: tuple[float, ...] = (0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.75, 0.9)


def lithographic_lines(chip: int, ltv: tuple[float, float] = (0.0, 0.0)
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(x_lines, y_lines)``: the lithographic lines of ``chip`` in image pixels.

    Image pixels in the astropy convention (0-based) of an image with offset ``ltv``
    (image = full chip + LTV); from the paper's lines (Sect. 3) via
    :class:`~wfc3gwcs.models.LithographicGrid`.
    """
    grid = LithographicGrid.for_chip(chip)
    x = np.asarray(grid.x_edges[1:-1], dtype=float) - 0.5 + ltv[0]
    y = np.asarray(grid.y_edges[1:-1], dtype=float) - 0.5 + ltv[1]
    return x, y


@dataclass
class ChipFitsWCS:
    """The FITS WCS approximating one chip's pipeline WCS, and its measured error.

    Attributes
    ----------
    wcs : astropy.wcs.WCS
        TAN-SIP with ``cpdis1/2`` and ``det2im1/2`` look-up tables (or SIP only).
    rms_px : float
        Rms error over the points of the uniform check grid farther than
        :data:`LINE_MARGIN` from a lithographic line, pixels.
    max_px : float
        Max error over the points farther than :data:`LINE_MARGIN` from a lithographic line.
    max_all_px : float
        Max error over every point checked, including the points every
        :data:`LINE_OFFSETS` either side of each line (next to a line the FITS tables
        spread the solution's jump over one table cell: the error there is largest).
    rms_all_px : float
        Rms error over every point of the uniform check grid, the lines' neighbourhood
        included at the grid's own density.
    n : int
        Points checked (the uniform grid and the points next to the lines).
    check_step : float
        Step of the check grid, pixels.
    sip_degree : int
        Degree of the SIP polynomial.
    tables : bool
        Whether look-up tables are present.
    notes : list of str
        What was done (sizes of the tables, ...).
    """

    wcs: FitsWCS
    rms_px: float
    max_px: float
    max_all_px: float
    rms_all_px: float
    n: int
    check_step: float
    sip_degree: int
    tables: bool
    notes: list[str] = field(default_factory=list)

    def header_and_extensions(self, first_extver: int = 1
                              ) -> tuple[fits.Header, list[fits.ImageHDU]]:
        """Return the WCS keywords and the ``WCSDVARR``/``D2IMARR`` extensions.

        The keywords are in the form stwcs and drizzlepac write themselves: a ``CDi_j``
        matrix (no ``PCi_j``/``CDELTi``) and the forward SIP only (no ``AP``/``BP``).
        ``first_extver``: EXTVER of this chip's first table of each kind (the tables of
        axis 1 and 2 get ``first_extver`` and ``first_extver + 1``), so the chips of one
        file do not share EXTVERs (stwcs numbers them 1, 2 for SCI,1 and 3, 4 for SCI,2).
        Keywords added: ``CPERRj``/``D2IMERRj`` (largest table value, pixels) and the
        error figures (pixels) ``DPERRRMS``/``DPERRMAX`` (every point, the lines'
        neighbourhood included), ``DPERRFRM``/``DPERRFMX`` (farther than
        :data:`LINE_MARGIN` from a line) and ``DPERRSTP`` (the check grid's step). They
        start with ``DP``, as the distortion keywords do, so that drizzlepac drops them
        from its products as it drops ``DPj``: a drizzled image does not inherit a
        chip's figures.
        """
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FITSFixedWarning)
            hdulist = self.wcs.to_fits(relax=True)
        header = cd_form(hdulist[0].header)
        for key in ("NAXIS", "NAXIS1", "NAXIS2", "EXTEND", "SIMPLE", "BITPIX"):
            header.remove(key, ignore_missing=True)
        exts = []
        for hdu in hdulist[1:]:
            kind = "DP" if hdu.name == "WCSDVARR" else "D2IM"
            num = int(hdu.ver)
            extver = first_extver + num - 1
            header[f"{kind}{num}.EXTVER"] = extver
            hdu.ver = extver
            err = float(np.max(np.abs(hdu.data)))
            key = f"CPERR{num}" if kind == "DP" else f"D2IMERR{num}"
            header[key] = (err, "[pix] largest value of the look-up table")
            exts.append(hdu)
        far = f">{LINE_MARGIN:g} px from a litho line"
        header["DPERRRMS"] = (self.rms_all_px, "[pix] rms error vs wfc3gwcs, whole chip")
        header["DPERRMAX"] = (self.max_all_px, "[pix] max error vs wfc3gwcs, lines included")
        header["DPERRFRM"] = (self.rms_px, f"[pix] rms error {far}")
        header["DPERRFMX"] = (self.max_px, f"[pix] max error {far}")
        header["DPERRSTP"] = (self.check_step, "[pix] step of the check grid")
        return header, exts


def cd_matrix(header: fits.Header, key: str = "") -> np.ndarray:
    """Return the ``CD`` matrix (2 x 2) of WCS ``key`` of ``header``, whichever form it is in.

    ``CDi_j`` if present, else ``CDELTi * PCi_j`` (FITS defaults: ``PCi_j`` the unit
    matrix, ``CDELTi`` 1). Read from the keywords (no WCS parsed).
    """
    key = key.strip()
    if all(f"CD{i}_{j}{key}" in header for i in (1, 2) for j in (1, 2)):
        return np.array([[float(header[f"CD{i}_{j}{key}"]) for j in (1, 2)] for i in (1, 2)])
    cdelt = [float(header.get(f"CDELT{i}{key}", 1.0)) for i in (1, 2)]
    return np.array([[cdelt[i - 1] * float(header.get(f"PC{i}_{j}{key}", float(i == j)))
                      for j in (1, 2)] for i in (1, 2)])


def cd_form(header: fits.Header) -> fits.Header:
    """Return ``header`` with its ``PCi_j``/``CDELTi`` (primary key) written as ``CDi_j``.

    ``CDi_j = CDELTi * PCi_j`` (:func:`cd_matrix`). wcslib gives ``PC`` priority over
    ``CD`` when both are present, so a tool that writes ``CD`` into a copy of the header
    (drizzlepac does) would be shadowed by a ``PC`` left behind; stwcs writes ``CD`` alone
    for the same reason.
    """
    out = header.copy()
    cd = cd_matrix(out)
    for i in (1, 2):
        for j in (1, 2):
            out.set(f"CD{i}_{j}", cd[i - 1, j - 1], f"partial of axis {i} w.r.t. pixel {j}",
                    after=f"PC{i}_{j}" if f"PC{i}_{j}" in out else None)
    for i in (1, 2):
        out.remove(f"CDELT{i}", ignore_missing=True)
        for j in (1, 2):
            out.remove(f"PC{i}_{j}", ignore_missing=True)
    return out


def _sky_error_px(truth: WCS, approx: FitsWCS, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    ra, dec = truth(x, y)
    ra_f, dec_f = approx.all_pix2world(x, y, 0)
    sep = SkyCoord(ra, dec, unit="deg").separation(SkyCoord(ra_f, dec_f, unit="deg"))
    return sep.to_value("arcsec") / meta_scale(truth)


def _check_grid(shape: tuple[int, int], step: float) -> tuple[np.ndarray, np.ndarray]:
    ny, nx = shape
    xs = np.append(np.arange(-0.5 + step / 2, nx - 0.5, step), nx - 0.5 - 1e-9)
    ys = np.append(np.arange(-0.5 + step / 2, ny - 0.5, step), ny - 0.5 - 1e-9)
    return np.meshgrid(xs, ys)


def _line_points(shape: tuple[int, int], lines: tuple[np.ndarray, np.ndarray], step: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Points :data:`LINE_OFFSETS` either side of each line on the image, every ``step``
    px along it (image pixels, astropy convention)."""
    ny, nx = shape
    offsets = np.concatenate([-np.array(LINE_OFFSETS), LINE_OFFSETS])
    xs, ys = [], []
    along_y = np.arange(-0.5 + step / 2, ny - 0.5, step)
    along_x = np.arange(-0.5 + step / 2, nx - 0.5, step)
    for xl in lines[0]:
        px, py = np.meshgrid(xl + offsets, along_y)
        keep = (px > -0.5) & (px < nx - 0.5)
        xs.append(px[keep])
        ys.append(py[keep])
    for yl in lines[1]:
        px, py = np.meshgrid(along_x, yl + offsets)
        keep = (py > -0.5) & (py < ny - 0.5)
        xs.append(px[keep])
        ys.append(py[keep])
    if not xs:
        return np.empty(0), np.empty(0)
    return np.concatenate(xs), np.concatenate(ys)


def _focal(w: FitsWCS, ra: np.ndarray, dec: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Focal-plane coordinates (FITS pixels, CRPIX included) of sky positions under ``w``."""
    return w.wcs_world2pix(ra, dec, 1)


def _truth_sky(truth: WCS, X: np.ndarray, Y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sky of FITS pixels ``X, Y`` (may lie just beyond the image; extrapolated rows)."""
    nx = truth.pixel_shape[0]
    x = np.clip(X - 1.0, -0.5 + 1e-6, nx - 0.5 - 1e-6)  # half-pixel nodes on the edges
    ra, dec = truth(x, Y - 1.0, with_bounding_box=False)
    ra, dec = np.array(ra, dtype=float), np.array(dec, dtype=float)
    bad = ~(np.isfinite(ra) & np.isfinite(dec))
    if bad.any():  # nodes past the chip edge: extrapolate linearly along y from inside
        rows = np.flatnonzero(bad.any(axis=1))
        good = np.flatnonzero(~bad.any(axis=1))
        if good.size < 2:
            raise ValueError("the table grid has fewer than two rows on the chip")
        for r in rows:
            a, b = (good[:2] if r < good[0] else good[-2:])
            t = (r - a) / (b - a)
            ra[r] = ra[a] + t * (ra[b] - ra[a])
            dec[r] = dec[a] + t * (dec[b] - dec[a])
    return ra, dec


def _cpdis(w: FitsWCS, truth: WCS, shape: tuple[int, int], step: int
           ) -> tuple[np.ndarray, np.ndarray, float]:
    """Residual after SIP on nodes every 1 px in x and ``step`` px in y (FITS).

    The x nodes are pixel edges (FITS 0.5, 1.5, ...), so a vertical line (integer FITS x)
    is in the middle of a cell and its jump is spread over +/- 0.5 px only.
    """
    ny, nx = shape
    X = np.arange(0.5, nx + 1.0)
    Y = 1.0 + step * np.arange(int(np.ceil((ny - 1) / step)) + 1)
    XX, YY = np.meshgrid(X, Y)
    ra, dec = _truth_sky(truth, XX, YY)
    fx, fy = _focal(w, ra, dec)
    sra, sdec = w.all_pix2world(XX, YY, 1)
    sx, sy = _focal(w, sra, sdec)
    return (fx - sx).astype(np.float32), (fy - sy).astype(np.float32), float(Y[0])


def _d2im_band(w: FitsWCS, truth: WCS, shape: tuple[int, int], y_line_fits: float,
               y_first: float, step: int, iterations: int = 8):
    """D2IM rows (every pixel) over the CPDIS cell that holds the line ``y_line_fits``."""
    nx = shape[1]
    ya = y_first + step * np.floor((y_line_fits - y_first) / step)
    Y = ya + np.arange(step + 1, dtype=float)
    X = np.arange(0.5, nx + 1.0)
    XX, YY = np.meshgrid(X, Y)
    tx, ty = _focal(w, *_truth_sky(truth, XX, YY))
    vx, vy = np.zeros_like(XX), np.zeros_like(YY)
    for _ in range(iterations):
        ra, dec = w.all_pix2world(XX + vx, YY + vy, 1)
        fx, fy = _focal(w, ra, dec)
        vx, vy = vx + (tx - fx), vy + (ty - fy)
    vx[[0, -1]], vy[[0, -1]] = 0.0, 0.0  # zero edges: the clamped look-up is 0 outside
    return vx.astype(np.float32), vy.astype(np.float32), float(ya)


def fits_approximation(truth: WCS, smooth: WCS, *, lines: tuple[np.ndarray, np.ndarray],
                       table_step: int = TABLE_STEP, check_step: float = CHECK_STEP,
                       tables: bool | str = "auto", max_pix_error: float = 1e-5
                       ) -> ChipFitsWCS:
    """Return the TAN-SIP + look-up-table FITS WCS approximating ``truth`` (one chip).

    Parameters
    ----------
    truth : gwcs.WCS
        The pipeline WCS to reproduce (detector pixels 0-based -> ICRS degrees), with its
        image as bounding box.
    smooth : gwcs.WCS
        The same WCS without the look-up table (SIP is fitted to it).
    lines : (array, array)
        x and y positions of the lithographic lines, image pixels, astropy convention.
    table_step : int
        Step in y of the CPDIS table, pixels (1 px in x).
    check_step : float
        Step of the dense check grid, pixels.
    tables : bool or "auto"
        Write look-up tables; ``"auto"``: only if SIP alone is off by more than
        :data:`SIP_ONLY_TOLERANCE` somewhere on the check grid.
    max_pix_error : float
        Max error of the SIP fit to ``smooth`` on gwcs's fit grid, pixels.

    Returns
    -------
    ChipFitsWCS
    """
    if int(table_step) != table_step or table_step < 2:
        raise ValueError(f"table_step must be an integer >= 2, got {table_step!r}")
    table_step = int(table_step)
    nx, ny = truth.pixel_shape
    shape = (ny, nx)
    # the forward SIP only: stwcs/drizzlepac write no AP/BP, and drizzlepac leaves them in a
    # drizzled product's header, where astropy.wcs would read a distortion-only inverse
    header = smooth.to_fits_sip(max_pix_error=max_pix_error, max_inv_pix_error=None)
    degree = int(header["A_ORDER"])
    for key in ("WCSNAME", "SIPMXERR", "SIPIVERR", "MJDREF"):
        header.remove(key, ignore_missing=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FITSFixedWarning)
        w = FitsWCS(header)
    w.pixel_shape = (nx, ny)
    x, y = _check_grid(shape, check_step)
    near = np.zeros(x.shape, dtype=bool)
    for xl in lines[0]:
        near |= np.abs(x - xl) <= LINE_MARGIN
    for yl in lines[1]:
        near |= np.abs(y - yl) <= LINE_MARGIN
    lx, ly = _line_points(shape, lines, check_step)
    x, y = np.concatenate([x.ravel(), lx]), np.concatenate([y.ravel(), ly])
    uniform = np.arange(x.size) < near.size
    near = np.concatenate([near.ravel(), np.ones(lx.size, dtype=bool)])
    err = _sky_error_px(truth, w, x, y)
    notes = [f"SIP degree {degree} fitted to the solution without look-up tables"]
    use_tables = tables if isinstance(tables, bool) else bool(err.max() > SIP_ONLY_TOLERANCE)
    if tables not in (True, False, "auto"):
        raise ValueError(f"tables must be True, False or 'auto', got {tables!r}")
    if use_tables:
        cx, cy, y_first = _cpdis(w, truth, shape, table_step)
        crval = (0.5, y_first)
        w.cpdis1 = DistortionLookupTable(cx, (1.0, 1.0), crval, (1.0, float(table_step)))
        w.cpdis2 = DistortionLookupTable(cy, (1.0, 1.0), crval, (1.0, float(table_step)))
        notes.append(f"CPDIS tables {cx.shape[1]} x {cx.shape[0]} (1 x {table_step} px)")
        y_lines = [yl + 1.0 for yl in lines[1] if -0.5 < yl < ny - 0.5]
        if len(y_lines) > 1:
            raise ValueError(f"one horizontal lithographic line per chip expected, got"
                             f" {y_lines}")
        if y_lines:
            dx, dy, ya = _d2im_band(w, truth, shape, y_lines[0], y_first, table_step)
            w.det2im1 = DistortionLookupTable(dx, (1.0, 1.0), (0.5, ya), (1.0, 1.0))
            w.det2im2 = DistortionLookupTable(dy, (1.0, 1.0), (0.5, ya), (1.0, 1.0))
            notes.append(f"D2IM band {dx.shape[1]} x {dx.shape[0]} (1 px) at FITS rows"
                         f" {ya:g}..{ya + table_step:g} around the line y = {y_lines[0]:g}")
        err = _sky_error_px(truth, w, x, y)
    far = err[~near]
    return ChipFitsWCS(
        wcs=w, rms_px=float(np.sqrt(np.mean(far**2))) if far.size else float("nan"),
        max_px=float(far.max()) if far.size else float("nan"),
        max_all_px=float(err.max()), rms_all_px=float(np.sqrt(np.mean(err[uniform]**2))),
        n=int(err.size), check_step=float(check_step),
        sip_degree=degree, tables=use_tables, notes=notes,
    )


def _smooth(solution: Solution) -> Solution:
    zero = np.zeros_like(solution.table_x)
    return solution.replace(table_x=zero, table_y=zero, table_origin="zero")


def chip_fits_wcs(filter: str, chip: int, pointing: Pointing, *,
                  shape: tuple[int, int] | None = None, ltv: tuple[float, float] = (0.0, 0.0),
                  solution: Solution | None = None, **kwargs) -> ChipFitsWCS:
    """Return the FITS WCS (TAN-SIP + look-up tables) of one chip of the pipeline.

    Parameters as :func:`~wfc3gwcs.wcs.build_wcs` (``shape`` ``(ny, nx)``, ``ltv`` the
    subarray offset); ``kwargs`` go to :func:`fits_approximation`.
    """
    truth = build_wcs(filter, chip, pointing, shape=shape, ltv=ltv, solution=solution)
    return wcs_to_fits(truth, solution=solution, **kwargs)


def wcs_record(wcs: WCS, solution: Solution | None = None) -> tuple[dict, Solution]:
    """Return ``(wcs.wfc3gwcs_meta, solution)``: the record of a pipeline WCS (filter, chip,
    shape, LTV) and the solution inside it (default the bundled one), refusing a WCS
    without the record or a solution of another filter or chip."""
    info = getattr(wcs, "wfc3gwcs_meta", None) or {}
    missing = [k for k in ("filter", "chip", "shape", "ltv") if k not in info]
    if missing:
        raise ValueError(f"wcs.wfc3gwcs_meta lacks {missing}: give a WCS made by build_wcs or"
                         " wcs_from_exposure")
    filter, chip = info["filter"], int(info["chip"])
    sol = bundled_solution(filter, chip) if solution is None else solution
    if (sol.filter, sol.chip) != (filter, chip):
        raise ValueError(f"solution is for {sol.filter} chip {sol.chip}; the WCS is {filter}"
                         f" chip {chip}")
    return info, sol


def wcs_to_fits(wcs: WCS, *, solution: Solution | None = None, **kwargs) -> ChipFitsWCS:
    """Return the FITS WCS (TAN-SIP + look-up tables) approximating a pipeline WCS.

    Parameters
    ----------
    wcs : gwcs.WCS
        A WCS made by :func:`~wfc3gwcs.wcs.build_wcs` or :func:`~wfc3gwcs.wcs_from_exposure`
        (possibly aligned since: its ``meta -> tangent -> world`` steps are used as they
        are); ``wcs.wfc3gwcs_meta`` must give its filter, chip, shape and LTV.
    solution : Solution, optional
        The solution inside ``wcs`` (default the bundled one of its filter and chip); the
        SIP part is fitted to it with zero look-up tables.
    **kwargs
        Passed to :func:`fits_approximation`.
    """
    import copy

    from ..wcs.transforms import detector_to_meta, image_bounding_box

    info, sol = wcs_record(wcs, solution)
    filter, chip = info["filter"], int(info["chip"])
    shape, ltv = tuple(info["shape"]), tuple(info["ltv"])
    smooth = copy.deepcopy(wcs)
    smooth.set_transform("detector", "meta",
                         detector_to_meta(filter, chip, shape=shape, ltv=ltv,
                                          solution=_smooth(sol)))
    smooth.bounding_box = image_bounding_box(shape)
    return fits_approximation(wcs, smooth, lines=lithographic_lines(chip, ltv), **kwargs)
