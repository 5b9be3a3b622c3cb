"""Moved to :mod:`wfc3gwcs.writeback.identity` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..writeback.identity import (
    hst_terms,
    identity_keywords,
    solution_tag,
)

__all__ = [
    "hst_terms",
    "identity_keywords",
    "solution_tag",
]
