"""Canonical example objects, reused by the tests, the benchmarks and the docs."""

from __future__ import annotations

import numpy as np

from .distortion import distortion_model
from .models.lithographic import LithographicGrid, LithographicTable
from .solution import Solution, bundled_solution

__all__ = [
    "example_grid",
    "example_model",
    "example_solution_with_tables",
    "example_table",
    "example_tan_target",
    "example_wcs",
    "full_chip_grid",
]


def example_table(chip: int = 1, amplitude: float = 0.02, seed: int = 0) -> LithographicTable:
    """Return a look-up table with random values of about ``amplitude`` pixels.

    Neighbouring segments get independent values, so the table jumps at the lithographic
    lines like the real one (Sect. 3); deterministic for a given ``seed``.
    """
    grid = LithographicGrid.for_chip(chip)
    rng = np.random.default_rng(seed)
    tx = amplitude * rng.standard_normal(grid.shape)
    ty = amplitude * rng.standard_normal(grid.shape)
    return LithographicTable(tx, ty, grid=grid, name="lithographic_table")


def example_solution_with_tables(filter: str = "F606W", chip: int = 1, seed: int = 0,
                                 amplitude: float = 0.02) -> Solution:
    """Return the bundled solution of ``filter``/``chip`` with :func:`example_table` tables."""
    table = example_table(chip, amplitude, seed)
    return bundled_solution(filter, chip).replace(
        table_x=table.table_x, table_y=table.table_y, table_origin="fitted",
        provenance={"note": f"synthetic tables, seed {seed}, amplitude {amplitude} px"},
    )


def example_model(filter: str = "F606W", chip: int = 1, tables: bool = False):
    """Return ``distortion_model(filter, chip)``, with synthetic tables if ``tables``."""
    if tables:
        return distortion_model(filter, chip,
                                solution=example_solution_with_tables(filter, chip))
    return distortion_model(filter, chip)


def full_chip_grid(step: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(x, y)`` of every ``step``-th pixel centre of a full chip, astropy pixels."""
    y, x = np.mgrid[0:2051:step, 0:4096:step]
    return x.astype(float), y.astype(float)


def example_wcs(filter: str = "F606W", chip: int = 1, *, orientation: float = 149.75,
                ra: float = 201.6905864, dec: float = -47.4764162,
                shape: tuple[int, int] | None = None, ltv: tuple[float, float] = (0.0, 0.0)):
    """Return a canonical ``gwcs.WCS`` (detector -> meta -> tangent -> world) of one chip.

    The default pointing is the one fitted to the bundled real header of exposure ibc301qrq
    (F606W, omega Cen): tangent point (201.6905864, -47.4764162) deg, meta +Y at position
    angle 149.75 deg, scale 39.773 mas/pixel. ``shape`` is ``(ny, nx)`` (default the full
    chip) and ``ltv`` the subarray offset (image pixel = full-chip pixel + LTV); detector
    pixels are 0-based (astropy convention).
    """
    from .wcs import Pointing, build_wcs

    return build_wcs(filter, chip, Pointing(ra, dec, orientation), shape=shape, ltv=ltv)


def example_tan_target(*, scale: float = 0.04, rotation: float = 17.0,
                       shape: tuple[int, int] = (4500, 4500),
                       center: tuple[float, float] = (201.7005864, -47.4814162)):
    """Return a canonical drizzle/reproject output WCS: an ``astropy.wcs.WCS``
    ``RA---TAN``/``DEC--TAN`` of ``scale`` arcsec/px, +y at position angle ``rotation``
    deg, ``shape`` ``(ny, nx)`` with the tangent point ``center`` (deg) at its middle,
    covering :func:`example_wcs`'s chips (FITS ``CRPIX``: 1-based)."""
    import math

    from astropy.wcs import WCS

    s = scale / 3600.0
    c, sn = math.cos(math.radians(rotation)), math.sin(math.radians(rotation))
    w = WCS(naxis=2)
    w.wcs.ctype = ["RA---TAN", "DEC--TAN"]
    w.wcs.crval = list(center)
    w.wcs.cd = [[-s * c, s * sn], [s * sn, s * c]]
    w.wcs.crpix = [(shape[1] + 1) / 2.0, (shape[0] + 1) / 2.0]
    w.wcs.radesys = "ICRS"
    w.wcs.set()
    w.pixel_shape = (shape[1], shape[0])
    return w


def example_grid(**kwargs):
    """Return :func:`wfc3gwcs.output_grid` ``(like=example_tan_target(**kwargs))``: the
    same grid as a :class:`~wfc3gwcs.resample.grid.GridWCS`."""
    from .resample import output_grid

    return output_grid(like=example_tan_target(**kwargs))
