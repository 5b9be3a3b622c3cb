"""Moved to :mod:`wfc3gwcs.writeback.update` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..writeback.update import (
    DEFAULT_WCSNAME,
    FitsWriteback,
    UpdatedFile,
    fits_wcs_extensions,
    is_written_back,
    update_fits,
)

__all__ = [
    "DEFAULT_WCSNAME",
    "FitsWriteback",
    "UpdatedFile",
    "fits_wcs_extensions",
    "is_written_back",
    "update_fits",
]
