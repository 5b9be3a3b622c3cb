"""Moved to :mod:`wfc3gwcs.headers.checks` (the room for reading and checking FITS headers).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

# the public names are those of the new home (its __all__), not listed again here
from ..headers.checks import *  # noqa: F403
from ..headers.checks import __all__  # noqa: F401
