"""Reading the portable form back: the exact models of a portable file, and its Solution.

:func:`restore_exact` (called by :func:`wfc3gwcs.load`) recognises the structure
:mod:`~wfc3gwcs.asdf.portable_write` writes, by its shape and numbers, not its names, and
rebuilds the exact chain (:class:`~wfc3gwcs.models.LithographicTable`,
:class:`~wfc3gwcs.models.TableInverse`, :class:`~wfc3gwcs.models.PolynomialInverse`), so
loading with wfc3gwcs gives back the fast path, the exact inverse and bit-identical
forward values; :func:`portable_solution` gives back the :class:`~wfc3gwcs.Solution` a
portable file of one holds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from astropy.modeling import CompoundModel, Model
from astropy.modeling.models import Identity, Mapping, Tabular2D

from ..fast.layout import LENGTHS, forward_layout, position, rebuild, stages
from ..models.inverse import PolynomialInverse, TableInverse
from ..models.lithographic import LithographicGrid, LithographicTable
from ._tree import map_tree
from .portable_form import MASK_RAISES, PORTABLE_KEY, axis_zones, compose

__all__ = ["portable_solution", "restore_exact", "table_from_portable"]


def _tabulars(model) -> list[Tabular2D] | None:
    """The ``Tabular2D`` terms of a ``+`` sum, or None if anything else is in it."""
    terms = stages(model, "+")
    return terms if all(isinstance(t, Tabular2D) for t in terms) else None


def _zone_key(points) -> tuple:
    return tuple(tuple(np.asarray(p, dtype=float).tolist()) for p in points)


def table_from_portable(model) -> LithographicTable | None:
    """Return the exact :class:`~wfc3gwcs.models.LithographicTable` that
    :func:`~wfc3gwcs.asdf.portable_write.portable_table` (forward form, ``margin=0``)
    made ``model`` from, or None.

    Recognised by structure and numbers: the zone grids must be exactly those of the
    chip 1 or chip 2 grid of Sect. 3, every zone present once in each sum, an edge
    strip's two columns equal, and the off-chip term a zero NaN-filled ``Tabular2D`` over
    the chip. Its name says whether the exact table raised off the chip
    (``bounds_error``).
    """
    if not (isinstance(model, CompoundModel) and model.op == "|"
            and isinstance(model.left, Mapping) and model.left.mapping == (0, 1, 0, 1)
            and isinstance(model.right, CompoundModel) and model.right.op == "&"):
        return None
    sums = [_tabulars(model.right.left), _tabulars(model.right.right)]
    if sums[0] is None or sums[1] is None:
        return None
    for chip in (1, 2):
        found = _match_grid(LithographicGrid.for_chip(chip), sums)
        if found is not None:
            tx, ty, raises = found
            return LithographicTable(tx, ty, chip=chip, bounds_error=raises,
                                     name="lithographic_table")
    return None


def _match_grid(grid: LithographicGrid, sums):
    xz, yz = axis_zones(grid, "x", 0.0), axis_zones(grid, "y", 0.0)
    zones = {}
    for ypts, wy in yz:
        for xpts, wx in xz:
            zones[_zone_key((xpts, ypts))] = (wx, wy)
    (x0, x1), (y0, y1) = grid.domain
    mask_key = _zone_key(([x0, x1], [y0, y1]))
    tables, masks = [], []
    for terms in sums:
        values = np.full(grid.shape, np.nan)
        seen, mask = set(), []
        for t in terms:
            if t.method != "linear" or t.bounds_error:
                return None
            key = _zone_key(t.points)
            lut = np.asarray(t.lookup_table, dtype=float)
            fill = t.fill_value
            if fill is not None and np.isnan(fill) and key == mask_key and not lut.any():
                mask.append(t.name)
                continue
            if key not in zones or key in seen or fill != 0.0:
                return None
            seen.add(key)
            wx, wy = zones[key]
            rows, cols = np.argmax(wy, axis=1), np.argmax(wx, axis=1)
            if lut.shape != (cols.size, rows.size):
                return None
            if cols.size == 2 and cols[0] == cols[1] and not np.array_equal(lut[0], lut[1]):
                return None  # an edge strip must be constant in x
            values[np.ix_(rows, cols)] = lut.T
        if len(seen) != len(zones) or len(mask) != 1 or not np.all(np.isfinite(values)):
            return None
        tables.append(values)
        masks.append(mask[0])
    return tables[0], tables[1], masks[0] == MASK_RAISES


def restore_exact(obj: Any) -> Any:
    """Return ``obj`` (a loaded model, WCS, or mapping/list of them) with every portable
    distortion step replaced by the exact one it was written from: the look-up table step
    becomes ``Identity(2) + LithographicTable`` with its :class:`TableInverse`, the
    polynomial step gets its :class:`PolynomialInverse` back, and the standard-model step
    inverses (wherever they appear, e.g. in a WCS's stored inverse) become those exact
    inverses. Anything not recognised is returned unchanged."""
    return _Restorer().restore(obj)


def portable_solution(model: Any, meta: Any) -> Any:
    """Return the :class:`~wfc3gwcs.solution.Solution` a portable file holds, or None.

    Parameters
    ----------
    model : astropy model
        The file's ``model`` after :func:`restore_exact` (the exact chain).
    meta : dict or None
        The file's :data:`PORTABLE_KEY` metadata; a Solution was written with its numbers
        and provenance under ``"solution"`` (:func:`solution_metadata`).

    Returns
    -------
    Solution or None
        The solution of those numbers and the chain's look-up tables (None: the file
        holds no Solution).

    Raises
    ------
    ValueError
        If the metadata are not a solution document, or the chain is not the one its
        numbers define (see :func:`wfc3gwcs.asdf.solution.solution_from_document`).
    """
    from .solution import solution_from_document

    if not isinstance(meta, dict) or meta.get("solution") is None:
        return None
    doc = meta["solution"]
    if not isinstance(doc, dict):
        raise ValueError(f"{PORTABLE_KEY}: solution must be a mapping (a solution document"
                         f" without its model), got {type(doc).__name__}")
    return solution_from_document({**doc, "model": model})


class _Restorer:
    def __init__(self):
        self.exact: dict[int, Model] = {}  # id(portable model) -> exact model
        self.pending: dict[int, Model] = {}

    def restore(self, obj):
        return map_tree(obj, wcs=self.wcs, model=self.model)

    def wcs(self, wcs):
        """``wcs`` with its step transforms restored (in place)."""
        for step in wcs.pipeline:
            if step.transform is not None:
                step.transform = self.model(step.transform)
        return wcs

    def table_step(self, model) -> Model | None:
        """The exact step of a portable ``Identity(2) + T``, registered with its inverse."""
        if not (isinstance(model, CompoundModel) and model.op == "+"
                and isinstance(model.left, Identity) and model.left.n_inputs == 2):
            return None
        table = table_from_portable(model.right)
        if table is None:
            return None
        step = Identity(2, name="raw") + table
        step.name = "table_correction"
        step.inverse = TableInverse(table, bounds_error=table.bounds_error,
                                    name="table_inverse")
        if model._user_inverse is not None:
            self.pending[id(model._user_inverse)] = step.inverse
        return step

    def polynomial_step(self, model, bounds_error: bool) -> Model:
        """The exact step of a portable ``Identity(2) + polynomial``; its inverse has the
        chain's ``bounds_error`` (the table's)."""
        from ..models.polynomial import polynomial_parts

        if (isinstance(model, CompoundModel) and model.op == "+"
                and isinstance(model.left, Identity) and model.left.n_inputs == 2
                and polynomial_parts(model.right) is not None
                and not isinstance(model._user_inverse, PolynomialInverse)):
            step = Identity(2, name="table_corrected") + model.right
            step.name = "polynomial_correction"
            step.inverse = PolynomialInverse(model.right, bounds_error=bounds_error,
                                             name="polynomial_inverse")
            if model._user_inverse is not None:
                self.pending[id(model._user_inverse)] = step.inverse
            return step
        return model

    def chain(self, model) -> Model | None:
        parts = stages(model)
        if len(parts) not in LENGTHS:
            return None
        self.pending = {}
        at_table, at_polynomial = position("table"), position("polynomial")
        table = self.table_step(parts[at_table])
        if table is None:
            return None
        polynomial = self.polynomial_step(parts[at_polynomial], table.right.bounds_error)
        candidate = compose([*parts[:at_table], table, polynomial,
                             *parts[at_polynomial + 1:]])
        if forward_layout(candidate) is None:
            return None
        # the portable step inverses (wherever else they appear) become the exact ones
        self.exact.update(self.pending)
        candidate.name = model.name
        candidate.inputs, candidate.outputs = model.inputs, model.outputs
        if model._user_bounding_box is not None:
            candidate.bounding_box = model.bounding_box
        return candidate  # its inverse is derived from the exact steps

    def model(self, model):
        if not isinstance(model, Model):
            return model
        if id(model) in self.exact:
            return self.exact[id(model)]
        if not isinstance(model, CompoundModel):
            return model
        new = self.chain(model)
        if new is None:
            left, right = self.model(model.left), self.model(model.right)
            new = model if (left is model.left and right is model.right) else (
                rebuild(model, left, right))
            if model._user_inverse is not None:
                inverse = self.model(model._user_inverse)
                if inverse is not model._user_inverse:
                    if new is model:
                        new = rebuild(model, left, right)
                    new.inverse = inverse
        self.exact[id(model)] = new
        return new
