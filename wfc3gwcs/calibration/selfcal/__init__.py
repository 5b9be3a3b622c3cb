"""Self-calibration of the distortion from dithered star catalogs (Sects. 2, 3 and 5.1).

The iteration of Bellini, Anderson & Bedin (2011), after Anderson & King (2003), one module
per step, in the released routine's form of the solution (table at the raw position,
polynomial at the table-corrected position):

* :mod:`.inputs`: the catalogs as one set of measurements, the initial solutions;
* :mod:`.conformal`: 4-parameter conformal maps; the first registration of the exposures
  and the degeneracy checks;
* :mod:`.master`: the master frame -- every exposure's conformal map and the master
  positions solved together, exactly (master positions eliminated analytically);
* :mod:`.clipping`: outlier clipping by magnitude, written once;
* :mod:`.accelerate`: the one Anderson accelerator both stages use;
* :mod:`.chip_stage`: polynomial and look-up table of each chip, each chip in its own
  master frame (Sect. 2): the residual ``predicted - corrected`` is the correction still
  needed at the star; the polynomial update is fitted at the table-corrected position, the
  table improved by the clipped cell medians of what remains (brought back through the
  polynomial step), the exact conformal gauge ``a_1 = a_2 = 0`` applied; repeated until the
  rms change of the correction over each chip is below ``tolerance``;
* :mod:`.linear_stage`: the chip[2]-to-chip[1] terms ``dx, dy, A, B, C, D`` (Sect. 5.1)
  from one conformal map per exposure fitted to both chips; optionally ``SCALE`` relative
  to a reference filter's master frame (Sect. 5.2);
* :mod:`.offset`: :func:`filter_offset`, ``DX, DY`` from undithered pairs (Sect. 5.3);
* :mod:`.result`: :class:`CalibrationResult` and the diagnostics.

Catalog positions are in the astropy convention (centre of the first pixel at 0) by default
(``origin="0"``); everything inside the solution and the master frame is in the paper's
convention (centre of pixel (1, 1) at (0.5, 0.5)).
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from astropy.table import Table

from ...solution import LinearTerms
from ...solutions import SolutionLike, solutions_by_chip
from ..executor import make_mapper
from .chip_stage import ChipStage
from .clipping import clip_residuals, magnitude_bins
from .conformal import check_geometry, register
from .inputs import Measurements, filter_hint, initial_solutions, prepare
from .linear_stage import LinearStage, reference_scale
from .master import FrameFit, MasterFrame
from .offset import filter_offset
from .result import (
    CalibrationResult,
    ConvergenceWarning,
    DegeneracyError,
    IterationDiagnostics,
    SparseCellWarning,
)

__all__ = [
    "CalibrationResult",
    "ConvergenceWarning",
    "DegeneracyError",
    "IterationDiagnostics",
    "SparseCellWarning",
    "filter_offset",
    "self_calibrate",
]

log = logging.getLogger(__name__)


def self_calibrate(
    catalogs: Sequence[Table] | Table,
    initial: SolutionLike = None,
    *,
    origin: str | int = "0",
    fit_tables: bool = True,
    deconvolve: bool = False,
    max_iterations: int = 20,
    tolerance: float = 2e-4,
    linear_iterations: int = 10,
    min_stars: int = 30,
    min_measurements: int = 3,
    min_exposures: int = 3,
    min_roll_difference: float = 10.0,
    min_dither: float = 100.0,
    fix_skew: bool = False,
    clip: float = 4.0,
    clip_floor: float = 0.02,
    accelerate: bool = True,
    accelerate_memory: int = 5,
    reference: Table | None = None,
    scheduler: Any = "threads",
    progress: Callable[[IterationDiagnostics], None] | None = None,
) -> CalibrationResult:
    """Derive a distortion solution from dithered star catalogs (the paper's self-calibration).

    Parameters
    ----------
    catalogs : sequence of astropy.table.Table, or one Table with an ``exposure`` column
        One table per exposure with columns ``x, y`` (raw positions, pixel convention given by
        ``origin``), ``chip`` (1 or 2, the paper's chip[1]/chip[2]), ``star`` (an identifier
        common to all measurements of a star: cross-identification is the caller's job) and
        optionally ``mag`` (instrumental magnitude, used for weights). ``meta`` may hold
        ``exposure`` (name), ``filter`` and ``vafactor`` (for ``reference``).
    initial : Solution, sequence or dict {chip: Solution}, optional
        Starting solution(s), anything ``solution=`` takes (:mod:`wfc3gwcs.solutions`: also
        a calibration result or an ASDF file :func:`~wfc3gwcs.save` wrote, portable or
        not); default the bundled solution of the catalogs' filter. Its
        ``scale, DX, DY`` are kept unless ``reference`` is given.
    origin : {"0", "1", "paper"}
        Pixel convention of the catalog positions: ``"0"`` astropy (default), ``"1"`` FITS,
        ``"paper"`` (centre of pixel (1, 1) at (0.5, 0.5)).
    fit_tables : bool
        Fit the look-up tables (default); if False only the polynomial is iterated and the
        initial tables are kept.
    deconvolve : bool
        False (default): each node is improved by its cell's clipped median residual;
        True: the medians are first divided by the cell averaging of the bilinear table
        (same fixed point, fewer iterations, noisier; see :mod:`.chip_stage`).
    max_iterations, tolerance : int, float
        The chip stage stops when the rms change of the correction over either chip is
        below ``tolerance`` pixels; a :class:`ConvergenceWarning` if ``max_iterations`` is
        reached first.
    linear_iterations : int
        Maximum iterations of the chip[2]-to-chip[1] stage (both chips present; it stops
        when the terms move chip[2] by less than ``tolerance`` anywhere).
    min_stars : int
        Cells with fewer measurements are not updated (:class:`SparseCellWarning`, issued
        once with the final counts).
    min_measurements : int
        Stars measured fewer times are not used (the paper uses 3).
    min_exposures, min_roll_difference, min_dither : int, float, float
        Degeneracy checks (:class:`DegeneracyError`): at least ``min_exposures`` exposures,
        two of them differing in roll by at least ``min_roll_difference`` degrees (modulo
        180; else the skew terms ``b_1, b_2`` are unconstrained -- pass ``fix_skew=True`` to
        hold them at the initial values instead), and pointings spread over at least
        ``min_dither`` pixels.
    fix_skew : bool
        Hold ``b_1, b_2`` at the initial values.
    clip, clip_floor : float
        A measurement is an outlier (left out of the master position, the transformations
        and the fits) when its residual exceeds ``max(clip * sigma, clip_floor)`` pixels in
        either coordinate, ``sigma`` the robust rms at its magnitude. The floor keeps
        systematic residuals of a still-poor solution from being clipped.
    accelerate, accelerate_memory : bool, int
        Anderson-accelerate the iteration (default; memory of that many iterations). The
        plain iteration converges geometrically but slowly (the master frame re-absorbs
        most of the error each time); the convergence test always uses the plain update.
    reference : astropy.table.Table, optional
        Master frame of a reference filter (``star, X, Y``, paper convention, built with
        offset and rotation but no scale freedom, Sect. 5.2): ``SCALE`` is then the mean
        scale of this filter's exposures relative to it, each divided by its ``vafactor``.
    scheduler : {"threads", "sync"} or dask.distributed.Client
        Where the per-exposure tasks run (see :func:`~wfc3gwcs.calibration.executor.make_mapper`).
    progress : callable, optional
        Called with each :class:`IterationDiagnostics` (they are also logged at INFO level on
        the ``wfc3gwcs.calibration`` logger).

    Returns
    -------
    CalibrationResult
    """
    t_start = time.perf_counter()
    data, filt, chips, solutions, skew = _starting_point(
        catalogs, initial, origin, min_exposures=min_exposures, min_stars=min_stars,
        min_roll_difference=min_roll_difference, min_dither=min_dither, fix_skew=fix_skew)

    frame = MasterFrame(data, chips, min_measurements, clip_floor, make_mapper(scheduler))
    edges = magnitude_bins(data.mag)
    chip_stage = ChipStage(chips, fit_tables=fit_tables, deconvolve=deconvolve,
                           min_stars=min_stars, clip=clip, clip_floor=clip_floor, skew=skew,
                           accelerate=accelerate, accelerate_memory=accelerate_memory)
    stage = chip_stage.run(data, frame, solutions, edges, max_iterations=max_iterations,
                           tolerance=tolerance, filt=filt, progress=progress)
    solutions, diagnostics = stage.solutions, list(stage.diagnostics)
    _warn_chip_stage(stage, chips, diagnostics, fit_tables=fit_tables, min_stars=min_stars,
                     max_iterations=max_iterations, tolerance=tolerance)

    lin, final = _linear_terms(
        data, frame, solutions, stage, edges, chips, diagnostics, reference=reference,
        clip=clip, clip_floor=clip_floor, accelerate=accelerate,
        accelerate_memory=accelerate_memory, linear_iterations=linear_iterations,
        tolerance=tolerance, filt=filt, progress=progress, min_stars=min_stars)
    result = _result(data, final, frame, solutions, lin, stage, diagnostics, edges,
                     clip=clip, clip_floor=clip_floor, fit_tables=fit_tables,
                     min_measurements=min_measurements)
    result.meta = {"filter": filt, "seconds": time.perf_counter() - t_start}
    log.info("self-calibration %s done in %.1f s (%s)", filt, result.meta["seconds"],
             "converged" if stage.converged else "NOT converged")
    return result


def _starting_point(catalogs, initial, origin, *, min_exposures: int, min_stars: int,
                    min_roll_difference: float, min_dither: float, fix_skew: bool):
    """The measurements and initial solutions of :func:`self_calibrate`, after the
    degeneracy checks of the exposures' first registration.

    Returns
    -------
    (data, filt, chips, solutions, skew)
        The :class:`Measurements`, the filter, the chips measured, the initial solution
        of each chip and the skew terms held fixed (None unless ``fix_skew``).
    """
    initial = solutions_by_chip(initial)  # any solution= value (wfc3gwcs.solutions)
    data, filt = prepare(catalogs, origin, filter_hint(initial))
    chips = sorted(int(c) for c in np.unique(data.chip))
    solutions = initial_solutions(initial, filt, chips)
    if data.n_exp < min_exposures:
        raise DegeneracyError(
            f"{data.n_exp} exposure(s): self-calibration needs at least {min_exposures} "
            "dithered exposures at two or more roll angles")
    skew = {c: (solutions[c].b[0], solutions[c].b[1]) for c in chips} if fix_skew else None
    transforms = register(data, solutions, min_stars)
    check_geometry(transforms, chips, min_roll_difference, min_dither, fix_skew)
    return data, filt, chips, solutions, skew


def _linear_terms(data: Measurements, frame: MasterFrame, solutions, stage, edges,
                  chips: list[int], diagnostics: list, *, reference: Table | None, clip: float,
                  clip_floor: float, accelerate: bool, accelerate_memory: int,
                  linear_iterations: int, tolerance: float, filt, progress,
                  min_stars: int) -> tuple[LinearTerms, FrameFit]:
    """The linear terms after the chip stage, and the last frame solve.

    The chip[2]-to-chip[1] stage runs when both chips are measured (its diagnostics are
    appended to ``diagnostics``); ``SCALE`` is taken relative to ``reference`` if given.
    """
    lin = solutions[chips[0]].linear
    joint = None
    if chips == [1, 2]:
        linear_stage = LinearStage(clip=clip, clip_floor=clip_floor, accelerate=accelerate,
                                   accelerate_memory=accelerate_memory)
        joint, more = linear_stage.run(data, frame, solutions, edges,
                                       iterations=linear_iterations, tolerance=tolerance,
                                       refused=stage.refused, filt=filt, progress=progress)
        diagnostics += more
        lin = linear_stage.terms(joint, lin)

    final = frame.fit(solutions, joint)
    if reference is not None:
        scale = reference_scale(data, final, reference, min_stars)
        lin = LinearTerms(lin.dx, lin.dy, lin.A, lin.B, lin.C, lin.D, scale, lin.DX, lin.DY)
    return lin, final


def _warn_chip_stage(stage, chips: list[int], diagnostics: list, *, fit_tables: bool,
                     min_stars: int, max_iterations: int, tolerance: float) -> None:
    """Warn (at the caller of :func:`self_calibrate`) of sparse cells and of a chip stage
    that did not converge."""
    refused_cells = {c: int(stage.refused[c].sum()) for c in chips}
    if fit_tables and any(refused_cells.values()):
        warnings.warn(f"{refused_cells} cell(s) per chip hold fewer than min_stars="
                      f"{min_stars} measurements and keep their previous table value",
                      SparseCellWarning, stacklevel=3)
    if not stage.converged:
        warnings.warn(f"self-calibration did not converge in {max_iterations} iterations: "
                      f"last rms change {diagnostics[-1].rms_change:.2e} px > tolerance "
                      f"{tolerance:.1e} px", ConvergenceWarning, stacklevel=3)


def _result(data: Measurements, final: FrameFit, frame: MasterFrame, solutions, lin,
            stage, diagnostics, edges, *, clip, clip_floor, fit_tables,
            min_measurements) -> CalibrationResult:
    """Assemble the :class:`CalibrationResult` from the last frame solve."""
    rx, ry = final.residuals
    clipped = clip_residuals(rx, ry, data.mag, np.ones(rx.size, dtype=bool), edges, clip,
                             clip_floor)
    kept = frame.use & clipped.finite & np.isfinite(final.MX)
    n_keys = final.master_x.size
    n_master = np.bincount(final.key[kept], minlength=n_keys)
    note = (f"self_calibrate: {data.n_exp} exposures, {data.x.size} measurements, "
            f"{int(np.sum(n_master >= min_measurements))} stars")
    out = {}
    for c, s in solutions.items():
        out[c] = s.replace(linear=lin, table_origin="fitted" if fit_tables else s.table_origin,
                           provenance={"method": "self-calibration (Bellini et al. 2011, "
                                                 "Sects. 2-3, 5.1), released form",
                                       "initial": dict(s.provenance), "note": note,
                                       "gauge": "a_1 = a_2 = 0"})
    rows = []
    for e, per in enumerate(final.transforms):
        for key, prm in per.items():
            if prm is None:
                continue
            rot = float(np.rad2deg(np.arctan2(prm[3], prm[2])))
            rows.append((data.names[e], int(key), *map(float, prm), rot,
                         float(np.hypot(prm[2], prm[3]))))
    transforms = Table(rows=rows, names=("exposure", "chip", "tx", "ty", "p", "q",
                                         "rotation", "scale"))
    good_key = np.nonzero(n_master >= min_measurements)[0]
    key_star = good_key if final.joint else good_key // 2
    master = Table({"star": data.star_ids[key_star], "X": final.master_x[good_key],
                    "Y": final.master_y[good_key], "n": n_master[good_key]})
    if not final.joint:
        master["chip"] = (good_key % 2 + 1).astype(np.int8)
    residuals = Table({
        "exposure": np.asarray(data.names)[data.exp], "star": data.star_ids[data.star],
        "chip": data.chip, "x": data.x, "y": data.y, "mag": data.mag,
        "rx": final.X - final.MX, "ry": final.Y - final.MY,
        "n": n_master[final.key], "used": kept})
    sbm = Table({"mag_lo": edges[:-1], "mag_hi": edges[1:], "sigma": clipped.sigma_bins,
                 "n": clipped.bin_counts})
    return CalibrationResult(out, diagnostics, stage.converged, stage.counts, stage.refused,
                             transforms, master, residuals, sbm)
