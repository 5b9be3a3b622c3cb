"""Builders that turn a :class:`~wfc3gwcs.solution.Solution` into one compound model.

Each builder is a small pure function; :func:`distortion_model` composes them into the
layout of :mod:`wfc3gwcs.fast.layout`, the released routine's order of operations::

    to_paper | table_correction | polynomial_correction | chip_to_meta

* ``to_paper``: astropy/gwcs pixels (centre of first pixel at 0) -> paper pixels (+0.5).
* ``table_correction``: ``Identity(2) + lithographic_table`` (Sect. 3): raw -> table-
  corrected positions, paper convention; exact inverse :class:`~wfc3gwcs.models.TableInverse`.
* ``polynomial_correction``: ``Identity(2) + polynomial`` (Sect. 2), evaluated at the
  table-corrected position; exact inverse :class:`~wfc3gwcs.models.PolynomialInverse`.
* ``chip_to_meta``: chip[2] -> chip[1] (chip 2 only) then offset, scale and +200 in y
  (Sect. 5), giving the meta frame (X, Y), paper convention.

Every inverse is derived from the forward models' current parameters.
"""

from __future__ import annotations

from astropy.modeling import CompoundModel, Model
from astropy.modeling.bounding_box import ModelBoundingBox
from astropy.modeling.models import Identity, Shift

from .conventions import CHIP_SHAPE_XY, PAPER_MINUS_ASTROPY
from .fast.fused import FusedChain, fuse
from .models.inverse import PolynomialInverse, TableInverse
from .models.linear import chip2_to_chip1, to_meta
from .models.lithographic import LithographicTable
from .models.polynomial import normalised_polynomial
from .solution import Solution, bundled_solution

__all__ = [
    "chip_to_meta_model",
    "correction_model",
    "distortion_model",
    "from_paper_model",
    "meta_to_chip_model",
    "polynomial_correction_model",
    "solution_model",
    "table_correction_model",
    "to_paper_model",
]


def to_paper_model() -> CompoundModel:
    """Return ``Shift(0.5) & Shift(0.5)``: astropy (0-based) pixels -> paper pixels."""
    model = (Shift(PAPER_MINUS_ASTROPY, name="to_paper_x")
             & Shift(PAPER_MINUS_ASTROPY, name="to_paper_y"))
    model.name = "to_paper"
    return model


def from_paper_model() -> CompoundModel:
    """Return ``Shift(-0.5) & Shift(-0.5)``: paper pixels -> astropy (0-based) pixels."""
    model = (Shift(-PAPER_MINUS_ASTROPY, name="from_paper_x")
             & Shift(-PAPER_MINUS_ASTROPY, name="from_paper_y"))
    model.name = "from_paper"
    return model


def table_correction_model(solution: Solution, *, bounds_error: bool = True) -> CompoundModel:
    """Return ``Identity(2) + lithographic_table`` (raw -> table-corrected positions, paper
    convention) with its exact inverse. ``bounds_error`` applies to both (see
    :class:`~wfc3gwcs.models.LithographicTable`)."""
    table = LithographicTable(solution.table_x, solution.table_y, chip=solution.chip,
                              bounds_error=bounds_error, name="lithographic_table")
    model = Identity(2, name="raw") + table
    model.name = "table_correction"
    model.inverse = TableInverse(table, bounds_error=bounds_error, name="table_inverse")
    return model


def polynomial_correction_model(solution: Solution, *,
                                bounds_error: bool = True) -> CompoundModel:
    """Return ``Identity(2) + polynomial`` (table-corrected -> corrected positions, paper
    convention) with its exact inverse, which reads the same polynomial models.
    ``bounds_error`` is the inverse's: points with no solution (non-finite) raise, or are
    NaN."""
    poly = normalised_polynomial(solution.a, solution.b)
    model = Identity(2, name="table_corrected") + poly
    model.name = "polynomial_correction"
    model.inverse = PolynomialInverse(poly, bounds_error=bounds_error,
                                      name="polynomial_inverse")
    return model


def correction_model(solution: Solution, *, bounds_error: bool = True) -> CompoundModel:
    """Return ``table_correction | polynomial_correction``: raw -> corrected positions of
    one chip, paper convention (centre of pixel (1, 1) at (0.5, 0.5)); inverse derived."""
    model = (table_correction_model(solution, bounds_error=bounds_error)
             | polynomial_correction_model(solution, bounds_error=bounds_error))
    model.name = "correction"
    return model


