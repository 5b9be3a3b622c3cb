"""Moved to :mod:`wfc3gwcs.pointing.fit` (the room for the pointing and its fit).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

# the public names are those of the new home (its __all__), not listed again here
from ..pointing.fit import *  # noqa: F403
from ..pointing.fit import __all__  # noqa: F401
