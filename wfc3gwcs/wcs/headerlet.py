"""Moved to :mod:`wfc3gwcs.writeback.headerlet` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..writeback.headerlet import (
    HDRLET,
    REFERENCE_KEYWORDS,
    apply_headerlet,
    distortion_name,
    find_headerlets,
    headerlet_hdu,
    make_headerlet,
    read_headerlet,
    remove_wcs,
)

__all__ = [
    "HDRLET",
    "REFERENCE_KEYWORDS",
    "apply_headerlet",
    "distortion_name",
    "find_headerlets",
    "headerlet_hdu",
    "make_headerlet",
    "read_headerlet",
    "remove_wcs",
]
