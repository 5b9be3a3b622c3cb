"""What a self-calibration returns and the warnings and errors it raises."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from astropy.table import Table

from ...errors import ConvergenceWarning, DegeneracyError, SparseCellWarning
from ...solution import Solution

__all__ = [
    "CalibrationResult",
    "ConvergenceWarning",
    "DegeneracyError",
    "IterationDiagnostics",
    "SparseCellWarning",
]


@dataclass(frozen=True)
class IterationDiagnostics:
    """What one iteration did.

    Attributes
    ----------
    iteration : int
        1-based iteration number within its stage.
    stage : str
        ``"chip"`` (polynomial + table) or ``"linear"`` (chip[2]-to-chip[1] terms).
    rms_x, rms_y : float
        1-D rms (68.27th percentile of the absolute value) of the master-frame residuals of
        the measurements used, pixels, before this iteration's update.
    n_used, n_rejected : int
        Measurements used, and rejected as outliers.
    max_change : float
        Largest change of the correction over the chip(s) made by this iteration, pixels
        (for ``"linear"``: of chip[2]'s position in chip[1]'s frame).
    cells_refused : dict
        ``{chip: number of cells with fewer than min_stars stars}``.
    seconds : float
        Wall time of the iteration.
    rms_change : float
        Rms of that change over the chip(s), pixels (the convergence test).
    """

    iteration: int
    stage: str
    rms_x: float
    rms_y: float
    n_used: int
    n_rejected: int
    max_change: float
    cells_refused: dict[int, int]
    seconds: float
    rms_change: float = 0.0


@dataclass
class CalibrationResult:
    """Result of :func:`~wfc3gwcs.calibration.self_calibrate`.

    Attributes
    ----------
    solutions : dict
        ``{chip: Solution}`` with ``table_origin="fitted"``; usable as
        ``distortion_model(filter, chip, solution=result.solutions[chip])``.
    diagnostics : list of IterationDiagnostics
        One entry per iteration, both stages.
    converged : bool
        Whether the chip stage's last update was below ``tolerance``.
    counts, refused : dict
        ``{chip: array (18, 38)}``: stars per table cell used by the last table fit (after
        its clipping), and cells refused (fewer than ``min_stars`` stars before clipping).
    transforms : astropy.table.Table
        Final per-exposure conformal transformations into the master frame: ``exposure,
        chip, tx, ty, p, q, rotation`` (degrees), ``scale``.
    master : astropy.table.Table
        ``star, X, Y, n``: master positions (paper convention, arbitrary conformal frame
        based on the first exposure's chip[1]) and number of measurements used.
    residuals : astropy.table.Table
        Per measurement: ``exposure, star, chip, x, y`` (raw, paper convention), ``mag``,
        ``rx, ry`` (transformed minus master position, pixels), ``n`` (measurements of that
        star in the master), ``used``.
    sigma_by_mag : astropy.table.Table
        Robust 1-D residual rms per magnitude bin: ``mag_lo, mag_hi, sigma, n``.
    """

    solutions: dict[int, Solution]
    diagnostics: list[IterationDiagnostics]
    converged: bool
    counts: dict[int, np.ndarray]
    refused: dict[int, np.ndarray]
    transforms: Table
    master: Table
    residuals: Table
    sigma_by_mag: Table
    meta: dict[str, Any] = field(default_factory=dict)

    def solution(self, chip: int) -> Solution:
        """Return the solution of ``chip``."""
        return self.solutions[chip]

    def bright_rms(self, mag_max: float) -> tuple[float, float]:
        """1-D positional rms ``(x, y)`` of measurements brighter than ``mag_max``, pixels.

        68.27th percentile of the absolute master-frame residual, each scaled by
        ``sqrt(n / (n - 1))`` because the master position contains the measurement itself;
        this estimates the per-measurement noise (including any distortion error).
        """
        r = self.residuals
        sel = np.asarray(r["used"]) & (np.asarray(r["mag"]) < mag_max) & (np.asarray(r["n"]) > 1)
        n = np.asarray(r["n"])[sel].astype(float)
        k = np.sqrt(n / (n - 1))
        return (float(np.percentile(np.abs(np.asarray(r["rx"])[sel]) * k, 68.27)),
                float(np.percentile(np.abs(np.asarray(r["ry"])[sel]) * k, 68.27)))
