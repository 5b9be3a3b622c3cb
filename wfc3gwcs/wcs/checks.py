"""Moved to :mod:`wfc3gwcs.headers.checks` (the room for reading and checking FITS headers).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..headers.checks import (
    WCS_KEYWORDS,
    HeaderError,
    check_sci_extensions,
    check_wcs_keywords,
    extver,
    keyword_number,
    open_complete,
)

__all__ = [
    "WCS_KEYWORDS",
    "HeaderError",
    "check_sci_extensions",
    "check_wcs_keywords",
    "extver",
    "keyword_number",
    "open_complete",
]
