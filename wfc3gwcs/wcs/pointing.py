"""Moved to :mod:`wfc3gwcs.pointing.pointing` (the room for the pointing and its fit).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..pointing.pointing import (
    REFERENCE_META,
    Pointing,
)

__all__ = [
    "REFERENCE_META",
    "Pointing",
]
