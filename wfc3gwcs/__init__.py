"""wfc3gwcs: the Bellini et al. (2011) HST WFC3/UVIS distortion solution for astropy and gwcs.

Pixel conventions: functions taking detector pixels use the astropy/gwcs convention (centre
of the first pixel at 0) unless their docstring says otherwise; meta-frame positions and
everything inside the solution use the paper's (centre of pixel (1, 1) at (0.5, 0.5)).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

# The public names, by the module that defines them. They are imported on first use (module
# ``__getattr__``), so ``import wfc3gwcs`` stays light (no gwcs, astropy.coordinates, asdf,
# numba, dask or matplotlib until a name that needs them is used).
_SOURCES: dict[str, tuple[str, ...]] = {
    ".asdf.files": ("load", "save"),
    ".astrometry": ("align", "crossmatch", "pixel_area_map"),
    ".astrometry.joint": ("align_exposures",),
    ".calibration": ("export_gc_images", "import_gc_images", "self_calibrate"),
    ".catalog": ("correct", "correct_catalog"),
    ".distortion": ("distortion_model", "solution_model"),
    ".errors": ("ConvergenceWarning", "DegeneracyError", "FileFormatError", "HeaderError",
                "PointingFitError", "PointingFitWarning", "SolutionMismatchError",
                "SparseCellWarning", "Wfc3GwcsError", "Wfc3GwcsWarning"),
    ".fast.warmup": ("background_compile", "warm_up"),
    ".models": ("LithographicGrid", "LithographicTable", "PolynomialInverse", "TableInverse",
                "fit_table"),
    ".resample": ("GridWCS", "output_grid", "pixel_map"),
    ".solution": ("CHIPS", "FILTERS", "LinearTerms", "Solution", "bundled_solution"),
    ".pointing": ("Pointing", "PointingFit", "fit_pointing"),
    ".wcs": ("build_wcs", "wcs_from_exposure", "wcs_from_fits"),
    ".writeback.export": ("to_fits_sip",),
    ".writeback.update": ("fits_wcs_extensions", "update_fits"),
    ".writeback.restore": ("restore_fits", "restore_wcs"),
}
_MODULE_OF = {name: module for module, names in _SOURCES.items() for name in names}

if TYPE_CHECKING:  # pragma: no cover - what the lazy names are, for type checkers
    from .asdf.files import load, save
    from .astrometry import align, crossmatch, pixel_area_map
    from .astrometry.joint import align_exposures
    from .calibration import export_gc_images, import_gc_images, self_calibrate
    from .catalog import correct, correct_catalog
    from .distortion import distortion_model, solution_model
    from .errors import (
        ConvergenceWarning,
        DegeneracyError,
        FileFormatError,
        HeaderError,
        PointingFitError,
        PointingFitWarning,
        SolutionMismatchError,
        SparseCellWarning,
        Wfc3GwcsError,
        Wfc3GwcsWarning,
    )
    from .fast.warmup import background_compile, warm_up
    from .models import (
        LithographicGrid,
        LithographicTable,
        PolynomialInverse,
        TableInverse,
        fit_table,
    )
    from .pointing import Pointing, PointingFit, fit_pointing
    from .resample import GridWCS, output_grid, pixel_map
    from .solution import CHIPS, FILTERS, LinearTerms, Solution, bundled_solution
    from .wcs import build_wcs, wcs_from_exposure, wcs_from_fits
    from .writeback.export import to_fits_sip
    from .writeback.restore import restore_fits, restore_wcs
    from .writeback.update import fits_wcs_extensions, update_fits


def _is_submodule(name: str) -> bool:
    import importlib.util

    return importlib.util.find_spec(f"{__name__}.{name}") is not None


def __getattr__(name: str) -> Any:
    """Import a public name (or a subpackage, ``wfc3gwcs.wcs``...) on first use."""
    if name in _MODULE_OF:
        value = getattr(importlib.import_module(_MODULE_OF[name], __name__), name)
    elif name == "__version__":
        from ._version import __version__ as value
    elif not name.startswith("__") and _is_submodule(name):
        return importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "CHIPS",
    "FILTERS",
    "ConvergenceWarning",
    "DegeneracyError",
    "FileFormatError",
    "GridWCS",
    "HeaderError",
    "LinearTerms",
    "LithographicGrid",
    "LithographicTable",
    "Pointing",
    "PointingFit",
    "PointingFitError",
    "PointingFitWarning",
    "PolynomialInverse",
    "Solution",
    "SolutionMismatchError",
    "SparseCellWarning",
    "TableInverse",
    "Wfc3GwcsError",
    "Wfc3GwcsWarning",
    "__version__",
    "align",
    "align_exposures",
    "background_compile",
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
    "output_grid",
    "pixel_area_map",
    "pixel_map",
    "restore_fits",
    "restore_wcs",
    "save",
    "self_calibrate",
    "solution_model",
    "to_fits_sip",
    "update_fits",
    "warm_up",
    "wcs_from_exposure",
    "wcs_from_fits",
]
