"""Portable ASDF: distortion chains written with standard transform tags only.

A file written with ``save(obj, path, portable=True)`` holds no wfc3gwcs tag, so asdf,
asdf-astropy and gwcs alone (no wfc3gwcs) read, evaluate and re-save it; the form of its
chains is described with the writer, :mod:`~wfc3gwcs.asdf.portable_write`.
:func:`restore_exact` (:mod:`~wfc3gwcs.asdf.portable_read`, called by
:func:`wfc3gwcs.load`) recognises the portable structure, by its shape and numbers, not
its names, and rebuilds the exact chain, so loading with wfc3gwcs gives back the fast
path, the exact inverse and bit-identical forward values. What both use is
:mod:`~wfc3gwcs.asdf.portable_form`; this module gathers their public names.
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
