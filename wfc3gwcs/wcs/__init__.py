"""A gwcs pipeline ``detector -> meta -> tangent -> world`` for WFC3/UVIS images.

Small pure builders in the style of jwst ``assign_wcs``:

* :mod:`.frames`: the four coordinate frames;
* :mod:`.transforms`: the three steps, each with an analytic or exact inverse;
* :mod:`.pointing`: :class:`Pointing`, the meta frame's place on the sky;
* :mod:`.fit`: :func:`fit_pointing`, the conformal least-squares fit and its report;
* :mod:`.pipeline`: :func:`build_wcs`;
* :mod:`.fits`: :func:`wcs_from_fits` / :func:`wcs_from_exposure` for ``_flt``/``_flc``
  files, with the header checks.
"""

from .fit import PointingFit, fit_pointing
from .fits import (
    ChipHeader,
    ExposureWCS,
    HeaderError,
    bundled_exposure_path,
    fit_exposure_pointing,
    header_agreement,
    read_chip_header,
    wcs_from_exposure,
    wcs_from_fits,
)
from .frames import FRAME_NAMES
from .pipeline import build_wcs
from .pointing import REFERENCE_META, Pointing

__all__ = [
    "FRAME_NAMES",
    "REFERENCE_META",
    "ChipHeader",
    "ExposureWCS",
    "HeaderError",
    "Pointing",
    "PointingFit",
    "build_wcs",
    "bundled_exposure_path",
    "fit_exposure_pointing",
    "fit_pointing",
    "header_agreement",
    "read_chip_header",
    "wcs_from_exposure",
    "wcs_from_fits",
]
