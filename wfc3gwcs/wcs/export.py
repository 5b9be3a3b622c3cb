"""Moved to :mod:`wfc3gwcs.writeback.export` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..writeback.export import (
    meta_scale,
    sip_error,
    to_fits_sip,
)

__all__ = [
    "meta_scale",
    "sip_error",
    "to_fits_sip",
]
