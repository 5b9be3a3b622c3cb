"""``build_wcs``: the gwcs pipeline ``detector -> meta -> tangent -> world`` of one chip."""

from __future__ import annotations

from typing import Any

from ..conventions import CHIP_SHAPE_XY
from ..pointing.pointing import Pointing
from ..solution import Solution, bundled_solution, normalize_chip, normalize_filter
from .fastwcs import FastWCS
from .frames import detector_frame, meta_frame, tangent_frame, world_frame
from .transforms import (
    check_image_geometry,
    detector_to_meta,
    image_bounding_box,
    meta_to_tangent,
    tangent_to_world,
)

__all__ = ["build_wcs", "solution_record"]

#: ``solution_record(...)["origin"]``: where the distortion numbers of a WCS come from.
ORIGINS: tuple[str, ...] = ("bundled released", "bundled paper", "fitted", "imported", "user")


def solution_record(solution: Solution | None, filter: str, chip: int) -> dict[str, Any]:
    """Return the provenance of the solution a WCS uses, as plain values.

    Parameters
    ----------
    solution : Solution or None
        The solution given to :func:`build_wcs` (None: the bundled released one).
    filter, chip : str, int
        The WCS's filter and paper chip (used when ``solution`` is None).

    Returns
    -------
    dict
        ``origin``: one of :data:`ORIGINS` (``"bundled released"``/``"bundled paper"``
        when the numbers equal a bundled solution's, whatever their provenance says;
        ``"fitted"``/``"imported"`` from the table origin; ``"user"`` otherwise);
        ``table_origin``; ``bibcode`` (the solution's own, else the paper's, whose form
        the numbers are evaluated in); ``filter``, ``chip``; ``provenance`` (the
        solution's free-form provenance).
    """
    from ..asdf.solution import BIBCODE

    if solution is None:
        solution = bundled_solution(filter, chip)
    origin = "user"
    for source in ("released", "paper"):
        if solution == bundled_solution(solution.filter, solution.chip, source=source):
            origin = f"bundled {source}"
            break
    else:
        if solution.table_origin in ("fitted", "imported"):
            origin = solution.table_origin
    provenance = dict(solution.provenance)
    return {"origin": origin, "table_origin": solution.table_origin,
            "bibcode": str(provenance.get("bibcode", BIBCODE)), "filter": solution.filter,
            "chip": solution.chip, "provenance": provenance}


def build_wcs(filter: str, chip: int, pointing: Pointing, *,
              shape: tuple[int, int] | None = None, ltv: tuple[float, float] = (0.0, 0.0),
              solution: Solution | None = None, name: str | None = None) -> FastWCS:
    """Return the gwcs WCS of one WFC3/UVIS chip (or a subarray of it).

    Parameters
    ----------
    filter : str
        One of :data:`wfc3gwcs.FILTERS` (any case).
    chip : int
        1 (chip[1] = UVIS2, first SCI extension, CCDCHIP=2) or 2 (chip[2] = UVIS1, CCDCHIP=1).
    pointing : Pointing
        Tangent point, orientation and scale of the meta frame (see :func:`fit_pointing`).
    shape : (int, int), optional
        Image shape in numpy order ``(ny, nx)``; default the full chip ``(2051, 4096)``.
    ltv : (float, float)
        ``(LTV1, LTV2)``: image pixel = full-chip pixel + LTV (same in every origin
        convention). ``(0, 0)`` for a full-chip ``_flt``/``_flc``.
    solution : Solution, optional
        Distortion numbers to use instead of the bundled Bellini et al. (2011) ones.
    name : str, optional
        Name of the WCS (default ``wfc3uvis_<filter>_chip<chip>``).

    Returns
    -------
    FastWCS
        Frames ``detector`` (image pixels, 0-based) -> ``meta`` (paper convention) ->
        ``tangent`` (arcsec) -> ``world`` (ICRS). ``bounding_box`` and ``pixel_shape`` are
        the image; outside it both outputs are NaN in both directions. Every step has an
        analytic or exact inverse, so ``world_to_pixel`` never uses
        ``WCS.numerical_inverse``. ``wcs.wfc3gwcs_meta`` (a plain dict, written next to
        the WCS by :func:`wfc3gwcs.save` and put back by :func:`wfc3gwcs.load`) records
        filter, chip, shape, LTV, the pointing and the solution's provenance
        (``"solution"``: :func:`solution_record`); note that ``wcs.meta`` is gwcs's
        attribute access to the ``meta`` *frame*.

    Examples
    --------
    >>> from wfc3gwcs.wcs import Pointing, build_wcs
    >>> w = build_wcs("F606W", 1, Pointing(201.69, -47.48, 149.75))
    >>> sky = w.pixel_to_world(2047.0, 1025.0)
    """
    filter = normalize_filter(filter)
    chip = normalize_chip(chip)
    if not isinstance(pointing, Pointing):
        raise TypeError(f"pointing must be a Pointing, got {type(pointing).__name__}")
    if shape is None:
        shape = (CHIP_SHAPE_XY[1], CHIP_SHAPE_XY[0])
    shape, ltv = check_image_geometry(shape, ltv)
    steps = [
        (detector_frame(), detector_to_meta(filter, chip, shape=shape, ltv=ltv,
                                            solution=solution)),
        (meta_frame(), meta_to_tangent(pointing)),
        (tangent_frame(), tangent_to_world(pointing)),
        (world_frame(), None),
    ]
    wcs = FastWCS(steps, name=name or f"wfc3uvis_{filter.lower()}_chip{chip}")
    wcs.bounding_box = image_bounding_box(shape)
    wcs.pixel_shape = (shape[1], shape[0])
    wcs.wfc3gwcs_meta = {"filter": filter, "chip": chip, "shape": list(shape),
                         "ltv": list(ltv), "pointing": pointing.as_dict(),
                         "solution": solution_record(solution, filter, chip)}
    return wcs
