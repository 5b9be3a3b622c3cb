"""Moved to :mod:`wfc3gwcs.writeback.identity` (the room for writing WCSs back to FITS).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

# the public names are those of the new home (its __all__), not listed again here
from ..writeback.identity import *  # noqa: F403
from ..writeback.identity import __all__  # noqa: F401