def chip_to_meta_model(solution: Solution) -> Model:
    """Return the linear map of a chip's corrected frame into the meta frame (paper convention)."""
    lin = solution.linear
    meta = to_meta(lin.scale, lin.DX, lin.DY)
    if solution.chip == 1:
        return meta
    model = chip2_to_chip1(lin.dx, lin.dy, lin.A, lin.B, lin.C, lin.D) | meta
    model.name = "chip_to_meta"
    return model


def meta_to_chip_model(solution: Solution) -> Model:
    """Return the exact inverse of :func:`chip_to_meta_model` (paper convention)."""
    forward = chip_to_meta_model(solution)
    if solution.chip == 1:
        inverse = forward.inverse
        inverse.name = "to_meta_inverse"
        return inverse
    to_meta_inv = forward["to_meta"].inverse
    to_meta_inv.name = "to_meta_inverse"
    chip_inv = forward["chip2_to_chip1"].inverse
    chip_inv.name = "chip2_to_chip1_inverse"
    model = to_meta_inv | chip_inv
    model.name = "meta_to_chip"
    return model


def solution_model(solution: Solution, *, bounds_error: bool = True) -> FusedChain:
    """Return the whole chain of ``solution``: astropy pixels -> meta frame (paper convention).

    Parameters
    ----------
    solution : Solution
        Numbers of one filter and chip.
    bounds_error : bool
        If True (default), positions off the chip or non-finite raise ``ValueError`` in
        both directions; if False they give NaN (the gwcs convention outside a bounding box).

    Returns
    -------
    FusedChain
        A :class:`~astropy.modeling.CompoundModel` ``to_paper | correction | chip_to_meta``
        evaluated by a fused compiled kernel (:mod:`wfc3gwcs.fast`). Inputs ``(x, y)``
        0-based (centre of first pixel at 0), outputs meta ``(X, Y)`` in the paper's
        convention; exact ``inverse`` derived from the current parameters (also fused);
        the chip as ``bounding_box``.
    """
    correction = correction_model(solution, bounds_error=bounds_error)
    chain = to_paper_model() | correction | chip_to_meta_model(solution)
    chain.name = f"wfc3uvis_{solution.filter.lower()}_chip{solution.chip}"
    chain.inputs = ("x", "y")
    chain.outputs = ("X", "Y")
    half = PAPER_MINUS_ASTROPY
    chain.bounding_box = ModelBoundingBox(
        {"x": (-half, CHIP_SHAPE_XY[0] - half), "y": (-half, CHIP_SHAPE_XY[1] - half)}, chain,
        order="F",  # gwcs's order: no GwcsBoundingBoxWarning when used in a WCS
    )
    return fuse("distortion", chain)


def distortion_model(filter: str, chip: int, *, solution: Solution | None = None,
                     bounds_error: bool = True) -> FusedChain:
    """Return the Bellini et al. (2011) distortion chain of ``filter`` and ``chip``.

    Parameters
    ----------
    filter : str
        One of :data:`wfc3gwcs.FILTERS`, any case.
    chip : int
        1 (chip[1] = UVIS2, first SCI extension, CCDCHIP=2) or 2 (chip[2] = UVIS1).
    solution : Solution, optional
        Use these numbers instead of the bundled ones (must match filter and chip).
    bounds_error : bool
        See :func:`solution_model`.

    Returns
    -------
    FusedChain
        A :class:`~astropy.modeling.CompoundModel` (evaluated by a fused kernel):
        ``(x, y)`` in astropy/gwcs pixels (centre of first pixel at 0) -> meta-frame
        ``(X, Y)`` in the paper's convention (centre of pixel (1, 1) at (0.5, 0.5)), i.e.
        what the authors' released routine returns for that pixel (with the bundled
        released solution). ``.inverse`` is exact and follows parameter edits.

    Examples
    --------
    >>> import wfc3gwcs
    >>> model = wfc3gwcs.distortion_model("F606W", 2)
    >>> X, Y = model(2047.5, 1023.5)  # paper (2048, 1024): chip[2]'s centre
    """
    if solution is None:
        solution = bundled_solution(filter, chip)
    else:
        from .solution import normalize_chip, normalize_filter

        if (normalize_filter(filter), normalize_chip(chip)) != (solution.filter, solution.chip):
            raise ValueError(
                f"solution is for {solution.filter} chip {solution.chip}, not {filter} chip {chip}"
            )
    return solution_model(solution, bounds_error=bounds_error)
