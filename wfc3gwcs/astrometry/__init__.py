"""Astrometry on top of the WCS: alignment to reference catalogs, cross-matching, pixel areas.

* :func:`align`: refit the tangent-plane correction of one exposure (both chips jointly) to
  matched reference positions, with sigma clipping and a fit report.
* :func:`crossmatch` / :func:`match_to_catalog`: one-to-one matching of unmatched lists.
* :func:`pixel_area_map`: pixel areas from the analytic Jacobian of the solution.
"""

import importlib
from typing import Any

from .align import FIT_MODELS, AlignmentFit, align, tangent_coordinates
from .crossmatch import Match, crossmatch, match_to_catalog
from .pixel_area import PAM_REFERENCE_PIXEL, distortion_jacobian, pixel_area, pixel_area_map

__all__ = [
    "FIT_MODELS",
    "PAM_REFERENCE_PIXEL",
    "AlignmentFit",
    "Match",
    "align",
    "crossmatch",
    "distortion_jacobian",
    "match_to_catalog",
    "pixel_area",
    "pixel_area_map",
    "tangent_coordinates",
]


def __getattr__(name: str) -> Any:
    """Submodules not imported above (``joint``) are imported on first use."""
    if name == "joint":
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
