"""The pointing of an exposure: where its meta frame lands on the sky, and its fit.

* :mod:`.pointing`: :class:`Pointing`, a plain value object;
* :mod:`.sky`: the pipeline's two steps it fixes, meta -> tangent plane -> sky;
* :mod:`.fit`: :func:`fit_pointing`, the conformal least-squares fit to sky positions and
  its report :class:`PointingFit`, with the checks of a plausible fit.
"""

from .fit import PointingFit, check_pointing_fit, fit_pointing
from .pointing import REFERENCE_META, Pointing
from .sky import meta_to_tangent, tangent_to_world

__all__ = [
    "REFERENCE_META",
    "Pointing",
    "PointingFit",
    "check_pointing_fit",
    "fit_pointing",
    "meta_to_tangent",
    "tangent_to_world",
]
