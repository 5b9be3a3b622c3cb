"""Derive and exchange distortion solutions.

* :mod:`~wfc3gwcs.calibration.selfcal`: :func:`self_calibrate`, the paper's
  self-calibration from dithered star catalogs;
* :mod:`~wfc3gwcs.calibration.simulate`: a deterministic simulator of such catalogs;
* :mod:`~wfc3gwcs.calibration.gauge`: the degeneracies and the canonical gauge;
* :mod:`~wfc3gwcs.calibration.image_format`: the published "image format" (Sect. 6);
* :mod:`~wfc3gwcs.calibration.executor`: where per-exposure work runs (dask or in process).
"""

from .gauge import compare_corrections, evaluate_correction, normalise_gauge
from .image_format import ImportedSolution, export_gc_images, gc_image_name, import_gc_images
from .selfcal import (
    CalibrationResult,
    ConvergenceWarning,
    DegeneracyError,
    IterationDiagnostics,
    SparseCellWarning,
    filter_offset,
    self_calibrate,
)
from .simulate import Simulation, SimulationConfig, simulate, truth_solutions

__all__ = [
    "CalibrationResult",
    "ConvergenceWarning",
    "DegeneracyError",
    "ImportedSolution",
    "IterationDiagnostics",
    "Simulation",
    "SimulationConfig",
    "SparseCellWarning",
    "compare_corrections",
    "evaluate_correction",
    "export_gc_images",
    "filter_offset",
    "gc_image_name",
    "import_gc_images",
    "normalise_gauge",
    "self_calibrate",
    "simulate",
    "truth_solutions",
]
