"""Moved to :mod:`wfc3gwcs.writeback.fits_reuse` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..writeback.fits_reuse import (
    CANONICAL_POINTING,
    TRANSFER_TOLERANCE,
    clear_cache,
    reused_fits_wcs,
)

__all__ = [
    "CANONICAL_POINTING",
    "TRANSFER_TOLERANCE",
    "clear_cache",
    "reused_fits_wcs",
]
