"""wfc3gwcs: the Bellini et al. (2011) HST WFC3/UVIS distortion solution for astropy and gwcs.

Pixel conventions: functions taking detector pixels use the astropy/gwcs convention (centre
of the first pixel at 0) unless their docstring says otherwise; meta-frame positions and
everything inside the solution use the paper's (centre of pixel (1, 1) at (0.5, 0.5)).
"""

from importlib.metadata import PackageNotFoundError, version

from .asdf.files import load, save
from .astrometry import align, crossmatch, pixel_area_map
from .astrometry.joint import align_exposures
from .calibration import export_gc_images, import_gc_images, self_calibrate
from .catalog import correct, correct_catalog
from .distortion import distortion_model, solution_model
from .models import (
    LithographicGrid,
    LithographicTable,
    PolynomialInverse,
    TableInverse,
    fit_table,
)
from .solution import CHIPS, FILTERS, LinearTerms, Solution, bundled_solution
from .wcs import Pointing, PointingFit, build_wcs, fit_pointing, wcs_from_exposure, wcs_from_fits
from .wcs.export import to_fits_sip
from .wcs.update import fits_wcs_extensions, update_fits

try:
    __version__ = version("wfc3gwcs")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = [
    "CHIPS",
    "FILTERS",
    "LinearTerms",
    "LithographicGrid",
    "LithographicTable",
    "Pointing",
    "PointingFit",
    "PolynomialInverse",
    "Solution",
    "TableInverse",
    "__version__",
    "align",
    "align_exposures",
    "build_wcs",
    "bundled_solution",
    "correct",
    "correct_catalog",
    "crossmatch",
    "distortion_model",
    "export_gc_images",
    "fit_pointing",
    "fit_table",
    "fits_wcs_extensions",
    "import_gc_images",
    "load",
    "pixel_area_map",
    "save",
    "self_calibrate",
    "solution_model",
    "to_fits_sip",
    "update_fits",
    "wcs_from_exposure",
    "wcs_from_fits",
]
