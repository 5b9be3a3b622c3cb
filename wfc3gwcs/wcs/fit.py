"""Moved to :mod:`wfc3gwcs.pointing.fit` (the room for the pointing and its fit).

Kept importable here for code that imports it from :mod:`wfc3gwcs.wcs`.
"""

from ..pointing.fit import (
    MAX_FIT_RMS_PX,
    MAX_SCALE_OFFSET,
    PointingFit,
    PointingFitError,
    PointingFitWarning,
    check_pointing_fit,
    fit_pointing,
    mean_direction,
)

__all__ = [
    "MAX_FIT_RMS_PX",
    "MAX_SCALE_OFFSET",
    "PointingFit",
    "PointingFitError",
    "PointingFitWarning",
    "check_pointing_fit",
    "fit_pointing",
    "mean_direction",
]
