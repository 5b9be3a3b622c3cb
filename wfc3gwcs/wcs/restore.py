"""Moved to :mod:`wfc3gwcs.writeback.restore` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..writeback.restore import (
    restore_fits,
    restore_wcs,
)

__all__ = [
    "restore_fits",
    "restore_wcs",
]
