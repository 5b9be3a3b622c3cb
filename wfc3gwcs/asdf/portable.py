"""Portable ASDF: distortion chains written with standard transform tags only.

A file written with ``save(obj, path, portable=True)`` holds no wfc3gwcs tag, so asdf,
asdf-astropy and gwcs alone (no wfc3gwcs) read, evaluate and re-save it. Each distortion
chain of :mod:`wfc3gwcs.fast.layout` is rewritten as:

* the look-up table step ``Identity(2) + T`` with ``T = Mapping((0, 1, 0, 1)) | (Sx & Sy)``,
  each of ``Sx``, ``Sy`` a sum of one ``Tabular2D`` per lithographic zone (linear,
  ``bounds_error=False``, ``fill_value=0``) plus a zero ``Tabular2D`` over the chip with
  ``fill_value=NaN`` (NaN off the chip). A zone's grid is its own nodes; an edge strip (a
  single node in x) is two identical columns, so constant in x. Each zone is half-open
  with the released rule: the end a zone does not own (the left zone's end at an x line,
  the upper zone's start at the y line) is moved to the adjacent float
  (``numpy.nextafter``), so a point exactly on a line (a pixel centre in x) falls in
  exactly one zone. Forward values agree with the compiled kernel's to ~1e-12 px (meta
  frame; rounding only).
* the polynomial step unchanged (``Identity(2) + normalised_polynomial``, standard tags).
* step inverses made of standard models: the polynomial's is a fitted inverse polynomial
  (degree :data:`START_DEGREE`) followed by fixed-point iterations
  ``u <- u + M (xc - u - P(u))`` (``M`` the inverse Jacobian at the chip centre); the
  table's is ``x <- u - T(x)`` started at ``x = u``, with the outer zones extended
  linearly beyond the chip so iterates near an edge stay defined, then NaN off the chip.
  Beyond :data:`LINE_CLEARANCE` px of a lithographic line they reproduce the exact
  (Newton) inverse to the error measured at write time and recorded in the file (well
  below :data:`MAX_INVERSE_ERROR`); within it, where the table jumps, they may differ by
  up to the jump.

The file's tree also holds :data:`PORTABLE_KEY`: plain metadata (format, provenance,
per-chain filter/chip, solution and table origin, the measured errors; for a WCS its
pointing fit). :func:`restore_exact` (called by :func:`wfc3gwcs.load`) recognises the
portable structure, by its shape and numbers, not its names, and rebuilds the exact chain
(:class:`~wfc3gwcs.models.LithographicTable`, :class:`~wfc3gwcs.models.TableInverse`,
:class:`~wfc3gwcs.models.PolynomialInverse`), so loading with wfc3gwcs gives back the fast
path, the exact inverse and bit-identical forward values.

Positions: the chains take astropy pixels (centre of first pixel at 0); the table and
polynomial steps work in the paper's convention (centre of pixel (1, 1) at (0.5, 0.5)).

The writer is :mod:`~wfc3gwcs.asdf.portable_write`, the reader
:mod:`~wfc3gwcs.asdf.portable_read`, what both use :mod:`~wfc3gwcs.asdf.portable_form`;
this module gathers their public names.
"""

from __future__ import annotations

from .portable_form import FORMAT, PORTABLE_KEY
from .portable_read import portable_solution, restore_exact, table_from_portable
from .portable_write import (
    LINE_CLEARANCE,
    MAX_INVERSE_ERROR,
    START_DEGREE,
    make_portable,
    portable_metadata,
    portable_table,
    portable_tree,
    solution_metadata,
)

__all__ = [
    "FORMAT",
    "LINE_CLEARANCE",
    "MAX_INVERSE_ERROR",
    "PORTABLE_KEY",
    "START_DEGREE",
    "make_portable",
    "portable_metadata",
    "portable_solution",
    "portable_table",
    "portable_tree",
    "restore_exact",
    "solution_metadata",
    "table_from_portable",
]
