"""Building the gwcs pipeline ``detector -> meta -> tangent -> world`` of WFC3/UVIS images.

Small pure builders in the style of jwst ``assign_wcs``:

* :mod:`.frames`: the four coordinate frames;
* :mod:`.transforms`: the three steps, each with an analytic or exact inverse;
* :mod:`.pipeline`: :func:`build_wcs`, and :mod:`.fastwcs` the WCS it returns;
* :mod:`.fits`: :func:`wcs_from_fits` / :func:`wcs_from_exposure` for ``_flt``/``_flc``
  files; :mod:`.batch` many files at once; :mod:`.summary` the ``demo`` report.

The rooms this one builds on: :mod:`wfc3gwcs.headers` (reading and checking the headers)
and :mod:`wfc3gwcs.pointing` (:class:`Pointing` and :func:`fit_pointing`); writing FITS
back is :mod:`wfc3gwcs.writeback`. Their public names used with a WCS stay importable from
here (``from wfc3gwcs.wcs import Pointing``), and the modules that moved out
(``wfc3gwcs.wcs.fit``, ``.pointing``, ``.checks``, ``.export``, ``.lookup``,
``.fits_reuse``, ``.headerlet``, ``.identity``, ``.update``, ``.restore``) are kept as
re-exports.
"""

from ..headers.checks import HeaderError
from ..headers.chip import ChipHeader, read_chip_header
from ..pointing.fit import PointingFit, fit_pointing
from ..pointing.pointing import REFERENCE_META, Pointing
from .fits import (
    ExposureWCS,
    bundled_exposure_path,
    fit_exposure_pointing,
    header_agreement,
    wcs_from_exposure,
    wcs_from_fits,
)
from .frames import FRAME_NAMES
from .pipeline import build_wcs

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
