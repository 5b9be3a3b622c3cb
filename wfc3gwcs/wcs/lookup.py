"""Moved to :mod:`wfc3gwcs.writeback.lookup` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..writeback.lookup import (
    CHECK_STEP,
    LINE_MARGIN,
    TABLE_STEP,
    ChipFitsWCS,
    chip_fits_wcs,
    fits_approximation,
    lithographic_lines,
    wcs_to_fits,
)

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
